"""FMI 3.0 adapter of the project's models: an FMI 2.0 FMU class served through pythonfmu3.

An FMI 3.0 FMU script names the FMI 2.0 FMU class of the same model (``FMI2``, a subclass of
:class:`auvcosim.fmi.base.ModelSlave`, the script under ``fmus/``) and, optionally, groups of its
scalar variables that FMI 3.0 shows as one array (``ARRAYS``). Each FMI 3.0 instance holds one
instance of that FMI 2.0 class (composition): the model, its parameters, its lazy outputs, its
input checks, its error policy and its state all stay in the FMI 2.0 glue; no model code is
repeated here. What this class adds:

* the FMI 3.0 interface: value references by :func:`auvcosim.fmi3.spec.value_references`
  (variable ``i`` of ``VARIABLES`` has ``i``; an array has one value reference for its
  elements; the independent variable ``time`` comes last), mapped once per call signature onto
  the FMI 2.0 value references (a *plan*, cached as in the FMI 2.0 glue);
* the checks of each get/set in FMI 3.0 terms, before anything reaches the model: every value
  reference must exist and be of the call's type, a set must give exactly one value per
  element, only inputs (and parameters until initialization ends) may be set, ``time`` only
  read. A refused call is logged with status error naming the value reference, the variable and
  the rule; a set then changes nothing and a get returns zeros. The types this FMU does not have
  (Int64, UInt64, String) are refused the same way;
* the error policy: no exception leaves a call (pythonfmu3 turns one into fmi3Fatal and later
  calls on that instance can crash the host, ``docs/fmi3.md``); the FMI 2.0 glue's messages
  (bad parameter, NaN input, bad step size) reach the FMI 3.0 log callback with the same status
  (error or fatal, by name), without the '%' doubling FMI 2.0 needs;
* the start time: pythonfmu3 0.3.4 drops the ``startTime`` of ``fmi3EnterInitializationMode``,
  so the model is first made at t0 = 0 s, and the first ``fmi3DoStep`` takes its
  ``currentCommunicationPoint`` as the start time: if it is not 0, the model is made again from
  the inputs and parameters it was first made from, with that t0, and the current inputs are set
  again. Outputs read in Initialization Mode (computed by the FMI 2.0 glue from the values set so
  far) and between the end of initialization and that first step come from a model made at
  t0 = 0 (they differ from a start at t0 only where an output depends on time: the plant's
  disturbance ``d``, the first sample of the controller and the guidance);
* the FMU state: the FMI 2.0 glue's state plus this adapter's (time, start time, whether the
  first step was taken, the values the model was first made from), serialized in the format of
  :mod:`auvcosim.fmi.state` under an identity ``<modelIdentifier>@fmi3:<hash12>``, so an
  FMI 2.0 build and an FMI 3.0 build never accept each other's states. Restoring checks
  everything (format, identity, this adapter's part, then the model's part in the FMI 2.0 glue)
  before anything changes.
"""

import math
from typing import Any

from pythonfmu3 import Fmi3Slave as _PyFmi3Slave
from pythonfmu3 import Fmi3Status

from ..fmi import state as _state
from .spec import TIME, Var, as_fmi3, value_references

_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False}
_FMI3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_SCHEMA = {"Real": float, "Integer": int, "Boolean": bool}
_MAX_PLANS = 256  # call signatures remembered per type and phase (more: the cache starts over)
_STATUS = {s.name: s for s in Fmi3Status}
_GETTER = {"Real": "get_real", "Integer": "get_integer", "Boolean": "get_boolean"}  # the FMI 2.0 glue's
_SETTER = {"Real": "set_real", "Integer": "set_integer", "Boolean": "set_boolean"}


def variables(fmi2_cls, arrays=()):
    """The FMI 3.0 ``VARIABLES`` of the FMI 2.0 FMU class ``fmi2_cls``.

    ``arrays``: ``(name, description, element names)`` tuples; the consecutive scalar variables
    named (same kind, type and unit) are replaced, at the place of the first one, by one array
    variable ``name`` of that many elements whose bounds, start values and dependencies are
    those of the elements. Every other variable is kept as it is, in its order.
    """
    scalars = as_fmi3(fmi2_cls.VARIABLES)
    by_name = {v.name: v for v in scalars}
    first = {}
    members = set()
    for name, description, elements in arrays:
        vs = [by_name[e] for e in elements]
        idx = [scalars.index(v) for v in vs]
        if idx != list(range(idx[0], idx[0] + len(idx))):
            raise TypeError(f"array {name}: elements {elements} are not consecutive variables")
        v0 = vs[0]
        for v in vs[1:]:
            if (v.kind, v.type, v.unit, v.min, v.max, v.exclusive_min, v.exclusive_max) != (
                v0.kind,
                v0.type,
                v0.unit,
                v0.min,
                v0.max,
                v0.exclusive_min,
                v0.exclusive_max,
            ):
                raise TypeError(f"array {name}: element {v.name} differs from {v0.name} in kind, type, unit or bounds")
        first[v0.name] = Var(
            name,
            v0.kind,
            description,
            v0.unit,
            [v.start for v in vs],
            type=v0.type,
            min=v0.min,
            max=v0.max,
            exclusive_min=v0.exclusive_min,
            exclusive_max=v0.exclusive_max,
            depends=tuple(sorted({d for v in vs for d in v.depends}, key=list(by_name).index)),
            init_depends=tuple(sorted({d for v in vs for d in v.init_depends}, key=list(by_name).index)),
            dims=(len(vs),),
        )
        members.update(elements)
    out = []
    for v in scalars:
        if v.name in first:
            out.append(first[v.name])
        elif v.name not in members:
            out.append(v)
    return tuple(out)


class SavedState3:
    """An FMU state in memory: the FMI 2.0 glue's state (``inner``) and this adapter's (``extra``)."""

    __slots__ = ("inner", "extra")

    def __init__(self, inner, extra):
        self.inner = inner
        self.extra = extra


class InvalidState3:
    """Bytes that are not a state of this FMU; restoring it logs ``reason`` and changes nothing."""

    __slots__ = ("reason",)

    def __init__(self, reason):
        self.reason = reason


class _Tables3:
    """What the FMI 3.0 calls need about a class's variables, computed once per class."""

    def __init__(self, cls):
        fmi2 = cls.FMI2
        inner_vr = {v.name: i for i, v in enumerate(fmi2.VARIABLES)}
        elements = {name: tuple(e) for name, _, e in cls.ARRAYS}
        self.refs = value_references(cls.VARIABLES)
        self.time_vr = self.refs[TIME]
        self.n = self.time_vr + 1
        # FMI 3.0 value reference -> (name, type, kind, FMI 2.0 value references of its elements)
        self.entry = {}
        for v in cls.VARIABLES:
            inner = tuple(inner_vr[e] for e in elements.get(v.name, (v.name,)))
            self.entry[self.refs[v.name]] = (v.name, v.type, v.kind, inner)
        self.entry[self.time_vr] = (TIME, "Real", "independent", ())
        self.fmi2_vars = tuple((i, v.name, v.type, v.kind) for i, v in enumerate(fmi2.VARIABLES))
        self.input_vrs = tuple(i for i, _, _, kind in self.fmi2_vars if kind == "input")
        self.settable = tuple(i for i, _, _, kind in self.fmi2_vars if kind != "output")
        self.identity = _state.identity(f"{cls.__name__}@fmi3", __name__)
        self.values_schema = {name: _SCHEMA[typ] for _, name, typ, kind in self.fmi2_vars if kind != "output"}
        self.extra_schema = {"time": float, "t0": float, "started": bool, "first": (None, self.values_schema)}
        self.set_plans = ({t: {} for t in _ZERO}, {t: {} for t in _ZERO})  # [initialized][type]
        self.get_plans = {t: {} for t in _ZERO}  # plans without time
        self.time_plans = {t: {} for t in _ZERO}  # plans that read time (None in the plan)

    def describe(self, vr):
        name, typ, kind, inner = self.entry[vr]
        dims = f"[{len(inner)}]" if len(inner) > 1 else ""
        return f"the {_FMI3[typ]}{dims} {kind} {name!r}"

    def _check(self, fn, typ, vr):
        if vr not in self.entry:
            shown = vr if vr >= 0 else f"{vr & 0xFFFFFFFF} (received as {vr})"
            return f"value reference {shown} does not exist (this FMU has 0 to {self.n - 1})"
        if self.entry[vr][1] != typ:
            return f"value reference {vr} is {self.describe(vr)}, not of type {_FMI3[typ]}"
        return None

    def get_plan(self, typ, key):
        """((FMI 2.0 value references or None for time, ...), None) or (None, reason)."""
        plan = []
        for vr in key:
            reason = self._check("get", typ, vr)
            if reason is not None:
                return None, reason
            if vr == self.time_vr:
                plan.append(None)
            else:
                plan.extend(self.entry[vr][3])
        return tuple(plan), None

    def set_plan(self, typ, key, initialized):
        """((FMI 2.0 value references, ...), None) or (None, reason)."""
        plan = []
        for vr in key:
            reason = self._check("set", typ, vr)
            if reason is not None:
                return None, reason
            kind = self.entry[vr][2]
            if kind in ("output", "independent"):
                return None, f"value reference {vr} is {self.describe(vr)}, which cannot be set"
            if kind == "parameter" and initialized:
                return None, (
                    f"value reference {vr} is {self.describe(vr)} (variability fixed), "
                    "which cannot be set after initialization"
                )
            plan.extend(self.entry[vr][3])
        return tuple(plan), None


class Fmi3Slave(_PyFmi3Slave):
    """Base class of the project's FMI 3.0 FMUs (see the module docstring).

    Subclasses set ``FMI2`` (the FMI 2.0 FMU class of the model), ``VARIABLES``
    (``variables(FMI2, ARRAYS)``) and optionally ``ARRAYS``. The name ``Fmi3Slave`` is what
    pythonfmu3's builder and loader look for on the script's class line.
    """

    FMI2: Any = None
    ARRAYS: tuple = ()
    VARIABLES: tuple = ()
    author = "auvcosim contributors"
    # the texts are in the FMU's documentation/licenses/ (src/auvcosim/build3.py)
    license = "MIT (model); bundled: pythonfmu3 MIT, pythonfmu MIT; see documentation/licenses"
    version = "0.1.0"
    description = ""

    @classmethod
    def _tables(cls):
        t = cls.__dict__.get("_TABLES3")
        if t is None:
            t = _Tables3(cls)
            cls._TABLES3 = t
        return t

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = type(self)
        for attr in ("author", "license", "version", "description"):  # pythonfmu3 sets them to None
            setattr(self, attr, getattr(cls, attr))
        self._tab = self._tables()
        self._errors = 0  # messages of status error or fatal logged so far (to see a refusal below)
        self._time = 0.0
        self._t0 = 0.0
        self._started = False
        self._first = None  # {name: value} the model was made from at the end of initialization
        self._initialized = False
        self._use(self._make_inner())

    def _use(self, inner):
        """Make ``inner`` the FMI 2.0 instance served; binds the hot-path methods."""
        self._inner = inner
        self._get_real, self._set_real, self._inner_step = inner.get_real, inner.set_real, inner.do_step
        self._real_gets = self._tab.get_plans["Real"]
        self._real_sets = self._tab.set_plans[self._initialized]["Real"]

    def _make_inner(self):
        inner = self.FMI2(instance_name=self.instance_name, resources=self.resources, visible=self.visible)
        inner.report = self._forward  # the FMI 2.0 glue's messages go to the FMI 3.0 log
        return inner

    # -- logging -----------------------------------------------------------------------------
    def report(self, message, status=Fmi3Status.error):
        """Log ``message`` prefixed with the instance name (FMI 3.0 messages are not printf formats)."""
        if status in (Fmi3Status.error, Fmi3Status.fatal):
            self._errors += 1
        self.log(f"{self.instance_name}: {message}", status)

    def _forward(self, message, status=None):
        self.report(message, Fmi3Status.error if status is None else _STATUS.get(status.name, Fmi3Status.error))

    def _internal(self, where, exc):
        self.report(f"internal error in {where}: {type(exc).__name__}: {exc}", Fmi3Status.fatal)

    # -- life cycle --------------------------------------------------------------------------
    def enter_initialization_mode(self):
        try:
            self._inner.enter_initialization_mode()
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal("fmi3EnterInitializationMode", exc)

    def exit_initialization_mode(self):
        try:
            self._first = self._inner.values()
            self._initialized = True
            self._real_sets = self._tab.set_plans[True]["Real"]
            self._inner.exit_initialization_mode()
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal("fmi3ExitInitializationMode", exc)

    def terminate(self):
        try:
            self._inner.terminate()
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal("fmi3Terminate", exc)

    def _restart(self, t0):
        """Make the model again from the values of the end of initialization, at start time ``t0``."""
        first, now = self._first, self._inner.values()
        inner = self._make_inner()
        setters = {typ: getattr(inner, name) for typ, name in _SETTER.items()}
        for vr, name, typ, _ in self._tab.fmi2_vars:
            if name in first:
                setters[typ]([vr], [first[name]])
        inner.setup_experiment(t0)
        inner.enter_initialization_mode()
        inner.exit_initialization_mode()
        for vr, name, typ, _ in self._tab.fmi2_vars:
            if vr in self._tab.input_vrs:
                setters[typ]([vr], [now[name]])
        self._use(inner)
        self._t0 = t0

    def do_step(self, current_time, step_size):
        try:
            if not self._started and self._initialized:
                if not math.isfinite(current_time):
                    self.report(f"doStep at currentCommunicationPoint = {current_time!r} s: it must be finite")
                    return False
                self._started = True
                if current_time != self._t0:
                    self._restart(current_time)
            ok = self._inner_step(current_time, step_size)
            if ok:
                self._time = current_time + step_size
            return bool(ok)
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal(f"fmi3DoStep at t = {current_time!r} s", exc)
            return False

    # -- get / set ---------------------------------------------------------------------------
    def _get(self, typ, vrs):
        try:
            key = tuple(vrs)
            plan = self._tab.get_plans[typ].get(key) or self._tab.time_plans[typ].get(key)
            if plan is None:
                plan, reason = self._tab.get_plan(typ, key)
                if plan is None:
                    self.report(f"fmi3Get{_FMI3[typ]} refused, zeros returned: {reason}")
                    return [_ZERO[typ]] * len(key)
                plans = (self._tab.time_plans if None in plan else self._tab.get_plans)[typ]
                if len(plans) >= _MAX_PLANS:
                    plans.clear()
                plans[key] = plan
            getter = getattr(self._inner, _GETTER[typ])
            if None not in plan:
                return getter(plan)
            values = iter(getter([vr for vr in plan if vr is not None]))
            return [self._time if vr is None else next(values) for vr in plan]
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal(f"fmi3Get{_FMI3[typ]}", exc)
            return [_ZERO[typ]] * len(vrs)

    def _set(self, typ, vrs, values):
        try:
            key = tuple(vrs)
            plans = self._tab.set_plans[self._initialized][typ]
            plan = plans.get(key)
            if plan is None:
                plan, reason = self._tab.set_plan(typ, key, self._initialized)
                if plan is None:
                    self.report(f"fmi3Set{_FMI3[typ]} refused, nothing was set: {reason}")
                    return
                if len(plans) >= _MAX_PLANS:
                    plans.clear()
                plans[key] = plan
            if len(values) != len(plan):
                self.report(
                    f"fmi3Set{_FMI3[typ]} refused, nothing was set: {len(values)} values given for the "
                    f"value references {list(key)}, which have {len(plan)} elements"
                )
                return
            setter = getattr(self._inner, _SETTER[typ])
            setter(plan, values)
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal(f"fmi3Set{_FMI3[typ]}", exc)

    def get_float64(self, vrs):  # the hot path: a known call signature without time
        try:
            plan = self._real_gets.get(tuple(vrs))
            if plan is not None:
                return self._get_real(plan)
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal("fmi3GetFloat64", exc)
            return [0.0] * len(vrs)
        return self._get("Real", vrs)

    def get_int32(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def set_float64(self, vrs, values):  # the hot path: a known call signature, as many values as elements
        try:
            plan = self._real_sets.get(tuple(vrs))
            if plan is not None and len(values) == len(plan):
                self._set_real(plan, values)
                return
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal("fmi3SetFloat64", exc)
            return
        self._set("Real", vrs, values)

    def set_int32(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def _none(self, what, vrs, zero=None):
        self.report(f"{what} refused: this FMU has no variable of that type (value references {list(vrs)})")
        return None if zero is None else [zero] * len(vrs)

    def get_int64(self, vrs):
        return self._none("fmi3GetInt64", vrs, 0)

    def get_uint64(self, vrs):
        return self._none("fmi3GetUInt64", vrs, 0)

    def get_string(self, vrs):
        return self._none("fmi3GetString", vrs, "")

    def set_int64(self, vrs, values):
        self._none("fmi3SetInt64", vrs)

    def set_uint64(self, vrs, values):
        self._none("fmi3SetUInt64", vrs)

    def set_string(self, vrs, values):
        self._none("fmi3SetString", vrs)

    # -- state -------------------------------------------------------------------------------
    def _extra(self):
        return {"time": self._time, "t0": self._t0, "started": self._started, "first": self._first}

    def _get_fmu_state(self):
        try:
            inner = self._inner._get_fmu_state()
            if not isinstance(inner, dict):  # the FMI 2.0 glue could not save (logged there)
                return InvalidState3(getattr(inner, "reason", "the state could not be saved"))
            return SavedState3(inner, self._extra())
        except Exception as exc:  # never let an exception reach pythonfmu3
            self._internal("fmi3GetFMUState", exc)
            return InvalidState3(f"the state could not be saved: {type(exc).__name__}: {exc}")

    def _set_fmu_state(self, state):
        try:
            reason = self._restore(state)
        except Exception as exc:  # never let an exception reach pythonfmu3
            reason = f"internal error: {type(exc).__name__}: {exc}"
        if reason is not None:
            self.report(f"fmi3SetFMUState refused, the instance is unchanged: {reason}")

    def _restore(self, state):
        if isinstance(state, InvalidState3):
            return state.reason
        if not isinstance(state, SavedState3):
            return f"not a state of this FMU (a {type(state).__name__})"
        problem = _state.check(state.extra, self._tab.extra_schema, "state.fmi3")
        if problem is not None:
            return problem
        inner = self._make_inner()  # restored into a fresh instance: the current one stays as it is
        before = self._errors
        inner._set_fmu_state(state.inner)
        if self._errors != before:  # refused by the FMI 2.0 glue, which logged why
            return "the model's part of the state was refused (see the message before)"
        extra = state.extra
        self._time, self._t0, self._started = float(extra["time"]), float(extra["t0"]), extra["started"]
        self._first = None if extra["first"] is None else dict(extra["first"])
        self._initialized = self._first is not None or bool(state.inner.get("initialized"))
        self._use(inner)
        return None

    # pythonfmu3 calls these two on the class; classmethods, so that they know which FMU they serve.
    @classmethod
    def _fmu_state_to_bytes(cls, state):
        try:
            if isinstance(state, SavedState3):
                return _state.encode(cls._tables().identity, {"fmi2": dict(state.inner), "fmi3": state.extra})
        except Exception:  # never let an exception reach pythonfmu3; empty bytes fail to decode
            pass
        return b""

    @classmethod
    def _fmu_state_from_bytes(cls, data):
        try:
            t = cls._tables()
            payload, reason = _state.decode(data, t.identity)
            if reason is None and not isinstance(payload, dict):
                reason = "the payload is not an object"
            if reason is None:
                if sorted(payload) != ["fmi2", "fmi3"]:
                    reason = f"the payload has the keys {sorted(payload)}, expected ['fmi2', 'fmi3']"
                if reason is None and not isinstance(payload["fmi2"], dict):
                    reason = "the model's part of the state is not an object"
                if reason is None:
                    reason = _state.check(payload["fmi3"], t.extra_schema, "state.fmi3")
            if reason is not None:
                return InvalidState3(f"bad serialized state: {reason}")
            return SavedState3(payload["fmi2"], payload["fmi3"])
        except Exception as exc:  # never let an exception reach pythonfmu3
            return InvalidState3(f"bad serialized state: {type(exc).__name__}: {exc}")
