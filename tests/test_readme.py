"""What the README tells a user to type does what it says."""

import re
from pathlib import Path

import numpy as np

from auvcosim.master import simulate

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text("utf-8")


def test_the_readme_numpy_line_reads_the_results_csv_with_its_column_names(heading_ssp, tmp_path):
    call = re.search(r"`(numpy\.genfromtxt\(path, [^`]*\))`", README.replace("\n", " "))
    assert call, "README names no numpy.genfromtxt call"
    path = tmp_path / "r.csv"
    simulate(heading_ssp, stop_time=0.01, record=["plant.psi", "controller.psi_d"], output_csv=path, keep=False)
    table = eval(call.group(1), {"numpy": np, "path": path})  # the README's own line
    assert table.dtype.names == ("time", "plant.psi", "controller.psi_d")
    assert len(table) == 11 and table["time"][-1] == 0.01


def test_the_readme_extras_exist():
    try:
        import tomllib
    except ModuleNotFoundError:  # CPython 3.10
        import tomli as tomllib

    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]["optional-dependencies"])
    named = set(re.findall(r"\| `\[(\w+)\]` \|", README)) | set(re.findall(r'pip install -e "\.\[(\w+)\]"', README))
    assert named and named <= extras, named - extras
