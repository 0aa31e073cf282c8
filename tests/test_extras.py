"""The base install (FMUs, master, CLI) works without the optional extras; a command that needs one names it.

Each case runs the CLI in a child process in which the extras' packages cannot be imported, as
after ``pip install auvcosim`` without ``[campaign]`` or ``[plot]``.
"""

import subprocess
import sys
import textwrap

import pytest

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


def _cli(args, cwd, blocked=EXTRA_PACKAGES):
    return subprocess.run(
        [sys.executable, "-c", _CHILD, ",".join(blocked), *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def base_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("base")
    proc = _cli(["build", "--out", "b", "--fmi", "2"], out)
    assert proc.returncode == 0, proc.stderr
    assert "loaded extras: []" in proc.stderr
    return out


def test_build_and_run_need_no_extra(base_build):
    proc = _cli(["run", "b/ssp/heading.ssp", "--stop-time", "0.5", "--output", "r.csv"], base_build)
    assert proc.returncode == 0, proc.stderr
    assert "loaded extras: []" in proc.stderr
    assert len((base_build / "r.csv").read_text().splitlines()) == 1 + 501


@pytest.mark.parametrize(
    "args, extra",
    [
        (["run", "b/ssp/heading.ssp", "--stop-time", "0.5", "--plot", "p.png"], "auvcosim[plot]"),
        (["reproduce-paper", "--out", "paper"], "auvcosim[campaign,plot]"),
        (["campaign", "report", "b"], "auvcosim[campaign,plot]"),
    ],
)
def test_a_command_that_needs_an_extra_names_it_before_any_work(base_build, args, extra):
    proc = _cli(args, base_build)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith("auvcosim: error: ") and f"pip install '{extra}'" in lines[0], proc.stderr
    assert not (base_build / "p.png").exists() and not (base_build / "paper").exists()
