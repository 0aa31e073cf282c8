"""FMU failures mid-run, partial results and CSV files, clean-up."""

import glob
import json
import os
import tempfile

import numpy as np
import pytest
from master_support import RAMP, chain_system, write_system
from numpy.testing import assert_array_equal

from auvcosim.master import Result, SimulationError, simulate

FAULTY = [("u", "input", "Real"), ("y", "output", "Real")]


def _faulty_system(fixture_fmus, folder, mode):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP),
        dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.5, "mode": mode})]),
    ]
    return write_system(folder, fixture_fmus, comps, [("src.y", "pump.u")], stop=1.0, ssp=True)


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """The default temporary folder, made private to this test (other processes may share /tmp)."""
    folder = tmp_path / "default_tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _our_temp_dirs():
    return set(glob.glob(os.path.join(tempfile.gettempdir(), "auvcosim-*")))


# pythonfmu 0.7 logs through the host's callback while the escaped exception is still set (its
# cleanPyObject runs before PyErr_Fetch); CPython 3.13's ctypes reports that as an unraisable
# SystemError. It is pythonfmu's fatal path (our own FMUs never let an exception escape).
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@pytest.mark.parametrize("mode, status", [(0, "fmi2Discard"), (1, "fmi2Fatal")])
def test_fmu_failure_gives_simulation_error_with_partial_result(
    fixture_fmus, tmp_path, temp_root, private_tmp, mode, status
):
    ssp = _faulty_system(fixture_fmus, tmp_path / "f", mode)
    csv = tmp_path / "out" / "run.csv"
    before = _our_temp_dirs()
    with pytest.raises(SimulationError) as info:
        simulate(ssp, output_csv=csv, temp_dir=temp_root)
    err = info.value
    assert isinstance(err, RuntimeError)
    assert err.component == "pump"
    assert err.time == 0.5
    assert err.status == status
    assert any("pump seized at t=0.500" in line for line in err.fmu_log)
    assert "component 'pump'" in str(err) and "t=0.5" in str(err) and "pump seized" in str(err)

    partial = err.result
    assert partial.partial and partial.meta["steps"] == 5
    assert_array_equal(partial.time, np.arange(6) * 0.1)  # up to the last completed step
    assert_array_equal(partial["pump.y"], np.arange(6) * 0.1)
    assert "pump seized" in "".join(partial.fmu_log["pump"])
    if status == "fmi2Fatal":  # FMI 2.0 forbids any further call, freeInstance included
        assert any("'pump': not freed" in w for w in partial.meta["warnings"])

    assert not csv.exists()  # a partial result never has the final name
    written = csv.with_name("run.partial.csv")
    lines = written.read_text().splitlines()
    assert lines[0] == "time,src.y,src.n,src.odd,pump.u,pump.y"
    assert len(lines) == 1 + 6
    side = json.loads(csv.with_name("run.partial.json").read_text())
    assert side["status"] == "partial" and side["outcome"] == "failed" and side["component"] == "pump"
    assert side["reason"].startswith("stopped at t=0.5 s because component 'pump'")
    assert side["rows"] == 6 and side["run"]["steps"] == 5 and side["run"]["n_steps"] == 10
    assert any("pump seized" in line for line in side["fmu_log"]["pump"])
    assert partial.meta["output_csv"] == str(written)
    # no temporary file left beside them
    assert sorted(os.listdir(csv.parent)) == ["run.partial.csv", "run.partial.json"]
    assert os.listdir(temp_root) == []
    assert _our_temp_dirs() == before

    # the process is fine afterwards: the same system up to before the failure, and another system
    ok = simulate(ssp, stop_time=0.4, temp_dir=temp_root)
    assert not ok.partial and len(ok) == 5
    other = simulate(chain_system(tmp_path / "c", fixture_fmus), temp_dir=temp_root)
    assert other["int.x"][-1] == pytest.approx(3 * 0.01 * 45)
    assert os.listdir(temp_root) == []


def test_temp_folders_are_removed_without_injection(fixture_fmus, tmp_path, private_tmp):
    ssp = _faulty_system(fixture_fmus, tmp_path / "f", 0)
    seen = []
    simulate(ssp, stop_time=0.3, progress=lambda f: seen.append(_our_temp_dirs()))
    assert seen and all(len(dirs) == 3 for dirs in seen)  # in use: the .ssp's folder and one per FMU
    with pytest.raises(SimulationError):
        simulate(ssp)
    assert _our_temp_dirs() == set() and os.listdir(private_tmp) == []


def test_csv_of_a_complete_run_reads_back_exactly(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus, stop=30.0)  # 301 rows: more than one write chunk
    csv = tmp_path / "run.csv"
    r = simulate(folder, output_csv=csv)
    lines = csv.read_text().splitlines()
    assert lines[0] == ",".join(r.names)
    assert len(lines) == 1 + len(r)
    back = Result.from_csv(csv)
    assert not back.partial and back.units == r.units
    for name in r.names:  # the sidecar gives the types back: Integer and Boolean columns too
        assert back[name].dtype == r[name].dtype, name
        assert_array_equal(back[name], r[name])
    # Result.to_csv writes the same CSV
    again = r.to_csv(tmp_path / "again.csv")
    assert again.read_text() == csv.read_text()
    assert (
        json.loads((tmp_path / "again.json").read_text())["columns"]
        == json.loads((tmp_path / "run.json").read_text())["columns"]
    )


def test_to_csv_of_a_partial_result_is_marked(fixture_fmus, tmp_path):
    ssp = _faulty_system(fixture_fmus, tmp_path / "f", 0)
    with pytest.raises(SimulationError) as info:
        simulate(ssp)
    path = info.value.result.to_csv(tmp_path / "r.csv")
    assert path == tmp_path / "r.partial.csv" and not (tmp_path / "r.csv").exists()
    side = json.loads((tmp_path / "r.partial.json").read_text())
    assert side["status"] == "partial" and side["reason"].startswith("stopped at t=0.5 s")
    back = Result.from_csv(path)
    assert back.partial and len(back) == 6


def test_fmu_messages_go_to_the_logger(fixture_fmus, tmp_path, caplog):
    import logging

    ssp = _faulty_system(fixture_fmus, tmp_path / "f", 0)
    logger = logging.getLogger("test.master")
    with caplog.at_level(logging.INFO, logger="test.master"):
        with pytest.raises(SimulationError):
            simulate(ssp, logger=logger)
    assert any(
        rec.levelno == logging.ERROR and "pump: " in rec.getMessage() and "pump seized" in rec.getMessage()
        for rec in caplog.records
    )


def test_failure_in_initialization_frees_everything(fixture_fmus, tmp_path, temp_root):
    # fail_at = 0 -> the very first doStep fails; the result holds the row at t0 only
    comps = [dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.0})])]
    folder = write_system(tmp_path / "f0", fixture_fmus, comps, [])
    with pytest.raises(SimulationError) as info:
        simulate(folder, temp_dir=temp_root)
    assert info.value.time == 0.0 and len(info.value.result) == 1
    assert os.listdir(temp_root) == []
