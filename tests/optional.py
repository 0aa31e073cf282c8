"""Optional third-party hosts of the interoperability tests: skip, with the reason, where one cannot load.

``pytest.importorskip`` catches only ImportError; a host whose package is installed but whose
native library cannot load (Ecos without Debian's libtbb12: ``OSError: libtbb.so.12``) must skip
too. `.ci/run` installs everything, so nothing is skipped there.
"""

import importlib

import pytest

#: what to install when a host's native library is missing (Debian package names)
HINTS = {"ecospy": "Debian's libtbb12 (apt-get install libtbb12)"}


def require(module: str):
    """Import ``module`` or skip the calling test, naming the module and the reason."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        pytest.skip(f"{module} is not installed: {exc}")
    except OSError as exc:
        hint = HINTS.get(module.split(".")[0])
        pytest.skip(f"{module} cannot load its native library ({exc})" + (f"; it needs {hint}" if hint else ""))


def ecos_cli(tmp_path):
    """The Ecos command-line engine of the ecospy wheel, runnable: the wheel installs ``binaries/ecos``
    without its execute bit, so the folder (the engine and its libraries) is copied to ``tmp_path`` and
    made executable there. Skips where ecospy cannot load or ships no engine."""
    import os
    import shutil
    from pathlib import Path

    ecospy = require("ecospy")
    folder = Path(ecospy.__file__).resolve().parent / "binaries"
    exe = folder / "ecos"
    if not exe.is_file():
        found = shutil.which("ecos")
        if found is None:
            pytest.skip(f"no ecos executable in {folder}")
        return Path(found)
    if os.access(exe, os.X_OK):
        return exe
    copy = Path(tmp_path) / "ecos-binaries"
    shutil.copytree(folder, copy, dirs_exist_ok=True)
    for name in ("ecos", "proxyfmu"):
        if (copy / name).is_file():
            (copy / name).chmod(0o755)
    return copy / "ecos"


def wine():
    """The Wine loader (wine64, wine, or Debian's /usr/lib/wine/wine64 without the wine wrapper), or None."""
    import shutil
    from pathlib import Path

    for name in ("wine64", "wine"):
        if shutil.which(name):
            return shutil.which(name)
    lib = Path("/usr/lib/wine/wine64")
    return str(lib) if lib.is_file() else None
