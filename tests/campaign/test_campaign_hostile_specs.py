"""A corpus of hostile specs: each is refused before anything runs (exit 2, one line per problem, no folder).

Each case changes the small valid spec of ``campaign_support.BASE``: ``(old, new)`` replaces the first
``old``, a string is appended. The expected text is a fragment of the refusal; ``lines`` the number of
problems when the case holds several.
"""

import pytest
from campaign_support import BASE

from auvcosim import cli

LONG = "v" * 300
CASES = [
    # run settings that no run could use
    ("stop-time-huge", ("stop_time = 2.0", "stop_time = 1e300"), "the run is refused: experiment: 0 .. 1e+300 s"),
    ("step-tiny", ("stop_time = 2.0", "stop_time = 2.0\nstep = 1e-300"), "macro steps, more than the limit"),
    ("step-not-dividing", ("stop_time = 2.0", "stop_time = 2.0\nstep = 0.0007"), "not an integer multiple of the step"),
    (
        "record-interval-odd",
        '[record]\nsignals = ["plant.psi"]\ninterval = 0.0015\n',
        "output interval 0.0015 s is not a multiple",
    ),
    (
        "timeout-huge",
        ("stop_time = 2.0", "stop_time = 2.0\ntimeout = 1e300"),
        "run.timeout: 1e+300 s is over the limit",
    ),
    ("timeout-11-days", ("stop_time = 2.0", "stop_time = 2.0\ntimeout = 950400.0"), "over the limit of 604800 s"),
    ("timeout-zero", ("stop_time = 2.0", "stop_time = 2.0\ntimeout = 0"), "run.timeout: must be > 0"),
    ("timeout-negative", ("stop_time = 2.0", "stop_time = 2.0\ntimeout = -1.0"), "run.timeout: must be > 0"),
    ("timeout-nan", ("stop_time = 2.0", "stop_time = 2.0\ntimeout = nan"), "run.timeout"),
    ("retries-negative", ("stop_time = 2.0", "stop_time = 2.0\nretries = -1"), "run.retries"),
    ("retries-float", ("stop_time = 2.0", "stop_time = 2.0\nretries = 1.5"), "run.retries"),
    ("retries-bool", ("stop_time = 2.0", "stop_time = 2.0\nretries = true"), "run.retries"),
    ("algorithm-unknown", ("stop_time = 2.0", 'stop_time = 2.0\nalgorithm = "rk4"'), "run.algorithm"),
    ("start-negative", ("stop_time = 2.0", "stop_time = 2.0\nstart_time = -1.0"), "run.start_time"),
    ("start-after-stop", ("stop_time = 2.0", "stop_time = 2.0\nstart_time = 3.0"), "must be after run.start_time"),
    ("stop-zero", ("stop_time = 2.0", "stop_time = 0.0"), "run.stop_time: must be > 0"),
    ("stop-string", ("stop_time = 2.0", 'stop_time = "2"'), "run.stop_time"),
    ("stop-inf", ("stop_time = 2.0", "stop_time = inf"), "run.stop_time"),
    ("run-key-typo", ("stop_time = 2.0", "stop_tme = 2.0"), "did you mean 'stop_time'?"),
    # sizes: refused before any sampler runs
    ("samples-10e12", ("samples = 8", "samples = 1000000000000"), "over the limit of 1000000 runs"),
    ("samples-just-over", ("samples = 8", "samples = 500001"), "1000002 runs, over the limit of 1000000 runs"),
    (
        "saltelli-2e40",
        ('method = "lhs"\nsamples = 8', 'method = "saltelli"\nsamples = 4398046511104'),
        "over the limit of 1000000 runs",
    ),
    (
        "grid-1e9",
        [
            ('method = "lhs"\nsamples = 8\nseed = 7', 'method = "grid"'),
            ("high = 1.3", "high = 1.3\npoints = 1000000000"),
            (
                '"truncnormal"\nmean = 0.0227\nstd = 0.01\nlow = 0.0087\nhigh = 0.0524',
                '"levels"\nvalues = [0.01, 0.02]',
            ),
        ],
        "2000000000 samples x 2 variants",
    ),
    (
        "morris-1e12-trajectories",
        ('method = "lhs"\nsamples = 8', 'method = "morris"\ntrajectories = 1000000000000'),
        "over the limit of 1000000 runs",
    ),
    ("samples-zero", ("samples = 8", "samples = 0"), "design.samples: must be >= 1"),
    ("samples-negative", ("samples = 8", "samples = -5"), "design.samples"),
    ("samples-bool", ("samples = 8", "samples = true"), "design.samples"),
    ("samples-string", ("samples = 8", 'samples = "8"'), "design.samples"),
    ("samples-float", ("samples = 8", "samples = 8.5"), "design.samples"),
    ("seed-negative", ("seed = 7", "seed = -1"), "design.seed"),
    ("seed-2e63", ("seed = 7", "seed = 9223372036854775808"), "design.seed"),
    ("seed-missing", ("seed = 7\n", ""), "design.seed: is required"),
    ("method-missing", ('method = "lhs"\n', ""), "design.method: is required"),
    ("method-unknown", ('method = "lhs"', 'method = "sobol"'), "unknown design 'sobol'"),
    ("second-order-on-lhs", ("seed = 7", "seed = 7\nsecond_order = true"), "applies to the saltelli design only"),
    ("levels-on-lhs", ("seed = 7", "seed = 7\nlevels = 4"), "applies to the morris design only"),
    ("trajectories-on-lhs", ("seed = 7", "seed = 7\ntrajectories = 4"), "applies to the morris design only"),
    ("design-key-typo", ("seed = 7", "seed = 7\nsampels = 3"), "did you mean 'samples'?"),
    ("saltelli-not-fitting", ('method = "lhs"\nsamples = 8', 'method = "saltelli"\nsamples = 10'), "power of two"),
    ("morris-not-fitting", ('method = "lhs"\nsamples = 8', 'method = "morris"\nsamples = 7'), "trajectories"),
    # bounds that overflow or mean nothing
    ("relative-high-1e307", ("high = 1.3", "high = 1e307"), "reaches an infinite value"),
    (
        "absolute-bounds-max-float",
        ("low = 0.0087\nhigh = 0.0524", "low = -1.7e308\nhigh = 1.7e308"),
        "too wide to sample",
    ),
    ("low-above-high", ("high = 1.3", "high = 0.5"), "must be greater than low"),
    ("low-nan", ("low = 0.7", "low = nan"), 'parameters."plant.c3".low'),
    ("high-inf", ("high = 1.3", "high = inf"), 'parameters."plant.c3".high'),
    ("std-zero", ("std = 0.01", "std = 0.0"), 'parameters."actuator.b_l".std: must be > 0'),
    ("truncnormal-far", ("mean = 0.0227", "mean = 5.0"), "more than 8 std from the mean"),
    (
        "loguniform-nonpositive",
        ('distribution = "uniform"\nlow = 0.7', 'distribution = "loguniform"\nlow = 0.0'),
        "must be > 0",
    ),
    ("distribution-typo", ('distribution = "uniform"', 'distribution = "unifrom"'), "unknown distribution 'unifrom'"),
    ("distribution-missing", ('distribution = "uniform"\n', ""), "distribution: is required"),
    ("mean-on-uniform", ("high = 1.3", "high = 1.3\nmean = 1.0"), "does not apply to distribution 'uniform'"),
    ("points-on-lhs", ("high = 1.3", "high = 1.3\npoints = 3"), "applies to the grid design only"),
    ("param-key-typo", ("high = 1.3", "high = 1.3\nrelatve = true"), "did you mean 'relative'?"),
    (
        "levels-empty",
        ('distribution = "uniform"\nlow = 0.7\nhigh = 1.3', 'distribution = "levels"\nvalues = []'),
        "values",
    ),
    (
        "levels-repeated",
        ('distribution = "uniform"\nlow = 0.7\nhigh = 1.3', 'distribution = "levels"\nvalues = [1.0, 1.0]'),
        "repeated level",
    ),
    (
        "levels-mixed",
        ('distribution = "uniform"\nlow = 0.7\nhigh = 1.3', 'distribution = "levels"\nvalues = [1.0, true]'),
        "all numbers or all booleans",
    ),
    (
        "levels-bool-relative",
        ('distribution = "uniform"\nlow = 0.7\nhigh = 1.3', 'distribution = "levels"\nvalues = [false, true]'),
        "boolean levels cannot be relative",
    ),
    # names
    ("variant-newline", ("[variants.pid]", '[variants."pid\\n"]'), "a variant name is 1 to 64"),
    ("variant-300-chars", ("[variants.pid]", f"[variants.{LONG}]"), "a variant name is 1 to 64"),
    ("variant-slash", ("[variants.pid]", '[variants."../pid"]'), "a variant name is 1 to 64"),
    ("variant-space", ("[variants.pid]", '[variants."p i d"]'), "a variant name is 1 to 64"),
    ("variant-empty", ("[variants.pid]", '[variants.""]'), "a variant name is 1 to 64"),
    ("variant-unicode", ("[variants.pid]", '[variants."pïd"]'), "a variant name is 1 to 64"),
    ("variant-set-typo", ('parameter_set = "C-pid"', 'parameter_set = "C-pidd"'), "did you mean 'C-pid'?"),
    ("variant-key-typo", ('parameter_set = "C-pid"', 'parameterset = "C-pid"'), "did you mean 'parameter_set'?"),
    ("variant-step-zero", ('parameter_set = "C-pid"', 'parameter_set = "C-pid"\nstep = 0.0'), "variants.pid.step"),
    ("variant-algorithm", ('parameter_set = "C-pid"', 'parameter_set = "C-pid"\nalgorithm = "euler"'), "algorithm"),
    (
        "variant-overrides-sampled",
        ('parameter_set = "C-pid"', 'parameter_set = "C-pid"\nparameters = {{ "plant.c3" = 2.0 }}'),
        "cannot override it",
    ),
    (
        "variant-override-nan",
        ('parameter_set = "C-pid"', 'parameter_set = "C-pid"\nparameters = {{ "plant.c1" = nan }}'),
        "must be a finite number",
    ),
    (
        "variant-override-unknown",
        ('parameter_set = "C-pid"', 'parameter_set = "C-pid"\nparameters = {{ "plant.c11" = 1.0 }}'),
        "unknown variable 'c11'",
    ),
    ("param-no-dot", ('[parameters."plant.c3"]', '[parameters."c3"]'), "must be a signal named component.variable"),
    ("param-newline", ('[parameters."plant.c3"]', '[parameters."plant.c3\\n"]'), "must be a signal named"),
    ("param-unknown-variable", ('[parameters."plant.c3"]', '[parameters."plant.c33"]'), "did you mean 'plant.c3'?"),
    ("param-unknown-component", ('[parameters."plant.c3"]', '[parameters."plnt.c3"]'), "did you mean 'plant'?"),
    ("param-an-output", ('[parameters."plant.c3"]', '[parameters."plant.psi"]'), "cannot be tuned"),
    ("system-set-typo", ('parameter_set = "C-asmc-robust-bl"', 'parameter_set = "C-asmc-robust-b"'), "did you mean"),
    ("top-key-typo", ('name = "t"', 'nmae = "t"'), "did you mean 'name'?"),
    ("name-number", ('name = "t"', "name = 5"), "name"),
    ("description-number", ('name = "t"', 'name = "t"\ndescription = 5'), "description: must be a string"),
    # the system
    ("system-missing-file", ('path = "{ssp}"', 'path = "no/such.ssp"'), "does not exist"),
    ("system-a-toml", ('path = "{ssp}"', 'path = "spec1.toml"'), "must be an .ssp archive"),
    ("system-path-missing", ('path = "{ssp}"\n', ""), "system.path: is required"),
    # metrics
    ("error-unknown-signal", ('error = ["plant.psi"', 'error = ["plant.psii"'), "did you mean 'plant.psi'?"),
    ("error-three", ('error = ["plant.psi", ', 'error = ["plant.psi", "plant.r", '), "metrics.error"),
    ("error-not-a-signal", ('error = ["plant.psi", "controller.psi_d"]', 'error = "psi"'), "metrics.error[0]"),
    ("actuator-limit-negative", ("actuator_limit = 0.20943951023931956", "actuator_limit = -0.2"), "must be > 0"),
    (
        "final-duplicate",
        ('final = ["controller.b_hat"]', 'final = ["controller.b_hat", "controller.b_hat"]'),
        "duplicate",
    ),
    ("settle-after-stop", ("settle_time = 1.0", "settle_time = 5.0"), "is not before the stop time"),
    ("metrics-key-typo", ("settle_time = 1.0", "settle_tim = 1.0"), "did you mean 'settle_time'?"),
    ("record-empty", "[record]\nsignals = []\n", "record.signals"),
    ("record-duplicate", '[record]\nsignals = ["plant.psi", "plant.psi"]\n', "names a signal twice"),
    ("record-interval-negative", '[record]\nsignals = ["plant.psi"]\ninterval = -1.0\n', "record.interval"),
    ("record-unknown-signal", '[record]\nsignals = ["plant.yaw"]\n', "record.signals[0]"),
    # several problems at once: every one listed, one line each
    (
        "three-problems",
        ("samples = 8\nseed = 7", "samples = 0\nseed = -3\nsampels = 3"),
        ("design.samples", "design.seed", "did you mean 'samples'?"),
    ),
    (
        "field-and-system-problems-together",
        [("samples = 8", "samples = 0"), ('[parameters."plant.c3"]', '[parameters."plant.c33"]')],
        ("design.samples: must be >= 1", "did you mean 'plant.c3'?"),
    ),
    (
        "field-problem-and-unknown-set-together",
        [("seed = 7", "seed = -7"), ('parameter_set = "C-pid"', 'parameter_set = "C-pdi"')],
        ("design.seed", "did you mean 'C-pid'?"),
    ),
    (
        "three-sections-at-once",
        ("samples = 8", "samples = 0\n[metrics.typo]"),
        ("design.samples", "design.seed: is required", "metrics.typo: unknown key"),
    ),
]


def _apply(change):
    if isinstance(change, str):
        return BASE + change
    text = BASE
    for old, new in change if isinstance(change, list) else [change]:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("change,expect", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_hostile_spec_is_refused_before_anything_runs(write_spec, tmp_path, capsys, change, expect):
    spec = write_spec(_apply(change))
    out = tmp_path / "out"
    status = cli.main(["campaign", "run", str(spec), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.rstrip("\n").split("\n")
    assert lines[0] == "auvcosim: error: the campaign spec is invalid:", err
    problems = lines[1:]
    assert problems and all(p.startswith("  ") and ": " in p for p in problems), err
    for fragment in (expect,) if isinstance(expect, str) else expect:
        assert any(fragment in p for p in problems), err
    assert "Traceback" not in err
    assert not out.exists()  # nothing was made
