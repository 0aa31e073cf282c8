"""The Fmi2Slave subclass shared by all FMUs of this project.

A subclass sets ``VARIABLES`` (a tuple of :class:`~.spec.Var`) and implements
``make_model()`` (build the pure model from the parameter attributes, raising
ParameterError for a bad value), ``compute_outputs()`` (return a dict of every output from the
model and the current inputs; the getters read it; or set the output attributes and return None)
and ``advance(t, h)`` (step the model).

Error policy. pythonfmu 0.7 turns every Python exception escaping an FMI call into fmi2Fatal,
and its exception handler corrupts reference counts: after about eight such exceptions in one
process the host crashes (segmentation fault, measured with fmpy 0.3.32). So no exception ever
leaves an FMI call of these FMUs; instead:

* a parameter out of range: the message (variable, value, allowed range) is logged with status
  fmi2Error when initialization ends, the instance is marked unusable, and every later
  fmi2DoStep returns fmi2Discard with the message again (pythonfmu cannot return fmi2Error
  without an exception);
* a NaN or infinite input, or a non-positive communication step: the message is logged with
  status error and fmi2DoStep returns fmi2Discard without changing the state, so the importer
  may fix the input and retry, or stop;
* any unexpected error inside a call: logged with status fatal, instance marked unusable,
  fmi2DoStep returns fmi2Discard.

State: ``_get_fmu_state`` saves every registered variable and the model's complete internal
state (integrator states, estimates, filter states, sample clock) as JSON-compatible data, so a
restored instance continues bit-identically. Outputs are computed lazily (after an input has
been set or a step taken) so that an output read right after setting inputs reflects them where
the variable's dependencies say so.
"""

import math

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from ..models.errors import ParameterError

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class ModelSlave(Fmi2Slave):
    """Base class of the project's FMUs (see module docstring)."""

    VARIABLES = ()
    author = "auvcosim contributors"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._model = None
        self._out = {}  # current outputs, as returned by compute_outputs()
        self._error = None  # message that makes this instance unusable
        self._dirty = True
        self._t0 = 0.0
        self._inputs = [v.name for v in self.VARIABLES if v.kind == "input"]
        self._outputs = [v.name for v in self.VARIABLES if v.kind == "output"]
        # value reference -> attribute name, per type (None where the type differs): the hot
        # get/set path is one list comprehension, no per-variable getter lambdas
        self._names = {
            t: [v.name if v.type == t else None for v in self.VARIABLES] for t in ("Real", "Integer", "Boolean")
        }
        for v in self.VARIABLES:
            setattr(self, v.name, v.start)
        for v in self.VARIABLES:
            cls = _TYPES[v.type]
            if v.kind == "input":
                var = cls(
                    v.name,
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous if v.type == "Real" else Fmi2Variability.discrete,
                    description=v.description,
                )
            elif v.kind == "output":
                var = cls(
                    v.name,
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous if v.type == "Real" else Fmi2Variability.discrete,
                    description=v.description,
                )
            else:
                var = cls(
                    v.name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    initial=Fmi2Initial.exact,
                    description=v.description,
                )
            self.register_variable(var)

    # -- logging -----------------------------------------------------------------------------
    def report(self, message, status=Fmi2Status.error):
        """Log ``message``; '%' is doubled because importers treat it as a printf format."""
        self.log(f"{self.instance_name}: {message}".replace("%", "%%"), status)

    # -- FMI calls ---------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time)

    def _fail(self, message, status=Fmi2Status.error):
        self._error = message
        self._model = None
        self.report(message, status)

    def exit_initialization_mode(self):
        try:
            self._model = self.make_model()
        except ParameterError as exc:
            self._fail(f"parameter error: {exc}; the instance cannot be used")
        except Exception as exc:  # never let an exception reach pythonfmu (see module docstring)
            self._fail(f"internal error at initialization: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
        self._dirty = True

    def _set(self, kind, vrs, values):
        self._dirty = True
        names = self._names[kind]
        try:
            for vr, value in zip(vrs, values):
                setattr(self, names[vr], value)
        except Exception as exc:
            self.report(
                f"set failed for value references {list(vrs)}: no {kind} variable ({type(exc).__name__}: {exc})"
            )

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def _refresh(self):
        if self._dirty and self._model is not None:
            if self._inputs_finite():
                try:
                    self._out = self.compute_outputs() or {}  # None: the outputs are attributes
                except Exception as exc:
                    self._fail(f"internal error computing outputs: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
            self._dirty = False

    def _get(self, kind, convert, vrs):
        if self._dirty:
            self._refresh()
        names = self._names[kind]
        out = self._out
        try:
            return [convert(out[n]) if n in out else convert(getattr(self, n)) for n in [names[vr] for vr in vrs]]
        except Exception as exc:
            self.report(
                f"get failed for value references {list(vrs)}: no {kind} variable ({type(exc).__name__}: {exc})"
            )
            return [convert() for _ in vrs]

    def get_real(self, vrs):
        return self._get("Real", float, vrs)

    def get_integer(self, vrs):
        return self._get("Integer", int, vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", bool, vrs)

    def _inputs_finite(self):
        try:
            return math.isfinite(sum([getattr(self, name) for name in self._inputs]))
        except TypeError:
            return False

    def do_step(self, current_time, step_size):
        if self._error is not None:
            self.report(self._error)
            return False
        if self._model is None:
            self.report("doStep called before initialization")
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self.report(f"communication step size = {step_size!r} s is not allowed: it must be > 0 and finite")
            return False
        if not self._inputs_finite():
            for name in self._inputs:
                value = getattr(self, name)
                if not math.isfinite(value):
                    self.report(
                        f"input {name} = {value!r} at t = {current_time!r} s is not allowed: "
                        "it must be a finite real number; step not taken"
                    )
                    return False
        try:
            self.advance(current_time, step_size)
        except ParameterError as exc:
            self.report(f"at t = {current_time!r} s: {exc}; step not taken")
            return False
        except Exception as exc:
            self._fail(f"internal error at t = {current_time!r} s: {type(exc).__name__}: {exc}", Fmi2Status.fatal)
            return False
        self._dirty = True
        return True

    # -- state -------------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {
            "vars": {v.name: getattr(self, v.name) for v in self.VARIABLES if v.kind != "output"},
            "t0": self._t0,
            "error": self._error,
            "model": None if self._model is None else self._model_state(),
        }

    def _set_fmu_state(self, state):
        try:
            for name, value in state["vars"].items():
                setattr(self, name, value)
            self._t0 = state["t0"]
            self._error = state["error"]
            self._out = {}
            if state["model"] is None:
                self._model = None
            else:
                self._model = self.make_model()
                self._restore_model_state(state["model"])
        except Exception as exc:
            self._fail(f"cannot restore FMU state: {type(exc).__name__}: {exc}")
        self._dirty = True

    def _model_state(self):
        return self._model.get_state()

    def _restore_model_state(self, state):
        self._model.set_state(state)

    # -- to implement ------------------------------------------------------------------------
    def make_model(self):
        raise NotImplementedError

    def compute_outputs(self):
        raise NotImplementedError

    def advance(self, t, h):
        raise NotImplementedError
