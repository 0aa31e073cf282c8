"""The Fmi2Slave subclass shared by all FMUs of this project.

A subclass sets ``VARIABLES`` (a tuple of :class:`~.spec.Var`: inputs first, then parameters,
then outputs, each kind contiguous) and implements

* ``make_model(v, t0)``: the pure model built from ``v`` (a dict of every input and parameter by
  name) starting at time ``t0``, raising ParameterError for a bad value;
* ``output_functions(model)``: one function per output group (``OUTPUT_GROUPS``, a tuple of
  tuples of consecutive output names; default: one group of all outputs), each called with the
  list of current input values and returning the group's values in order;
* ``stepper(model)``: a function ``(t, h, inputs)`` that advances the model from ``t`` to
  ``t + h`` (inputs already checked);

and sets ``MODEL_STATE``, the schema of ``model.get_state()`` (see :mod:`.state`).

Hot path. Every variable's value lives in one list indexed by value reference. A set or get call
is checked once per distinct list of value references (the check's result, a *plan*, is kept
per call signature): every reference must exist, be of the call's type and, for a set, be an
input, or a parameter before the end of initialization; a bad one is logged with its number
and type and the whole call changes nothing (a get returns zeros). Outputs are computed lazily,
by group, only when read, and at most once per change: a doStep marks every group stale, a set
marks stale only the groups with an output that depends on a set input (the declared
dependencies). Before initialization ends, an output read is computed from a model made for
that read from the start values, parameters and inputs set so far (FMI 2.0 makes the initial
unknowns readable in Initialization Mode; see :meth:`ModelSlave._refresh`). Inputs are checked once
per doStep (one float sum; the culprit is looked up only
when it is not finite); the model's step then runs without checking them again.

Error policy. pythonfmu 0.7 turns every Python exception escaping an FMI call into fmi2Fatal,
and its exception handler corrupts reference counts: after about eight such exceptions in one
process the host crashes (segmentation fault, measured with fmpy 0.3.32). So no exception ever
leaves an FMI call of these FMUs; instead:

* a parameter out of range: the message (variable, value, allowed range) is logged with status
  fmi2Error when initialization ends, the instance is marked unusable, and every later
  fmi2DoStep returns fmi2Discard with the message again (pythonfmu cannot return fmi2Error
  without an exception; the C layer sees the logged status and answers the call fmi2Error);
* a NaN or infinite input, or a non-positive communication step: the message is logged with
  status error and fmi2DoStep returns fmi2Discard without changing the state, so the importer
  may fix the input and retry, or stop;
* a value reference that does not exist or is of another type or causality: logged with status
  error, nothing changed (the C library that forwards to pythonfmu's returns fmi2Error);
* a state that is not one of this FMU's (garbage, truncated, another FMU's, corrupted, another
  format version; see :mod:`.state`): :meth:`ModelSlave._fmu_state_from_bytes` returns a marker
  that carries the reason, and ``fmi2SetFMUstate`` logs it and leaves the instance exactly as it
  was (the C library in front of pythonfmu's refuses such bytes with fmi2Error already);
* any unexpected error inside a call: logged with status fatal, instance marked unusable,
  fmi2DoStep returns fmi2Discard.

State: ``_get_fmu_state`` saves every input and parameter and the model's complete internal
state (integrator states, estimates, filter states, sample clock) as JSON-compatible data, so a
restored instance continues bit-identically; :mod:`.state` gives its serialized form (a header
with magic, version, lengths, CRC-32 and the FMU's identity, then the JSON). Restoring checks
everything (identity, every key and type against the model's schema, that the values make a
model) before it changes anything.

Fast path. The C FMI layer under each FMU (:mod:`.layer`, its python backend
``backend_python.c``) creates the instance and calls its methods through the CPython stable ABI
(pythonfmu's C++ wrapper is not shipped). For fmi2DoStep and fmi2Get/Set of inputs and outputs it
asks the instance for its table (:meth:`ModelSlave._fast_info`), then reads and writes ``_vals``
and ``_stale`` as they are, calls :meth:`ModelSlave.do_step` and, for a stale output group,
:meth:`ModelSlave._fast_refresh`, and passes ``log_queue`` to the host. Everything else (set-up,
initialization, parameters, states, reset) calls the methods pythonfmu's wrapper called.
``AUVCOSIM_FMU_FAST=0`` in the environment at fmi2Instantiate calls the methods by name instead.
"""

import math

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from ..models.errors import ParameterError
from . import state as _state

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool}
_SCHEMA = {"Real": float, "Integer": int, "Boolean": bool}
_MAX_PLANS = 256  # call signatures remembered per type and phase (more: the cache starts over)
_MAX_FAST_GROUPS = 64  # output groups the C layer's fast path tracks (a 64-bit mask per input)


class SavedState(dict):
    """An FMU state in memory: the JSON-compatible payload (this dict) and the identity of the FMU
    that saved it (an attribute). A dict, so that any JSON encoder can write it."""

    __slots__ = ("identity",)

    def __init__(self, identity, payload):
        super().__init__(payload)
        self.identity = identity


class InvalidState:
    """What ``fmi2DeSerializeFMUstate`` gives for bytes that are not a state of this FMU; restoring
    it logs ``reason`` and changes nothing."""

    __slots__ = ("reason",)

    def __init__(self, reason):
        self.reason = reason


class _Tables:
    """Everything about a class's variables that the hot path needs, computed once per class."""

    def __init__(self, cls):
        variables = cls.VARIABLES
        self.n = len(variables)
        self.names = tuple(v.name for v in variables)
        self.vr = {v.name: i for i, v in enumerate(variables)}
        self.types = tuple(v.type for v in variables)
        self.kinds = tuple(v.kind for v in variables)
        self.starts = tuple(_CONVERT[v.type](v.start) for v in variables)
        ins = [i for i, v in enumerate(variables) if v.kind == "input"]
        outs = [i for i, v in enumerate(variables) if v.kind == "output"]
        for what, vrs in (("inputs", ins), ("outputs", outs)):
            if vrs and vrs != list(range(vrs[0], vrs[-1] + 1)):
                raise TypeError(f"{cls.__name__}: the {what} must be declared one after the other")
        self.in_lo, self.in_hi = (ins[0], ins[-1] + 1) if ins else (0, 0)
        self.input_names = tuple(variables[i].name for i in ins)
        self.settable = tuple(i for i, v in enumerate(variables) if v.kind != "output")
        groups = cls.OUTPUT_GROUPS if cls.OUTPUT_GROUPS is not None else (tuple(variables[i].name for i in outs),)
        self.ranges = []
        self.group_of = {}
        for g, names in enumerate(groups):
            idx = [self.vr[n] for n in names]
            if idx != list(range(idx[0], idx[0] + len(idx))):
                raise TypeError(f"{cls.__name__}: output group {names} is not a run of consecutive outputs")
            self.ranges.append((idx[0], idx[-1] + 1))
            for i in idx:
                self.group_of[i] = g
        if sorted(self.group_of) != outs:
            raise TypeError(f"{cls.__name__}: OUTPUT_GROUPS must list every output once")
        self.ranges = tuple(self.ranges)
        self.slices = tuple(slice(lo, hi) for lo, hi in self.ranges)
        self.inputs = slice(self.in_lo, self.in_hi)
        self.n_groups = len(self.ranges)
        # input value reference -> the groups with an output that depends on it (feedthrough)
        self.invalidates = {i: set() for i in ins}
        for i in outs:
            for dep in variables[i].depends:
                self.invalidates[self.vr[dep]].add(self.group_of[i])
        self.identity = _state.identity(cls.__name__, __name__)  # class name = model identifier
        self.schema = {
            "vars": {variables[i].name: _SCHEMA[variables[i].type] for i in self.settable},
            "t0": float,
            "error": (None, str),
            "initialized": bool,
            "model": (None, cls.MODEL_STATE),
        }
        # plans: [phase][type] -> {tuple(vrs): plan}; phase 0 = until initialization ends, 1 after
        self.set_plans = ({t: {} for t in _TYPES}, {t: {} for t in _TYPES})
        self.get_plans = {t: {} for t in _TYPES}
        self.fast_table = self._fast_table()

    def _fast_table(self):
        """What the C layer's fast path needs per value reference, as bytes (None: too many groups).

        10 bytes per value reference 0..n-1: output group + 1 (0: not an output), 1 if an input
        (the fast path sets inputs only), then the 64-bit little-endian mask of the output groups
        that setting it makes stale (its declared feedthrough).
        """
        if self.n_groups > _MAX_FAST_GROUPS:
            return None
        out = bytearray()
        for vr in range(self.n):
            mask = sum(1 << g for g in self.invalidates.get(vr, ()))
            out += bytes((self.group_of.get(vr, -1) + 1, 1 if self.kinds[vr] == "input" else 0))
            out += mask.to_bytes(8, "little")
        return bytes(out)

    def describe(self, vr):
        if 0 <= vr < self.n:
            return f"the {self.types[vr]} {self.kinds[vr]} {self.names[vr]!r}"
        return "no variable of this FMU"

    def set_plan(self, typ, key, initialized):
        """(plan, None) or (None, reason) for setting the references ``key`` with fmi2Set<typ>."""
        groups = set()
        for vr in key:
            if not 0 <= vr < self.n:
                return None, self._unknown(vr)
            if self.types[vr] != typ:
                return None, f"value reference {vr} is {self.describe(vr)}, not of type {typ}"
            kind = self.kinds[vr]
            if kind == "output":
                return None, f"value reference {vr} is {self.describe(vr)}, which cannot be set"
            if kind == "parameter" and initialized:
                return None, (
                    f"value reference {vr} is {self.describe(vr)} (variability fixed), "
                    "which cannot be set after initialization"
                )
            groups |= self.invalidates.get(vr, set())
        return tuple(sorted(groups)), None

    def get_plan(self, typ, key):
        groups = set()
        for vr in key:
            if not 0 <= vr < self.n:
                return None, self._unknown(vr)
            if self.types[vr] != typ:
                return None, f"value reference {vr} is {self.describe(vr)}, not of type {typ}"
            if vr in self.group_of:
                groups.add(self.group_of[vr])
        return tuple(sorted(groups)), None

    def _unknown(self, vr):
        # pythonfmu passes references as C int: 2^31 and above arrive negative
        shown = vr if vr >= 0 else f"{vr & 0xFFFFFFFF} (received as {vr})"
        return f"value reference {shown} does not exist (this FMU has 0 to {self.n - 1})"


class ModelSlave(Fmi2Slave):
    """Base class of the project's FMUs (see module docstring)."""

    VARIABLES = ()
    OUTPUT_GROUPS = None
    MODEL_STATE = None
    #: True for a sample-and-hold model: its outputs change only at communication points (at its
    #: sample instants), so the Real outputs are declared variability="discrete" (FMI 2.0 allows
    #: discrete Real outputs in Co-Simulation) and a master does not extrapolate them
    SAMPLED = False
    author = "auvcosim contributors"
    # the texts are in the FMU's documentation/licenses/ (src/auvcosim/build.py)
    license = "MIT (model); bundled: pythonfmu MIT; see documentation/licenses"
    version = "0.1.0"

    @classmethod
    def _tables(cls):
        t = cls.__dict__.get("_TABLES")
        if t is None:
            t = _Tables(cls)
            cls._TABLES = t
        return t

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        t = self._tables()
        self._tab = t
        self._vals = list(t.starts)  # every variable's current value, by value reference
        self._model = None
        self._error = None  # message that makes this instance unusable
        self._initialized = False
        self._t0 = 0.0
        self._compute = ()  # one function per output group, set with the model
        # until initialization ends every group stays stale: each read computes it afresh from the
        # values set so far (see _refresh), whichever path (pythonfmu or the C layer) set them
        self._stale = [True] * t.n_groups
        self._step = None
        self._set_plans = t.set_plans[0]
        for v in self.VARIABLES:
            cls = _TYPES[v.type]
            if v.kind == "parameter":
                var = cls(
                    v.name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    initial=Fmi2Initial.exact,
                    description=v.description,
                )
            else:
                var = cls(
                    v.name,
                    causality=Fmi2Causality.input if v.kind == "input" else Fmi2Causality.output,
                    variability=Fmi2Variability.continuous
                    if v.type == "Real" and not (self.SAMPLED and v.kind == "output")
                    else Fmi2Variability.discrete,
                    description=v.description,
                )
            self.register_variable(var)

    # -- the C layer's fast path (see module docstring) ------------------------------------------
    def _fast_info(self, model_identifier):
        """The fast-path table (bytes, see ``_Tables._fast_table``) if this is an instance of the FMU
        ``model_identifier``, else None. Called by the C layer right after it created this instance
        (fmi2Instantiate, fmi2Reset); never raises."""
        try:
            if type(self).__name__ != model_identifier:
                return None
            return self._tab.fast_table
        except Exception:
            return None

    def _fast_refresh(self, g, typ):
        """Refresh output group ``g`` if stale, for a get of type ``typ`` served by the C layer:
        True, or False after an internal error (logged and handled as ``get_real`` does)."""
        try:
            if self._stale[g]:
                self._refresh(g)
            return True
        except Exception as exc:  # never let an exception reach the C layer
            self._fail(f"internal error in fmi2Get{typ}: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
            return False

    # -- logging -----------------------------------------------------------------------------
    def report(self, message, status=Fmi2Status.error):
        """Log ``message``; '%' is doubled because importers treat it as a printf format."""
        self.log(f"{self.instance_name}: {message}".replace("%", "%%"), status)

    def _fail(self, message, status=Fmi2Status.error):
        self._error = message
        self._model = None
        self._compute = ()
        self._step = None
        self._stale = [False] * self._tab.n_groups  # outputs keep their last values
        self.report(message, status)

    # -- model life cycle --------------------------------------------------------------------
    def values(self):
        """{name: value} of every input and parameter (what ``make_model`` is given)."""
        names, vals = self._tab.names, self._vals
        return {names[i]: vals[i] for i in self._tab.settable}

    def _install(self, model):
        self._model = model
        self._compute = tuple(self.output_functions(model))
        self._step = self.stepper(model)
        self._stale = [True] * self._tab.n_groups

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            self._t0 = float(start_time)
        except Exception as exc:
            self.report(f"setupExperiment: start time {start_time!r} not usable ({type(exc).__name__}: {exc})")

    def exit_initialization_mode(self):
        try:
            self._initialized = True
            self._set_plans = self._tab.set_plans[1]
            self._install(self.make_model(self.values(), self._t0))
        except ParameterError as exc:
            self._fail(f"parameter error: {exc}; the instance cannot be used")
        except Exception as exc:  # never let an exception reach pythonfmu (see module docstring)
            self._fail(f"internal error at initialization: {type(exc).__name__}: {exc}", Fmi2Status.fatal)

    # -- set / get ---------------------------------------------------------------------------
    def _set(self, typ, vrs, values):
        try:
            key = tuple(vrs)
            plans = self._set_plans[typ]
            plan = plans.get(key)
            if plan is None:
                plan, reason = self._tab.set_plan(typ, key, self._initialized)
                if plan is None:
                    self.report(f"fmi2Set{typ} refused, nothing was set: {reason}")
                    return
                if len(plans) >= _MAX_PLANS:
                    plans.clear()
                plans[key] = plan
            vals = self._vals
            for vr, value in zip(key, values):
                vals[vr] = value
            if plan:
                stale = self._stale
                for g in plan:
                    stale[g] = True
        except Exception as exc:  # never let an exception reach pythonfmu
            self._fail(f"internal error in fmi2Set{typ}: {type(exc).__name__}: {exc}", Fmi2Status.fatal)

    def set_real(self, vrs, values):  # the hot path: _set("Real", ...) written out
        try:
            key = tuple(vrs)
            plan = self._set_plans["Real"].get(key)
            if plan is None:
                self._set("Real", key, values)
                return
            vals = self._vals
            for vr, value in zip(key, values):
                vals[vr] = value
            if plan:
                stale = self._stale
                for g in plan:
                    stale[g] = True
        except Exception as exc:  # never let an exception reach pythonfmu
            self._fail(f"internal error in fmi2SetReal: {type(exc).__name__}: {exc}", Fmi2Status.fatal)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self.report(f"fmi2SetString refused, nothing was set: this FMU has no String variable (references {list(vrs)})")

    def _get(self, typ, vrs):
        try:
            key = tuple(vrs)
            plans = self._tab.get_plans[typ]
            plan = plans.get(key)
            if plan is None:
                plan, reason = self._tab.get_plan(typ, key)
                if plan is None:
                    self.report(f"fmi2Get{typ} refused, zeros returned: {reason}")
                    return [_CONVERT[typ]()] * len(key)
                if len(plans) >= _MAX_PLANS:
                    plans.clear()
                plans[key] = plan
            if plan:
                stale = self._stale
                for g in plan:
                    if stale[g]:
                        self._refresh(g)
            vals = self._vals
            return [vals[vr] for vr in key]
        except Exception as exc:  # never let an exception reach pythonfmu
            self._fail(f"internal error in fmi2Get{typ}: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
            return [_CONVERT[typ]()] * len(vrs)

    def _refresh(self, g):
        """Compute output group ``g`` from the model and the current inputs.

        Before initialization ends (instantiated state, Initialization Mode) there is no model
        yet: the group is computed from a model made for this read only from the start values,
        parameters and inputs set so far, at the start time of setupExperiment, exactly the model
        fmi2ExitInitializationMode will make from the same values, and the group stays stale (a
        set through the C layer's fast path marks only the groups with declared feedthrough).
        The throw-away model changes nothing: the run starts from the model made at the end of
        initialization. While the values set so far do not make a model (a parameter out of its
        range, reported when initialization ends), the group shows its start values. After a
        failure the outputs keep their last values.
        """
        if self._compute:
            self._stale[g] = False
            vals = self._vals
            vals[self._tab.slices[g]] = self._compute[g](vals[self._tab.inputs])
        elif not self._initialized and self._error is None:
            vals = self._vals
            try:
                model = self.make_model(self.values(), self._t0)
            except ParameterError:
                vals[self._tab.slices[g]] = self._tab.starts[self._tab.slices[g]]
                return
            vals[self._tab.slices[g]] = self.output_functions(model)[g](vals[self._tab.inputs])
        else:
            self._stale[g] = False

    def get_real(self, vrs):  # the hot path: _get("Real", ...) written out
        try:
            key = tuple(vrs)
            plan = self._tab.get_plans["Real"].get(key)
            if plan is None:
                return self._get("Real", key)
            if plan:
                stale = self._stale
                for g in plan:
                    if stale[g]:
                        self._refresh(g)
            vals = self._vals
            return [vals[vr] for vr in key]
        except Exception as exc:  # never let an exception reach pythonfmu
            self._fail(f"internal error in fmi2GetReal: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
            return [0.0] * len(vrs)

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def get_string(self, vrs):
        self.report(f"fmi2GetString refused: this FMU has no String variable (references {list(vrs)})")
        return [""] * len(vrs)

    # -- step --------------------------------------------------------------------------------
    def do_step(self, current_time, step_size):
        try:
            step = self._step
            if step is None:
                self.report(self._error if self._error is not None else "doStep called before initialization")
                return False
            if not (step_size > 0.0 and math.isfinite(step_size)):
                self.report(f"communication step size = {step_size!r} s is not allowed: it must be > 0 and finite")
                return False
            inputs = self._vals[self._tab.inputs]
            if not math.isfinite(sum(inputs)):
                for name, value in zip(self._tab.input_names, inputs):
                    if not math.isfinite(value):
                        self.report(
                            f"input {name} = {value!r} at t = {current_time!r} s is not allowed: "
                            "it must be a finite real number; step not taken"
                        )
                        return False
            step(current_time, step_size, inputs)
        except ParameterError as exc:
            self.report(f"at t = {current_time!r} s: {exc}; step not taken")
            return False
        except Exception as exc:  # never let an exception reach pythonfmu
            self._fail(f"internal error at t = {current_time!r} s: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
            return False
        stale = self._stale
        for g in range(len(stale)):
            stale[g] = True
        return True

    # -- state -------------------------------------------------------------------------------
    def _get_fmu_state(self):
        try:
            payload = {
                "vars": self.values(),
                "t0": self._t0,
                "error": self._error,
                "initialized": self._initialized,
                "model": None if self._model is None else self._model.get_state(),
            }
            return SavedState(self._tab.identity, payload)
        except Exception as exc:  # never let an exception reach pythonfmu
            reason = f"the state could not be saved: {type(exc).__name__}: {exc}"
            self.report(reason, Fmi2Status.fatal)
            return InvalidState(reason)

    def _set_fmu_state(self, state):
        try:
            reason = self._restore(state)
        except Exception as exc:  # never let an exception reach pythonfmu
            reason = f"internal error: {type(exc).__name__}: {exc}"
        if reason is not None:
            self.report(f"fmi2SetFMUstate refused, the instance is unchanged: {reason}")

    def _restore(self, state):
        """Restore ``state`` completely or not at all; returns None or the reason for refusing."""
        if isinstance(state, InvalidState):
            return state.reason
        t = self._tab
        other = getattr(state, "identity", None)  # another FMU's SavedState is another class (its own bundle)
        if isinstance(other, str) and other != t.identity:
            return f"state of {other!r}, this FMU is {t.identity!r}"
        if not isinstance(state, dict):
            return f"not a state of this FMU (a {type(state).__name__})"
        # a plain dict: decoded by another decoder of the same format (its identity was checked
        # there, e.g. by the C layer); the schema check below still applies
        payload = state
        problem = _state.check(payload, t.schema)
        if problem is not None:
            return f"the payload is not a state of this model: {problem}"
        error, model_state = payload["error"], payload["model"]
        if error is not None and model_state is not None:
            return "inconsistent state: an unusable instance with a model state"
        v = payload["vars"]
        model = None
        if model_state is not None:
            try:
                model = self.make_model(v, float(payload["t0"]))
                model.set_state(model_state)
            except Exception as exc:
                return f"the saved values do not make a model: {type(exc).__name__}: {exc}"
        vals = list(t.starts)
        for i in t.settable:
            vals[i] = v[t.names[i]]
        # everything checked: commit
        self._vals = vals
        self._t0 = float(payload["t0"])
        self._error = error
        self._initialized = payload["initialized"]
        self._set_plans = t.set_plans[1 if self._initialized else 0]
        if model is None:
            self._model, self._compute, self._step = None, (), None
            # not initialized yet: outputs computed at each read (see _refresh); unusable: kept
            self._stale = [error is None and not self._initialized] * t.n_groups
        else:
            self._install(model)
        return None

    # pythonfmu calls these two on the class (PyObject_CallMethod(pClass_, ...)); classmethods, so
    # that they know which FMU they serve. Neither may raise.
    @classmethod
    def _fmu_state_to_bytes(cls, state):
        try:
            if isinstance(state, SavedState):
                return _state.encode(state.identity, dict(state))
        except Exception:  # never let an exception reach pythonfmu; empty bytes fail to decode
            pass
        return b""

    @classmethod
    def _fmu_state_from_bytes(cls, data):
        try:
            t = cls._tables()
            payload, reason = _state.decode(data, t.identity, t.schema)
            if reason is not None:
                return InvalidState(f"bad serialized state: {reason}")
            return SavedState(t.identity, payload)
        except Exception as exc:  # never let an exception reach pythonfmu
            return InvalidState(f"bad serialized state: {type(exc).__name__}: {exc}")

    # -- to implement ------------------------------------------------------------------------
    def make_model(self, v, t0):
        raise NotImplementedError

    def output_functions(self, model):
        raise NotImplementedError

    def stepper(self, model):
        raise NotImplementedError
