"""The base install (FMUs, master, CLI) works without the optional extras; a command that needs one names it.

Each case runs the CLI in a child process in which the extras' packages cannot be imported, as
after ``pip install auvcosim`` without ``[campaign]`` or ``[plot]`` (base_install.py). The FMUs and
systems are the session's ``base_build``: ``auvcosim build --out b --fmi 2`` run that way by the
installed wheel, which imported none of the extras.
"""

import pytest
from base_install import cli_without_extras


def test_build_and_run_need_no_extra(base_build, tmp_path):
    assert (base_build / "b" / "ssp" / "heading.ssp").is_file()  # built with the extras blocked (conftest.py)
    proc = cli_without_extras(["run", str(base_build / "b/ssp/heading.ssp"), "--stop-time", "0.5", "--output", "r.csv"],
                              tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "loaded extras: []" in proc.stderr
    assert len((tmp_path / "r.csv").read_text().splitlines()) == 1 + 501


@pytest.mark.parametrize(
    "args, extra",
    [
        (["run", "{b}/ssp/heading.ssp", "--stop-time", "0.5", "--plot", "p.png"], "auvcosim[plot]"),
        (["reproduce-paper", "--out", "paper"], "auvcosim[campaign,plot]"),
        (["campaign", "report", "{b}"], "auvcosim[campaign,plot]"),
    ],
)
def test_a_command_that_needs_an_extra_names_it_before_any_work(base_build, tmp_path, args, extra):
    proc = cli_without_extras([a.format(b=base_build / "b") for a in args], tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith("auvcosim: error: ") and f"pip install '{extra}'" in lines[0], proc.stderr
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "paper").exists()
