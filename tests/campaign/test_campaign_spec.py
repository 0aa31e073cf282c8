"""Campaign specs: every bad field is refused with its name, before any run."""

import copy
import sys

import pytest
from campaign_support import BASE

from auvcosim.campaign import SpecError, check_against_system, load_spec
from auvcosim.campaign.spec import parse_spec

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

RAW = tomllib.loads(BASE.format(ssp="heading.ssp"))
DELETE = object()


def mutated(changes):
    raw = copy.deepcopy(RAW)
    for path, value in changes.items():
        node = raw
        keys = path.split("/")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is DELETE:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    return raw


def problems_of(changes):
    with pytest.raises(SpecError) as info:
        parse_spec(mutated(changes), base_dir=None)
    assert isinstance(info.value, ValueError)
    return info.value.problems


def test_base_spec_is_valid_and_normalized():
    spec = parse_spec(copy.deepcopy(RAW), base_dir=None)
    assert [v.name for v in spec.variants] == ["pid", "robust"]
    assert spec.parameter_names() == ["plant.c3", "actuator.b_l"]
    assert spec.design.samples == 8 and spec.design.seed == 7
    assert spec.run.timeout > 0 and spec.run.retries >= 0
    assert spec.metrics.columns()[:4] == ["IAE", "ISE", "ITAE", "max_abs_e_after"]
    assert "final.controller.b_hat" in spec.metrics.columns()
    assert len(spec.sha256()) == 64


def test_hash_ignores_where_the_files_are_but_not_what_they_say(tmp_path, write_spec):
    a = load_spec(write_spec())
    moved = tmp_path / "elsewhere" / "spec.toml"
    moved.parent.mkdir()
    moved.write_text(write_spec().read_text())
    assert load_spec(moved).sha256() == a.sha256()
    assert load_spec(moved, samples=16).sha256() != a.sha256()
    assert load_spec(moved, stop_time=3.0).run.stop_time == 3.0


@pytest.mark.parametrize(
    "changes,field,phrase",
    [
        ({"colour": "red"}, "colour", "unknown key"),
        ({"design/method": "sobol"}, "design.method", "unknown design 'sobol'"),
        ({"design/seed": DELETE}, "design.seed", "is required"),
        ({"design/samples": 0}, "design.samples", "must be >= 1"),
        ({"parameters/plant.c3/distribution": "gamma"}, 'parameters."plant.c3".distribution', "unknown distribution"),
        ({"parameters/plant.c3/low": 2.0}, 'parameters."plant.c3".high', "must be greater than low"),
        ({"parameters/plant.c3/spread": 0.3}, 'parameters."plant.c3".spread', "unknown key"),
        ({"parameters/plant.c3/mean": 1.0}, 'parameters."plant.c3".mean', "does not apply to distribution 'uniform'"),
        ({"parameters/actuator.b_l/std": -1.0}, 'parameters."actuator.b_l".std', "must be > 0"),
        ({"parameters/actuator.b_l/mean": 5.0}, 'parameters."actuator.b_l"', "more than 8 std"),
        (
            {"parameters/plant.c3": {"distribution": "loguniform", "low": 0.0, "high": 2.0}},
            'parameters."plant.c3".low',
            "must be > 0",
        ),
        (
            {"parameters/plant.c3": {"distribution": "levels", "values": []}},
            'parameters."plant.c3".values',
            "non-empty",
        ),
        (
            {"parameters/plant.c3": {"distribution": "levels", "values": [1.0, 1.0]}},
            'parameters."plant.c3".values',
            "repeated level",
        ),
        ({"parameters/psi": {"distribution": "uniform", "low": 0, "high": 1}}, "parameters.psi", "component.variable"),
        ({"design/method": "saltelli", "design/samples": 12}, "design.samples", "N*(4) rows with N a power of two"),
        ({"design/method": "saltelli", "design/samples": 24}, "design.samples", "e.g. 8, 16, 32"),
        ({"design/method": "saltelli", "design/second_order": True}, "design.samples", "N*(6)"),
        ({"design/method": "morris", "design/samples": 8}, "design.samples", "trajectories*(3)"),
        ({"design/method": "morris", "design/samples": 9, "design/levels": 5}, "design.levels", "even number"),
        ({"design/method": "lhs", "design/levels": 4}, "design.levels", "morris design only"),
        ({"design/method": "grid", "design/seed": DELETE}, 'parameters."plant.c3".points', "is required by the grid"),
        (
            {
                "design/method": "grid",
                "design/seed": DELETE,
                "design/samples": 3,
                "parameters/plant.c3/points": 2,
                "parameters/actuator.b_l": {"distribution": "levels", "values": [1, 2]},
            },
            "design.samples",
            "product of the levels is 4",
        ),  # fmt: skip
        ({"design/method": "grid", "design/samples": DELETE}, "design.seed", "draws nothing at random"),
        ({"variants/pid/parameter_set": 3}, "variants.pid.parameter_set", "non-empty string"),
        ({"variants/pid/parameters": {"plant.c3": 100.0}}, 'variants.pid.parameters."plant.c3"', "also an uncertain"),
        ({"variants/pid/step": -0.001}, "variants.pid.step", "must be > 0"),
        ({"variants/bad name": {}}, 'variants."bad name"', "letters, digits"),
        ({"run/algorithm": "euler"}, "run.algorithm", "not one of gauss-seidel, jacobi"),
        ({"run/stop_time": 0.0}, "run.stop_time", "must be > 0"),
        ({"run/timeout": "long"}, "run.timeout", "must be a number"),
        ({"metrics/error": ["plant.psi", "a.b", "c.d"]}, "metrics.error", "list [a, b] of two signals"),
        ({"metrics/actuator_limit": DELETE}, "metrics.actuator_limit", "is required with metrics.actuator"),
        ({"metrics/final": ["controller.b_hat", "controller.b_hat"]}, "metrics.final[1]", "duplicate signal"),
        ({"metrics": DELETE}, "metrics", "is required"),
        ({"metrics/error_bound": 0.0}, "metrics.error_bound", "must be > 0"),
        ({"record": {"signals": []}}, "record.signals", "non-empty list"),
        ({"record": {"signals": ["plant.psi"], "every": 2}}, "record.every", "unknown key"),
        ({"record": {"signals": ["plant.psi"], "interval": 0}}, "record.interval", "must be > 0"),
    ],
)
def test_static_problems_name_the_field(changes, field, phrase):
    found = problems_of(changes)
    assert any(p.startswith(f"{field}:") and phrase in p for p in found), found


def test_every_problem_is_reported_at_once():
    found = problems_of({"design/seed": DELETE, "run/algorithm": "euler", "parameters/plant.c3/low": 5.0})
    assert len(found) == 3, found


def test_toml_syntax_errors_and_duplicate_keys_are_spec_errors(tmp_path):
    bad = tmp_path / "dup.toml"
    bad.write_text('[parameters."plant.c3"]\ndistribution = "uniform"\n[parameters."plant.c3"]\nlow = 1\n')
    with pytest.raises(SpecError, match="not valid TOML"):
        load_spec(bad)
    with pytest.raises(SpecError, match="cannot be read"):
        load_spec(tmp_path / "missing.toml")


@pytest.fixture(scope="module")
def heading_system(heading_ssp):
    from auvcosim.master import load_system

    return load_system(heading_ssp)


@pytest.mark.parametrize(
    "changes,field,phrase",
    [
        (
            {"parameters/plnt.c3": {"distribution": "uniform", "low": 0, "high": 1}},
            'parameters."plnt.c3"',
            "unknown component 'plnt'",
        ),  # fmt: skip
        (
            {"parameters/plant.c33": {"distribution": "uniform", "low": 0, "high": 1}},
            'parameters."plant.c33"',
            "unknown variable 'c33'",
        ),  # fmt: skip
        (
            {"parameters/plant.psi": {"distribution": "uniform", "low": 0, "high": 1}},
            'parameters."plant.psi"',
            "cannot be tuned (causality 'output'",
        ),  # fmt: skip
        (
            {"parameters/actuator.b_l": {"distribution": "uniform", "low": -0.01, "high": 0.02}},
            'parameters."actuator.b_l"',
            "below the FMU's minimum 0",
        ),
        (
            {"parameters/actuator.b_l": {"distribution": "uniform", "low": 0.5, "high": 80.0, "relative": True}},
            'parameters."actuator.b_l"',
            "relative uniform in variant 'pid' (nominal 0.0226893) reaches 1.81514, above the FMU's maximum 1.5708",
        ),
        (
            {"parameters/plant.n_substeps": {"distribution": "uniform", "low": 1, "high": 3}},
            'parameters."plant.n_substeps"',
            "is Integer: use levels of integers",
        ),  # fmt: skip
        (
            {"parameters/plant.disturbance": {"distribution": "levels", "values": [1.0, 2.0]}},
            'parameters."plant.disturbance"',
            "is Boolean",
        ),  # fmt: skip
        ({"variants/pid/parameter_set": "C-nope"}, "variants.pid.parameter_set", "unknown variant"),
        ({"system/parameter_set": "nope"}, "system.parameter_set", "available: 'C-asmc-do-aw-robust-bl'"),
        ({"variants/pid/parameters": {"controller.kp": True}}, 'variants.pid.parameters."controller.kp"', "is Real"),
        (
            {"variants/pid/parameters": {"controller.u": 1.0}},
            'variants.pid.parameters."controller.u"',
            "cannot be tuned",
        ),  # fmt: skip
        ({"metrics/error": ["plant.psi", "controller.psi_dd"]}, "metrics.error[1]", "unknown variable 'psi_dd'"),
        ({"metrics/actuator": "rudder.delta_r"}, "metrics.actuator", "unknown component 'rudder'"),
        ({"record": {"signals": ["plant.psi", "plant.omega"]}}, "record.signals[1]", "unknown variable 'omega'"),
    ],
)
def test_system_problems_name_the_field(heading_system, changes, field, phrase):
    spec = parse_spec(mutated(changes), base_dir=None)
    with pytest.raises(SpecError) as info:
        check_against_system(spec, heading_system)
    assert any(p.startswith(f"{field}:") and phrase in p for p in info.value.problems), info.value.problems


def test_base_spec_passes_the_system_checks(heading_system):
    check_against_system(parse_spec(copy.deepcopy(RAW), base_dir=None), heading_system)
