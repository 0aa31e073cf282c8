"""The base install as a user gets it: this tree's wheel alone in a fresh venv, and the command line run
with the optional extras' packages unimportable (as after ``pip install auvcosim`` without ``[campaign]``
or ``[plot]``).

The fresh venv gets the wheel alone (``--no-deps``); the dependencies come from the test's own
environment through a ``.pth`` line (its packages, not its ``auvcosim``: the editable install's
hook lives in a ``.pth`` file that a path added this way does not run). So what runs there proves
that the wheel carries everything ``auvcosim build`` and ``auvcosim run`` read (FMU scripts, readmes,
the C layer's sources) and that nothing reaches back into the repository.
"""

import os
import subprocess
import sys
import sysconfig
import textwrap
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

EXTRA_PACKAGES = ("dask", "distributed", "pyarrow", "pandas", "scipy", "SALib", "tqdm", "matplotlib", "bokeh")

_CHILD = textwrap.dedent(
    """
    import importlib.abc, sys
    BLOCKED = set(sys.argv[1].split(","))

    class Uninstalled(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    sys.meta_path.insert(0, Uninstalled())
    from auvcosim.cli import main
    status = main(sys.argv[2:])
    loaded = sorted(m for m in BLOCKED if m in sys.modules)
    print("loaded extras:", loaded, file=sys.stderr)
    sys.exit(status)
    """
)


def cli_without_extras(args, cwd, blocked=EXTRA_PACKAGES, python=sys.executable, env=None):
    """``auvcosim ARGS`` in a child process of ``python`` in which ``blocked`` cannot be imported; its
    stderr ends with ``loaded extras: [...]`` (those of ``blocked`` that were imported all the same)."""
    return subprocess.run(
        [str(python), "-c", _CHILD, ",".join(blocked), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def run(cmd, cwd, env, timeout=600):
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} -> {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


def wheel_venv(tmp: Path):
    """This tree's wheel built into ``tmp/dist`` and installed alone into the venv ``tmp/venv``; returns
    ``(python, env)``: the venv's interpreter and an environment without PYTHONPATH, PYTHONHOME or
    VIRTUAL_ENV."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp / "dist"), str(ROOT)], tmp, env)
    (wheel,) = (tmp / "dist").glob("auvcosim-*.whl")
    venv.create(tmp / "venv", with_pip=False)
    python = tmp / "venv" / "bin" / "python"
    purelib = Path(
        run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env).stdout.strip()
    )
    (purelib / "test-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps", str(wheel)], tmp, env)
    return python, env
