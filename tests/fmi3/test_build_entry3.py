"""The FMI 3.0 part of build_fmus.py / auvcosim build: --fmi, and packing the FMI 3.0 systems."""

import subprocess
import sys
import zipfile

import pytest
from fmpy.ssp.ssd import read_ssd

from auvcosim import build3
from auvcosim.build import ROOT, BuildError
from auvcosim.systems import fmi3 as systems_fmi3
from auvcosim.systems.sspwriter import ComponentSpec, ConnectionSpec, Connector, SystemSpec


def test_build_fmus_fmi3_builds_only_fmi3_and_says_what(fmi3_build):
    out, stdout = fmi3_build  # `python build_fmus.py --out OUT --fmi 3`, run once per session (conftest.py)
    assert sorted(p.stem for p in (out / "fmus3").glob("*.fmu")) == sorted(build3.FMU3_SOURCES)
    lines = stdout.splitlines()
    for name in build3.FMU3_SOURCES:
        assert any(line.startswith(f"{name} (FMI 3.0): ") and "validate_fmu: 0 problems" in line for line in lines)
    # the all-FMI 3.0 systems are packed; the mixed ones need the FMI 2.0 FMUs and say so
    assert sorted(p.name for p in (out / "ssp3").glob("*.ssp")) == ["climb3.ssp", "heading3.ssp"]
    skipped = [line for line in lines if "skipped" in line]
    assert [line.split(":")[0] for line in skipped] == ["heading-mixed", "climb-mixed"]
    assert "RudderActuator.fmu" in skipped[0] and "--fmi 2 or --fmi all" in skipped[0]
    assert "the FMI 2.0 FMUs RudderActuator.fmu, AttitudeController.fmu in" in skipped[1]  # each FMU once
    assert not (out / "fmus").exists()  # no FMI 2.0 build asked for
    r = subprocess.run(
        [sys.executable, str(ROOT / "build_fmus.py"), "--fmi", "4"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "argument --fmi: invalid choice: '4' (choose from '2', '3', 'all')" in r.stderr


def _small_system():
    return SystemSpec(
        "small-mixed",
        [
            ComponentSpec("plant", "AuvHeadingPlant.fmu", [Connector("delta_r", "input", unit="rad")]),
            ComponentSpec("probe", "fmi3/ArrayProbe3.fmu", [Connector("k_out", "output")], fmi=3),
        ],
        [ConnectionSpec("probe.k_out", "plant.delta_r")],
        {"v": {"probe": {"k": 0.5}}},
        {"rad": {"rad": 1}},
    )


def test_build_systems3_packs_into_ssp3_and_writes_the_ssd_folder(monkeypatch, fmu_dir, fmi3_dir, tmp_path):
    out = tmp_path / "out"
    (out / "fmus").mkdir(parents=True)
    (out / "fmus3").mkdir()
    for src, dst in ((fmu_dir / "AuvHeadingPlant.fmu", out / "fmus"), (fmi3_dir / "ArrayProbe3.fmu", out / "fmus3")):
        (dst / src.name).write_bytes(src.read_bytes())
    monkeypatch.setattr(systems_fmi3, "systems3", lambda: {"small-mixed": _small_system()})
    lines = []
    paths = build3.build_systems3(out, log=lines.append, ssd_folder=tmp_path / "ssd")
    assert paths == {"small-mixed": out / "ssp3" / "small-mixed.ssp"}
    assert lines == [f"small-mixed: {out / 'ssp3' / 'small-mixed.ssp'} (1 parameter sets, SSP 1.0)"]
    assert read_ssd(str(paths["small-mixed"]), validate=True).name == "small-mixed"
    with zipfile.ZipFile(paths["small-mixed"]) as z:
        assert "resources/fmi3/ArrayProbe3.fmu" in z.namelist()
    assert (tmp_path / "ssd" / "small-mixed" / "SystemStructure.ssd").is_file()
    assert (tmp_path / "ssd" / "small-mixed" / "resources" / "probe.ssv").is_file()  # its one variant, bound


def test_build_systems3_names_the_missing_fmu(monkeypatch, tmp_path):
    monkeypatch.setattr(systems_fmi3, "systems3", lambda: {"small-mixed": _small_system()})
    with pytest.raises(
        BuildError, match=r"system small-mixed: FileNotFoundError: .*component plant needs .*AuvHeadingPlant.fmu"
    ):
        build3.build_systems3(tmp_path)
    assert not (tmp_path / "ssp3" / "small-mixed.ssp").exists()
