"""Designs and distributions: structure, statistics, and bit-identical regeneration."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from test_campaign_spec import RAW

from auvcosim.build import ROOT
from auvcosim.campaign import load_spec, sample_table, table_sha256
from auvcosim.campaign.design import applied_parameters, transform
from auvcosim.campaign.spec import Distribution, parse_spec

CAMPAIGNS = ROOT / "campaigns"

# SHA-256 of the sample tables of shipped specs, computed once (CPython 3.11, numpy 2.4, scipy 1.17,
# SALib 1.6). A mismatch means the same spec would now give other samples: a library changed a
# random stream or an inverse CDF. Results stored before then keep their own table (the store never
# recomputes it), but the numbers are no longer reproducible from the spec alone: find out why first.
GOLDEN = {
    "heading-robustness.toml": "b57b3c934762b448ec7b20356eda58b67027edf41b71432aac98919a882ffd6a",
    "heading-sobol.toml": "21e7501b78936872b4f0703b850d8ced2491d0167e90e8269a79b79374fac7db",
    # 96 plants of the heading-robustness box and seed (a 96-sample Latin hypercube of the same box)
    "sample-period-box.toml": "1841be06f223a573ca61d6cb4153f08cb780b3a6b4b3dcd85e7cbaae74f2e010",
    # 27 of those 96 run (design.only): the table is the full design's, so its hash too
    "sample-period-box-fine.toml": "1841be06f223a573ca61d6cb4153f08cb780b3a6b4b3dcd85e7cbaae74f2e010",
    "quick-check.toml": "9fb23aaf3c4ce2ad73a18b07715853684b54aba98027003bb193a9b18493cbcc",
    "boundary-layer-grid.toml": "6b57f2bbef813d4f3ad50a222e29e942227486421b4ddcdcd45033025b506941",
    "climb-uncertainty.toml": "fea814780275f37f34a53d1925fd78bf885523b7e4f36d34cab40aef44185fbf",
}


def spec_with(method, samples, params=None, **design):
    raw = copy.deepcopy(RAW)
    raw["design"] = {"method": method, "samples": samples, **design}
    if method != "grid":
        raw["design"].setdefault("seed", 11)
    if params is not None:
        raw["parameters"] = params
    return parse_spec(raw, base_dir=None)


U3 = {f"plant.c{i}": {"distribution": "uniform", "low": -1.0, "high": 2.0} for i in (1, 2, 4)}


def test_montecarlo_and_lhs_are_seeded_and_inside_the_bounds():
    for method in ("montecarlo", "lhs"):
        a = sample_table(spec_with(method, 50, U3))
        b = sample_table(spec_with(method, 50, U3))
        c = sample_table(spec_with(method, 50, U3, seed=12))
        assert table_sha256(a) == table_sha256(b) != table_sha256(c)
        for v in a.values:
            assert v.min() >= -1.0 and v.max() <= 2.0


def test_lhs_puts_one_point_in_each_stratum_of_each_parameter():
    t = sample_table(spec_with("lhs", 40, U3))
    for j in range(3):
        strata = np.floor(t.unit[:, j] * 40).astype(int)
        assert sorted(strata) == list(range(40))


def test_saltelli_rows_are_salib_cross_matrices():
    t = sample_table(spec_with("saltelli", 8 * 5, U3))  # N = 8, D = 3: N*(D+2)
    u = t.unit.reshape(8, 5, 3)
    a, b = u[:, 0, :], u[:, 4, :]
    for k in range(3):  # row k+1 of each block is A with column k from B
        expect = a.copy()
        expect[:, k] = b[:, k]
        np.testing.assert_array_equal(u[:, k + 1, :], expect)


def test_morris_trajectories_move_one_parameter_at_a_time_by_delta():
    t = sample_table(spec_with("morris", 6 * 4, U3, levels=4))  # 6 trajectories of D+1 = 4 points
    delta = 4 / (2 * (4 - 1))
    for traj in t.unit.reshape(6, 4, 3):
        steps = np.diff(traj, axis=0)
        assert (np.count_nonzero(steps, axis=1) == 1).all()
        np.testing.assert_allclose(np.abs(steps[steps != 0]), delta, atol=1e-12)
        assert set(np.round(traj.ravel() * 3, 9)) <= {0.0, 1.0, 2.0, 3.0}


def test_grid_is_full_factorial_last_parameter_fastest():
    params = {
        "controller.phi": {"distribution": "loguniform", "low": 0.1, "high": 10.0, "points": 3},
        "controller.k": {"distribution": "levels", "values": [0.0, 0.5]},
    }
    t = sample_table(spec_with("grid", 6, params))
    np.testing.assert_allclose(t.values[0], [0.1, 0.1, 1.0, 1.0, 10.0, 10.0], rtol=1e-15)
    np.testing.assert_array_equal(t.values[1], [0.0, 0.5] * 3)
    assert t.values[0][0] == 0.1 and t.values[0][-1] == 10.0  # the bounds exactly


@pytest.mark.parametrize(
    "dist,mean,std",
    [
        (Distribution("uniform", low=2.0, high=5.0), 3.5, 3.0 / math.sqrt(12)),
        (Distribution("normal", mean=1.0, std=0.25), 1.0, 0.25),
        (
            Distribution("truncnormal", mean=0.0, std=1.0, low=-0.5, high=2.0),
            stats.truncnorm.mean(-0.5, 2.0),
            stats.truncnorm.std(-0.5, 2.0),
        ),
        (  # mostly in the upper tail: the mirrored branch
            Distribution("truncnormal", mean=0.0, std=1.0, low=2.0, high=4.0),
            stats.truncnorm.mean(2.0, 4.0),
            stats.truncnorm.std(2.0, 4.0),
        ),
        (Distribution("loguniform", low=0.01, high=1.0), 0.99 / math.log(100), None),
        (Distribution("levels", values=(1.0, 2.0, 6.0)), 3.0, None),
    ],
)
def test_inverse_cdfs_give_the_distributions(dist, mean, std):
    u = (np.arange(200_000) + 0.5) / 200_000  # midpoints: a deterministic quadrature of the CDF
    x = transform(dist, u)
    assert np.isfinite(x).all()
    assert abs(x.mean() - mean) < 1e-3 * max(1.0, abs(mean))
    if std is not None:
        assert abs(x.std() - std) < 1e-3 * std
    if dist.kind in ("truncnormal", "uniform", "loguniform"):
        assert x.min() >= dist.low and x.max() <= dist.high
    if dist.kind == "truncnormal":
        np.testing.assert_allclose(x[::997], stats.truncnorm.ppf(u[::997], dist.low, dist.high), rtol=1e-9)
    if dist.kind == "levels":
        assert np.unique(x, return_counts=True)[1].tolist() == [66_667, 66_666, 66_667]  # 1/3 each


def test_normal_is_finite_at_the_ends_of_the_unit_interval():
    x = transform(Distribution("normal", mean=0.0, std=1.0), np.array([0.0, 1.0]))
    assert np.isfinite(x).all() and x[0] < -8 and x[1] > 8


def test_relative_parameters_scale_each_variants_nominal():
    spec = parse_spec(copy.deepcopy(RAW), base_dir=None)
    t = sample_table(spec)
    row = t.row(3)
    applied = applied_parameters(spec, row, {"plant.c3": 104.3})
    assert applied["plant.c3"] == row["plant.c3"] * 104.3
    assert applied["actuator.b_l"] == row["actuator.b_l"]  # absolute: as sampled
    assert 0.7 <= row["plant.c3"] <= 1.3


def test_shipped_specs_are_valid_for_their_systems(ssp_dir):
    from auvcosim.campaign import check_against_system
    from auvcosim.master import load_system

    systems = {name: load_system(ssp_dir / name) for name in ("heading.ssp", "climb.ssp")}
    names = sorted(p.name for p in CAMPAIGNS.glob("*.toml"))
    assert set(GOLDEN) <= set(names)
    for name in names:
        spec = load_spec(CAMPAIGNS / name)
        # a built system: build/ssp (pythonfmu FMUs) or build/native/ssp (the native C FMUs, equal bit for bit)
        assert spec.system.parent.name == "ssp" and spec.system.parent.parent.name in ("build", "native"), name
        if spec.system.parent.parent.name == "native":
            assert spec.system.parent.parent.parent.name == "build", name
        check_against_system(spec, systems[spec.system.name])
        if name in GOLDEN:
            assert table_sha256(sample_table(spec)) == GOLDEN[name], name


def test_a_new_interpreter_regenerates_the_same_table_bit_for_bit(tmp_path):
    code = (
        "import json, sys; from auvcosim.campaign import load_spec, sample_table, table_sha256; "
        "print(json.dumps({f: table_sha256(sample_table(load_spec(f))) for f in sys.argv[1:]}))"
    )
    files = [str(CAMPAIGNS / n) for n in GOLDEN]
    env = {"PYTHONPATH": str(ROOT / "src"), "PYTHONHASHSEED": "12345", "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code, *files], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == {f: GOLDEN[Path(f).name] for f in files}
