"""The pythonfmu3 ``Fmi3Slave`` subclass that serves a ``VARIABLES`` specification by value reference.

pythonfmu3 0.3.4 serves a variable through per-variable getter/setter closures and needs numpy
for every array variable (``Arrayable`` imports it, the setter calls ``numpy.reshape``); this
class replaces its ``get_*``/``set_*`` with one table lookup per value reference and keeps an
array as a plain list, so an FMU built on it needs only the standard library at run time.

The class is called ``Fmi3Slave`` on purpose: pythonfmu3's builder and its C++ loader find the
FMU class of a script with the regular expression ``class (\\w+)\\(([^)]*\\bFmi3Slave(?:Base)?\\b[^)]*)\\)``,
so the base list on the class line must contain the word ``Fmi3Slave``; an FMU script writes
``class Name(_slave.Fmi3Slave):`` on one line.

Used by the empty FMU and the test FMU; the model FMUs use :mod:`.adapter`, which serves the FMI 2.0
glue's classes with its error policy and state format. The policy here: no
exception leaves a call (pythonfmu3 turns one into fmi3Fatal and later calls on that instance can
crash the host); an unknown value reference, a wrong type or a wrong number of values is logged
with status error, a get then returns zeros and a set changes nothing.
"""

import json

from pythonfmu3 import Fmi3Slave as _Fmi3Slave
from pythonfmu3 import Fmi3Status

from .spec import TIME, value_references

_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False}
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool}


class Fmi3Slave(_Fmi3Slave):
    """A pythonfmu3 slave whose variables are the attributes named by ``VARIABLES``.

    Subclasses set ``VARIABLES`` (tuple of :class:`~.spec.Var`) and may override
    :meth:`advance` (one communication step; the default does nothing).
    """

    VARIABLES = ()
    author = "auvcosim contributors"
    # the texts are in the FMU's documentation/licenses/ (src/auvcosim/build3.py)
    license = "MIT (model); bundled: pythonfmu3 MIT; see documentation/licenses"
    version = "0.1.0"
    description = ""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = type(self)
        # pythonfmu3's __init__ sets these to None on the instance; the class's values apply
        for attr in ("author", "license", "version", "description"):
            setattr(self, attr, getattr(cls, attr))
        refs = value_references(self.VARIABLES)
        # value reference -> (attribute, type, number of elements)
        self._table = {refs[v.name]: (v.name, v.type, v.size, bool(v.dims)) for v in self.VARIABLES}
        self._table[refs[TIME]] = (TIME, "Real", 1, False)
        for v in self.VARIABLES:
            setattr(self, v.name, [_CONVERT[v.type](x) for x in v.starts] if v.dims else v.start)
        self.time = 0.0

    def report(self, message, status=Fmi3Status.error):
        """Log ``message`` prefixed with the instance name (FMI 3.0 messages are not printf formats)."""
        self.log(f"{self.instance_name}: {message}", status)

    # -- values ------------------------------------------------------------------------------
    def _entries(self, kind, vrs):
        entries = []
        for vr in vrs:
            entry = self._table.get(vr)
            if entry is None or entry[1] != kind:
                what = "no variable" if entry is None else f"variable {entry[0]} is {entry[1]}"
                self.report(f"value reference {vr}: {what}, not {kind}; call refused")
                return None
            entries.append(entry)
        return entries

    def _get(self, kind, vrs):
        entries = self._entries(kind, vrs)
        if entries is None:
            return [_ZERO[kind]] * len(vrs)
        out = []
        for name, _, _, array in entries:
            if array:
                out.extend(getattr(self, name))
            else:
                out.append(getattr(self, name))
        return out

    def _set(self, kind, vrs, values):
        entries = self._entries(kind, vrs)
        if entries is None:
            return
        if sum(e[2] for e in entries) != len(values):
            self.report(
                f"set of value references {list(vrs)}: {len(values)} values given, "
                f"{sum(e[2] for e in entries)} expected; call refused"
            )
            return
        if any(e[0] == TIME for e in entries):
            self.report(f"set of value references {list(vrs)}: the independent variable time cannot be set")
            return
        convert = _CONVERT[kind]
        offset = 0
        for name, _, size, array in entries:
            if array:
                setattr(self, name, [convert(x) for x in values[offset : offset + size]])
            else:
                setattr(self, name, convert(values[offset]))
            offset += size

    def get_float64(self, vrs):
        return self._get("Real", vrs)

    def get_int32(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def set_float64(self, vrs, values):
        self._set("Real", vrs, values)

    def set_int32(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    # -- stepping ----------------------------------------------------------------------------
    def do_step(self, current_time, step_size):
        try:
            self.advance(current_time, step_size)
        except Exception as exc:  # never let an exception reach pythonfmu3 (docs/fmi3.md)
            self.report(f"internal error at t = {current_time!r} s: {type(exc).__name__}: {exc}", Fmi3Status.fatal)
            return False
        self.time = current_time + step_size
        return True

    def advance(self, t, h):
        """Advance the model from ``t`` by ``h`` (s); the default model has no dynamics."""

    # -- state -------------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"vars": {v.name: getattr(self, v.name) for v in self.VARIABLES}, "time": self.time}

    def _set_fmu_state(self, state):
        if "error" in state:
            self.report(f"cannot restore FMU state: {state['error']}; state unchanged")
            return
        try:
            for name, value in state["vars"].items():
                setattr(self, name, value)
            self.time = state["time"]
        except Exception as exc:
            self.report(f"cannot restore FMU state: {type(exc).__name__}: {exc}")

    @staticmethod
    def _fmu_state_to_bytes(state):
        return json.dumps(state, sort_keys=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data):
        try:
            return json.loads(data.decode("utf-8"))
        except Exception:  # a malformed state must not raise (pythonfmu3 would report fmi3Fatal)
            return {"error": "the serialized state is not one this FMU wrote"}
