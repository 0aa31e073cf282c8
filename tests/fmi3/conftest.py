"""Fixtures of the FMI 3.0 tests: the FMI 3.0 FMUs built once per session."""

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
FIXTURES = HERE / "fixtures"


@pytest.fixture(scope="session")
def fmi3_dir(tmp_path_factory):
    """EmptyController3 and the ArrayProbe3 test FMU, built with validation (build_fmus.py's path)."""
    from auvcosim.build3 import build_fmu3

    out = tmp_path_factory.mktemp("fmus3")
    build_fmu3("EmptyController3", out)
    build_fmu3("ArrayProbe3", out, script=FIXTURES / "ArrayProbe3" / "ArrayProbe3.py")
    return out


@pytest.fixture(scope="session")
def unzipped3(fmi3_dir, tmp_path_factory):
    from fmpy import extract

    return {p.stem: extract(str(p), unzipdir=str(tmp_path_factory.mktemp(p.stem))) for p in fmi3_dir.glob("*.fmu")}


@pytest.fixture(scope="session")
def unzipped_models3(models3_dir, tmp_path_factory):
    from fmpy import extract

    return {p.stem: extract(str(p), unzipdir=str(tmp_path_factory.mktemp(p.stem))) for p in models3_dir.glob("*.fmu")}


@pytest.fixture(scope="session")
def ssp3_dir(fmu_dir, models3_dir, tmp_path_factory):
    """build/ssp3 as the build packs it, from the session's FMI 2.0 and FMI 3.0 FMUs."""
    from auvcosim.build3 import build_systems3

    out = tmp_path_factory.mktemp("build3")
    (out / "fmus").symlink_to(fmu_dir)
    (out / "fmus3").symlink_to(models3_dir)
    paths = build_systems3(out, log=lambda *a: None)
    assert sorted(paths) == sorted(["heading3", "climb3", "heading-mixed", "climb-mixed"])
    return out / "ssp3"
