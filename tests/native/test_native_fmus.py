"""Each native FMU alone against its pythonfmu twin through fmpy's FMU2Slave, call by call: the same
status (see native_fmu_util.effective), the same log messages and bit for bit the same values, for
random parameters (within and, now and then, outside their bounds) and random inputs, with fixed and
variable communication steps (hypothesis), and for every parameter refusal."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from native_fmu_util import NATIVE, Driver, effective

from auvcosim.native.build import fmu_class, native_id

# input name -> (centre, half width) of the random inputs (SI)
INPUT_RANGES = {"T": (540.0, 200.0), "y": (-30.0, 5.0), "y_dot": (0.0, 1.0)}
STEPS = (1e-3, 2.5e-3, 0.01, 0.0137, 0.05)


@pytest.fixture(scope="module")
def pairs(native_dir, tmp_path_factory):
    """{FMU class name: (pythonfmu unzip dir, native unzip dir)}."""
    from fmpy import extract

    out = {}
    for name in NATIVE:
        py = extract(str(native_dir / "fmus" / f"{name}.fmu"), unzipdir=str(tmp_path_factory.mktemp(name)))
        nat = extract(
            str(native_dir / "native" / "fmus" / f"{native_id(name)}.fmu"),
            unzipdir=str(tmp_path_factory.mktemp(native_id(name))),
        )
        out[name] = (py, nat)
    return out


def _same(a, b):
    """Equal as FMI results: floats bit for bit (NaN equal to NaN), everything else with ==."""
    if isinstance(a, float) and isinstance(b, float):
        return a.hex() == b.hex() or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def run_both(pair, script):
    """Run ``script(driver)`` (a generator of calls) on both FMUs; assert every call equal; return the records."""
    py_dir, nat_dir = pair
    records = []
    pending = None  # an initialization-mode read the pythonfmu FMU answered with start values
    drivers = [Driver(py_dir, "inst"), Driver(nat_dir, "inst")]
    try:
        for calls in zip(*(script(d) for d in drivers)):
            (label, (s_py, v_py, m_py)), (_, (s_nat, v_nat, m_nat)) = calls
            where = f"call {len(records)} {label}"
            assert s_nat == effective(s_py, m_py), f"{where}: status native {s_nat}, pythonfmu {s_py} (log {m_py})"
            assert m_nat == m_py, f"{where}: log native {m_nat}, pythonfmu {m_py}"
            if pending is not None and label == "get outputs":
                # the first read after initialization: the model the initialization-mode read was made of
                if s_nat == 0:
                    assert _same(pending, v_nat), f"{where}: initialization-mode outputs {pending}, then {v_nat}"
                pending = None
            if s_nat <= 1 and label.endswith("(initialization mode)") and not _same(v_nat, v_py):
                # pythonfmu FMUs that show start values until initialization ends (older base.py)
                assert all(x == 0.0 for x in v_py), f"{where}: native {v_nat}, pythonfmu {v_py}"
                pending = v_nat
            elif s_nat <= 1:
                assert _same(v_nat, v_py), f"{where}: native {v_nat}, pythonfmu {v_py}"
            records.append((label, s_nat, v_nat))
    finally:
        for d in drivers:
            d.free()
    return records


def _parameter_strategy(var, bad):
    """Values of one parameter: its start value or a value near it within its bounds; with ``bad``
    also the bounds themselves, just beyond them, NaN and infinities (mostly refused)."""
    if var.type == "Boolean":
        return st.booleans()
    lo = var.min if var.min is not None else var.exclusive_min
    hi = var.max if var.max is not None else var.exclusive_max
    if var.type == "Integer":
        a = int(lo) if lo is not None else int(var.start) - 3
        b = int(hi) if hi is not None else int(var.start) + 3
        if var.name == "n_substeps":
            a, b = 1, 4
        good = st.integers(min_value=a, max_value=b) | st.just(int(var.start))
        return good | st.sampled_from([a - 1, b + 1, 0]) if bad else good
    start = float(var.start)
    scale = abs(start) if start != 0.0 else 1.0
    a, b = start - 0.5 * scale, start + 0.5 * scale
    if lo is not None:
        a = max(a, float(lo))
    if hi is not None:
        b = min(b, float(hi))
    near = st.floats(
        min_value=a,
        max_value=b,
        allow_nan=False,
        exclude_min=var.exclusive_min is not None and a == float(lo),
        exclude_max=var.exclusive_max is not None and b == float(hi),
    )
    good = st.one_of(st.just(start), near)
    if not bad:
        return good
    edges = [float(x) for x in (lo, hi) if x is not None]
    beyond = st.sampled_from([x + d for x in edges for d in (-1e-3 * scale, 0.0, 1e-3 * scale)] or [start])
    return st.one_of(good, beyond, st.sampled_from([math.nan, math.inf, -math.inf]))


def _input_strategy(name):
    centre, width = INPUT_RANGES.get(name, (0.0, 0.6))
    return st.floats(min_value=centre - width, max_value=centre + width, allow_nan=False)


@st.composite
def scenarios(draw, name):
    cls = fmu_class(name)
    bad = draw(st.integers(0, 4)) == 0  # one scenario in five may set a parameter out of range
    changed = {}
    for v in cls.VARIABLES:
        if v.kind == "parameter" and draw(st.integers(0, 3)) == 0:  # a few parameters set
            changed[v.name] = draw(_parameter_strategy(v, bad))
    inputs = [v.name for v in cls.VARIABLES if v.kind == "input"]
    n = draw(st.integers(1, 40))
    fixed = draw(st.booleans())
    h0 = draw(st.sampled_from(STEPS))
    steps = [h0 if fixed else draw(st.sampled_from(STEPS)) for _ in range(n)]
    values = [{i: draw(_input_strategy(i)) for i in inputs} for _ in range(n + 1)]
    t0 = draw(st.sampled_from([0.0, 0.25, 3.9]))
    # now and then, before a step: a NaN input, a parameter set after initialization (refused), an FMU
    # state saved, restored or serialized and restored
    extra = [draw(st.sampled_from(("",) * 8 + ("nan", "param", "save", "restore", "blob"))) for _ in range(n)]
    return changed, steps, values, t0, extra


def _script(name, scenario):
    changed, steps, values, t0, extra = scenario
    cls = fmu_class(name)
    outputs = [v.name for v in cls.VARIABLES if v.kind == "output"]
    param = next(v for v in cls.VARIABLES if v.kind == "parameter")

    def script(d):
        saved = []
        yield "setupExperiment", d.call("setupExperiment", None, t0)
        yield "enterInitializationMode", d.call("enterInitializationMode")
        for k, v in changed.items():
            yield f"set {k}={v!r}", d.set(k, v)
        for k, v in values[0].items():
            yield f"set {k}", d.set(k, v)
        yield "get outputs (initialization mode)", d.get_reals(outputs)
        yield "exitInitializationMode", d.call("exitInitializationMode")
        yield "get outputs", d.get_reals(outputs)
        t = t0
        for i, h in enumerate(steps):
            for k, v in values[i + 1].items():
                yield f"step {i}: set {k}", d.set(k, v)
            what = extra[i]
            if what == "nan":
                first = next(iter(values[i + 1]))
                yield f"step {i}: set {first} = nan", d.set(first, math.nan)
                yield f"step {i}: doStep with nan", d.call("doStep", t, h)
                yield f"step {i}: set {first} again", d.set(first, values[i + 1][first])
            elif what == "param":
                yield f"step {i}: set {param.name} after initialization", d.set(param.name, param.start)
            elif what == "save":
                status, state, log = d.call("getFMUstate")
                saved[:] = [state] if status == 0 else []
                yield f"step {i}: getFMUstate", (status, None, log)
            elif what in ("restore", "blob") and saved:
                state = saved[0]
                if what == "blob":
                    state = d.fmu.deSerializeFMUstate(d.fmu.serializeFMUstate(state))
                yield f"step {i}: setFMUstate ({what})", d.call("setFMUstate", state)
                yield f"step {i}: get outputs after restoring", d.get_reals(outputs)
            yield f"step {i}: doStep({t!r}, {h!r})", d.call("doStep", t, h)
            yield f"step {i}: get outputs", d.get_reals(outputs)
            t += h
        yield "terminate", d.call("terminate")

    return script


@pytest.mark.parametrize("name", NATIVE)
def test_random_parameters_inputs_and_steps(pairs, name):
    @settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(scenarios(name))
    def check(scenario):
        records = run_both(pairs[name], _script(name, scenario))
        assert records[-1][0] == "terminate"

    check()


def _refusals(var):
    """(value, why) that the model must refuse for this parameter."""
    out = []
    if var.type == "Real":
        out += [(math.nan, "NaN"), (math.inf, "infinite")]
    lo = var.min if var.min is not None else var.exclusive_min
    hi = var.max if var.max is not None else var.exclusive_max
    if var.type == "Integer":
        if lo is not None:
            out.append((int(lo) - 1, "below"))
        if hi is not None:
            out.append((int(hi) + 1, "above"))
    elif var.type == "Real":
        if var.exclusive_min is not None:
            out.append((float(var.exclusive_min), "on the open lower bound"))
        elif var.min is not None:
            out.append((math.nextafter(float(var.min), -math.inf), "below"))
        if var.exclusive_max is not None:
            out.append((float(var.exclusive_max), "on the open upper bound"))
        elif var.max is not None:
            out.append((math.nextafter(float(var.max), math.inf), "above"))
    return out


def _refusal_cases():
    cases = []
    for name in NATIVE:
        for v in fmu_class(name).VARIABLES:
            if v.kind == "parameter":
                cases += [(name, v.name, value, why) for value, why in _refusals(v)]
    return cases


@pytest.mark.parametrize("name", NATIVE)
def test_every_parameter_refusal(pairs, name):
    """Each bound of each parameter, NaN and infinity: refused when initialization ends with fmi2Error and
    the pythonfmu FMU's message (naming the parameter), then every doStep fmi2Discard with it again."""
    cases = [c for c in _refusal_cases() if c[0] == name]
    assert cases
    for _, param, value, why in cases:

        def script(d, param=param, value=value):
            yield "setupExperiment", d.call("setupExperiment", None, 0.0)
            yield "enterInitializationMode", d.call("enterInitializationMode")
            yield f"set {param}", d.set(param, value)
            yield "exitInitializationMode", d.call("exitInitializationMode")
            yield "doStep", d.call("doStep", 0.0, 1e-3)

        records = run_both(pairs[name], script)
        (_, s_exit, _), (_, s_step, _) = records[-2], records[-1]
        assert (s_exit, s_step) == (3, 2), f"{name}.{param} = {value!r} ({why}): statuses {s_exit}, {s_step}"
