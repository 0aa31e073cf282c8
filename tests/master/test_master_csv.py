"""The results CSV loads in common tools with no options; the sidecar says the rest."""

import csv
import json

import numpy as np
import pytest
from master_support import FAULTY, RAMP, write_system
from numpy.testing import assert_allclose, assert_array_equal

from auvcosim.master import Result, SimulationError, simulate


@pytest.fixture(scope="module")
def mixed(fixture_fmus, tmp_path_factory):
    """ramp (Real y, Integer n, Boolean odd) -> types FMU (Integer and Boolean feedthrough)."""
    folder = tmp_path_factory.mktemp("mixed")
    return write_system(
        folder / "s",
        fixture_fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": 0.5})]),
            dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.75})]),
        ],
        [("src.y", "pump.u")],
        stop=1.0,
        ssp=True,
    )


def _runs(mixed, tmp_path):
    complete = simulate(mixed, output_csv=tmp_path / "ok.csv", parameters={"pump.fail_at": 10.0})
    with pytest.raises(SimulationError) as info:
        simulate(mixed, output_csv=tmp_path / "bad.csv")
    return complete, info.value.result


def test_results_load_in_pandas_numpy_and_csv_without_options(mixed, tmp_path):
    pandas = pytest.importorskip("pandas")
    complete, partial = _runs(mixed, tmp_path)
    for path, r in ((tmp_path / "ok.csv", complete), (tmp_path / "bad.partial.csv", partial)):
        frame = pandas.read_csv(path)
        assert list(frame.columns) == r.names
        exact = pandas.read_csv(path, converters={name: float for name in r.names})
        for name in r.names:
            # before pandas 3 the default float parser, and the Python engine too, are not correctly
            # rounded: 1 ulp off at times (pandas 2.3.3 on CPython 3.10: 0.30000000000000004 read as
            # 0.3); float() per column gives the floats back bit for bit with any pandas
            # (float_precision="round_trip" did before pandas 3, which deprecates it).
            assert_allclose(frame[name].to_numpy(), r[name], rtol=2.3e-16, atol=0, err_msg=name)
            assert_array_equal(exact[name].to_numpy(), r[name], err_msg=name)
        table = np.genfromtxt(path, delimiter=",", names=True)
        assert len(table) == len(r)
        assert_array_equal(table["time"], r.time)
        assert_array_equal(table[table.dtype.names[1]], r["src.y"])  # numpy drops the '.' from names
        rows = list(csv.DictReader(open(path, newline="")))
        assert len(rows) == len(r) and [float(x["src.y"]) for x in rows] == r["src.y"].tolist()
        assert {row["src.odd"] for row in rows} <= {"0", "1"}


def test_sidecar_describes_the_run(mixed, tmp_path):
    complete, partial = _runs(mixed, tmp_path)
    ok = json.loads((tmp_path / "ok.json").read_text())
    assert ok["format"] == "auvcosim-result-sidecar/1" and ok["csv"] == "ok.csv"
    assert ok["status"] == "complete" and ok["outcome"] == "complete" and ok["reason"] is None
    assert ok["rows"] == 11 and ok["time"] == 1.0
    assert [(c["name"], c["type"]) for c in ok["columns"]][:4] == [
        ("time", "Real"),
        ("src.y", "Real"),
        ("src.n", "Integer"),
        ("src.odd", "Boolean"),
    ]
    run = ok["run"]
    assert run["system"] == "test" and run["parameter_set"] == "base" and run["parameters"] == {"pump.fail_at": 10.0}
    assert run["algorithm"] == "gauss-seidel" and run["base_step"] == 0.1 and run["steps"] == run["n_steps"] == 10
    assert set(ok["timing"]) >= {"load_s", "instantiate_s", "steps_s", "run_s"}
    assert set(ok["versions"]) >= {"auvcosim", "python", "fmpy", "numpy"}
    bad = json.loads((tmp_path / "bad.partial.json").read_text())
    assert bad["status"] == "partial" and bad["outcome"] == "failed" and bad["component"] == "pump"
    assert bad["reason"].startswith("stopped at t=0.8 s because component 'pump': fmi2DoStep returned fmi2Discard")
    assert bad["rows"] == 9 and bad["run"]["steps"] == 8
    assert not (tmp_path / "bad.csv").exists() and not (tmp_path / "bad.json").exists()
    back = Result.from_csv(tmp_path / "bad.partial.csv")
    assert back.partial and back.meta["status"] == "failed" and back["src.n"].dtype == np.int32


def test_a_completed_rerun_supersedes_the_partial_result(mixed, tmp_path):
    with pytest.raises(SimulationError):
        simulate(mixed, output_csv=tmp_path / "r.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.partial.csv", "r.partial.json"]
    simulate(mixed, output_csv=tmp_path / "r.csv", parameters={"pump.fail_at": 10.0})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.json"]


def test_from_csv_without_sidecar_reads_floats(tmp_path):
    (tmp_path / "x.csv").write_text("time,a.b\n0,1.5\n0.1,2.5\n")
    r = Result.from_csv(tmp_path / "x.csv")
    assert r.names == ["time", "a.b"] and r["a.b"].tolist() == [1.5, 2.5] and not r.partial
    (tmp_path / "y.csv").write_text("time,a.b\n0,1.5,3\n")
    with pytest.raises(ValueError, match=r"data row 1 has 3 values for 2 columns"):
        Result.from_csv(tmp_path / "y.csv")
