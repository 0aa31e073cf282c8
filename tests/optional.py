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
