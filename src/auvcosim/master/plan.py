"""Turn a checked system and run options into a :class:`Plan` the engine executes.

A plan resolves everything that does not change during a run: the base step
and number of steps, each component's decimation factor (its step divided by
the base step), each connection's value references and composite affine
transformation, the start values of the chosen parameter set, the recorded
variables, and, for Gauss-Seidel, the sequence of set and get operations of
each communication point.

Communication schedule (Gauss-Seidel)
-------------------------------------
The order is found at the level of variables, as FMI allows: several
``fmi2Set*``/``fmi2Get*`` calls on one component at one communication point,
and an output read after setting only the inputs it depends on is valid. The
nodes of the graph are the variables read (connected sources and recorded
variables) and the connected inputs; the edges are

* ``S.y -> X.u`` for each connection (set ``u`` after reading ``y``), and
* ``X.u -> X.y`` when ``y`` depends directly on ``u``
  (``ModelStructure/Outputs/Unknown dependencies``; a missing attribute means
  "all inputs"; a recorded local, for which FMI declares nothing, depends on
  all connected inputs of its component; parameters depend on none).

A cycle of this graph is an algebraic loop: a problem naming its components,
connections and dependencies. Otherwise :func:`_schedule` emits a topological
order of the graph a component at a time, as a sequence of :class:`Op`
(``set`` the ready inputs of a component, ``get`` its readable variables):

1. *Visit*: the first component in document order all of whose remaining
   connected outputs can be read once its ready inputs are set (an input is
   ready when its source has been read), and that is either not visited yet
   or still has connected outputs to read. It sets all its ready inputs in
   one op and reads everything it can in one op.
2. If no component qualifies (a cycle at component level, e.g. a guidance
   feeding a controller's setpoint and fed back by the controller's output,
   on which only another of its outputs depends): a *partial visit* (the
   same, reading only what is readable) of the first component that has a
   readable connected output and waits only for components that wait for it
   (a component in a terminal strongly connected set of the "waits for"
   graph; splitting a component that waits for such a set would not help).
   If there is none, the rest is an algebraic loop.
3. After the pass: the inputs still unset (fed by components visited after
   their target; no connected output depends on them), one op per component
   in visit order; then the recorded variables that depend on them, likewise.

Consecutive ops of one kind on one component are merged. When the
component-level graph (an edge ``S -> X`` for a connection ``S.y -> X.u``
on which a connected output of ``X`` depends) is acyclic, rule 2 never
applies and rule 1 is Kahn's algorithm on that graph with ties broken by
document order: each component is visited once (one set and one get per
component and type, plus the calls of step 3), and :attr:`Plan.order` is that
component order. A component is visited more than once only to break a
component-level cycle that is no algebraic loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .errors import InvalidSystemError
from .fmuinfo import FmuInfo, Variable
from .limits import ENV_MAX_STEPS, Limits
from .ssd import System
from .validate import _not_settable, channel_type, check_system, settable, step_ratio, unit_conversion

__all__ = [
    "ALGORITHMS",
    "Endpoint",
    "Link",
    "Op",
    "ComponentPlan",
    "Plan",
    "build_plan",
    "read_variables",
    "RECORDABLE_TYPES",
]

ALGORITHMS = ("gauss-seidel", "jacobi")
RECORDABLE_TYPES = ("Real", "Integer", "Boolean", "Enumeration")


@dataclass(frozen=True)
class Endpoint:
    """One variable of one component, with the get/set family and its unit."""

    component: str
    variable: Variable
    channel: str
    unit: str = ""

    @property
    def name(self) -> str:
        """``component.variable``, the column name in results."""
        return f"{self.component}.{self.variable.name}"


@dataclass(frozen=True)
class Link:
    """A resolved connection: ``target = factor * source + offset``.

    ``factor``/``offset`` compose the unit conversion and the SSD's
    linear transformation (identity for non-Real connections).
    """

    label: str
    source: Endpoint
    target: Endpoint
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Op:
    """One communication operation of the Gauss-Seidel pass on one component.

    ``kind == "set"``: set the targets of ``links`` (one ``fmi2Set*`` call per
    type); ``kind == "get"``: read ``reads`` (one ``fmi2Get*`` call per type).
    """

    component: str
    kind: str
    links: tuple[Link, ...] = ()
    reads: tuple[Endpoint, ...] = ()


@dataclass(frozen=True)
class ComponentPlan:
    """Per component: its FMU, decimation factor and start values to apply."""

    name: str
    fmu: FmuInfo
    decimation: int
    start_values: tuple[tuple[Variable, object], ...] = ()


@dataclass(frozen=True)
class Plan:
    """Everything the engine needs for one run.

    Attributes
    ----------
    system : System
    algorithm : str
        ``"gauss-seidel"`` or ``"jacobi"``.
    parameter_set : str or None
    start_time, stop_time, base_step : float
        [s]; ``stop_time == start_time + n_steps * base_step`` to
        :data:`auvcosim.master.validate.RATIO_TOLERANCE`.
    n_steps : int
        Number of base (macro) steps.
    record_every : int
        Output interval in base steps.
    order : tuple of str
        Component names in communication order (Gauss-Seidel: order of first
        visit in :attr:`schedule`; Jacobi: document order).
    components : dict of str to ComponentPlan
    links : tuple of Link
    record : tuple of Endpoint
        Every variable captured at the communication points: the columns the
        caller asked for (the first :attr:`n_columns`), then what observers need.
    n_columns : int
        How many of :attr:`record` are the caller's columns.
    parameters : dict
        ``component.variable -> value`` overrides applied after the parameter set.
    schedule : tuple of Op
        Gauss-Seidel: the operations of one communication point, in order,
        with every component taking part (see the module docstring); empty
        for Jacobi.
    warnings : tuple of str
        What the checks found worth saying that does not stop the run (e.g. a
        parameter set that leaves components at their defaults).
    """

    system: System
    algorithm: str
    parameter_set: str | None
    start_time: float
    stop_time: float
    base_step: float
    n_steps: int
    record_every: int
    order: tuple[str, ...]
    components: dict[str, ComponentPlan]
    links: tuple[Link, ...]
    record: tuple[Endpoint, ...]
    schedule: tuple[Op, ...] = ()
    n_columns: int = -1
    parameters: dict | None = None
    warnings: tuple[str, ...] = ()

    @property
    def columns(self) -> tuple[Endpoint, ...]:
        """The caller's recorded columns."""
        return self.record if self.n_columns < 0 else self.record[: self.n_columns]


def _unit_of(system: System, comp_name: str, var: Variable) -> str:
    comp = system.component(comp_name)
    connector = comp.connector(var.name) if comp else None
    if connector is not None and connector.unit:
        return connector.unit
    return var.unit or ""


def _endpoint(system: System, comp: str, var: Variable) -> Endpoint:
    return Endpoint(comp, var, channel_type(var.type), _unit_of(system, comp, var))


def _coerce(var: Variable, value):
    if var.type == "Real":
        return float(value)
    if var.type in ("Integer", "Enumeration"):
        return int(value)
    if var.type == "Boolean":
        return bool(value)
    return str(value)


def _resolve_record(
    system: System, fmus: dict[str, FmuInfo], names: Sequence[str] | None, problems: list[str]
) -> list[Endpoint]:
    result: list[Endpoint] = []
    if names is None:
        for comp in system.components:
            fmu = fmus[comp.name]
            for var in fmu.variables.values():
                if var.causality in ("input", "output") and var.type in RECORDABLE_TYPES:
                    result.append(_endpoint(system, comp.name, var))
        return result
    if isinstance(names, str):
        names = [names]
    seen = set()
    comp_names = sorted((c.name for c in system.components), key=len, reverse=True)
    for full in names:
        owner = next((c for c in comp_names if full.startswith(c + ".")), None)
        if owner is None:
            problems.append(f"record '{full}': no component of that name (expected component.variable)")
            continue
        found = fmus[owner].variables.get(full[len(owner) + 1 :])
        if found is None:
            problems.append(f"record '{full}': component '{owner}' has no variable '{full[len(owner) + 1 :]}'")
            continue
        if found.type not in RECORDABLE_TYPES:
            problems.append(f"record '{full}': variables of type {found.type} cannot be recorded")
            continue
        if full not in seen:
            seen.add(full)
            result.append(_endpoint(system, owner, found))
    return result


def _links(system: System, fmus: dict[str, FmuInfo], problems: list[str]) -> list[Link]:
    links = []
    for conn in system.connections:
        start_c = system.component(conn.start_element).connector(conn.start_connector)
        end_c = system.component(conn.end_element).connector(conn.end_connector)
        src = _endpoint(system, conn.start_element, fmus[conn.start_element].variables[conn.start_connector])
        dst = _endpoint(system, conn.end_element, fmus[conn.end_element].variables[conn.end_connector])
        factor, offset = 1.0, 0.0
        if src.channel == "Real":
            uf, uo = unit_conversion(system, conn, start_c, end_c, problems)
            factor, offset = conn.factor * uf, conn.factor * uo + conn.offset
        links.append(Link(conn.label, src, dst, factor, offset))
    return links


def read_variables(links: Sequence[Link], record: Sequence[Endpoint]) -> list[Endpoint]:
    """The variables to read: connection sources (link order), then recorded variables that are not connected inputs."""
    connected_inputs = {(link.target.component, link.target.variable.name) for link in links}
    result, seen = [], set()
    for e in [link.source for link in links] + [
        e for e in record if (e.component, e.variable.name) not in connected_inputs
    ]:
        key = (e.component, e.variable.name)
        if key not in seen:
            seen.add(key)
            result.append(e)
    return result


def _dependencies(fmu: FmuInfo, var: Variable, connected: frozenset) -> frozenset:
    """Connected inputs (names) a variable read from ``fmu`` depends on directly."""
    if var.causality == "output":
        return fmu.depends_on(var.name) & connected
    if var.causality == "local":  # FMI 2.0 declares nothing for locals: they may depend on any input
        return connected
    return frozenset()  # parameters, independent, inputs that are not connected


def _schedule(
    system: System, fmus: dict[str, FmuInfo], links: list[Link], reads: list[Endpoint], problems: list[str]
) -> tuple[tuple[str, ...], tuple[Op, ...]]:
    """Component order and Gauss-Seidel operations (algorithm in the module docstring)."""
    names = [c.name for c in system.components]
    into: dict[str, list[Link]] = {n: [] for n in names}
    for link in links:
        into[link.target.component].append(link)
    source = {
        (link.target.component, link.target.variable.name): (link.source.component, link.source.variable.name)
        for link in links
    }
    sources = set(source.values())
    outs: dict[str, list[Endpoint]] = {n: [] for n in names}
    for e in reads:
        outs[e.component].append(e)
    deps: dict[tuple[str, str], frozenset] = {}
    for n in names:
        connected = frozenset(link.target.variable.name for link in into[n])
        for e in outs[n]:
            deps[(n, e.variable.name)] = _dependencies(fmus[n], e.variable, connected)

    got: set = set()  # (component, variable) read
    done: set = set()  # (component, input) set
    order: list[str] = []
    ops: list[Op] = []

    def readable(n: str, e: Endpoint) -> bool:  # once the ready inputs of n are set
        return all((n, u) in done or source[(n, u)] in got for u in deps[(n, e.variable.name)])

    def emit(n: str, kind: str, items: list) -> None:
        if not items:
            return
        if ops and ops[-1].component == n and ops[-1].kind == kind:
            last = ops.pop()
            items = list(last.links if kind == "set" else last.reads) + items
        if kind == "set":
            ops.append(Op(n, "set", links=tuple(items)))
        else:
            ops.append(Op(n, "get", reads=tuple(items)))

    def visit(n: str) -> None:
        sets = [
            link
            for link in into[n]
            if (n, link.target.variable.name) not in done and (link.source.component, link.source.variable.name) in got
        ]
        done.update((n, link.target.variable.name) for link in sets)
        gets = [e for e in outs[n] if (n, e.variable.name) not in got and readable(n, e)]
        got.update((n, e.variable.name) for e in gets)
        emit(n, "set", sets)
        emit(n, "get", gets)
        if n not in order:
            order.append(n)

    def pending(n: str) -> list[Endpoint]:  # connected outputs of n not read yet
        return [e for e in outs[n] if (n, e.variable.name) in sources and (n, e.variable.name) not in got]

    while True:
        left = {n: pending(n) for n in names}
        pick = next((n for n in names if (n not in order or left[n]) and all(readable(n, e) for e in left[n])), None)
        if pick is None:  # a cycle of components: split one that the others do not wait for
            waits = {
                n: {
                    source[(n, u)][0]
                    for e in left[n]
                    for u in deps[(n, e.variable.name)]
                    if (n, u) not in done and source[(n, u)] not in got
                }
                for n in names
            }
            reach = {n: _reachable(n, waits) for n in names}
            pick = next(
                (
                    n
                    for n in names
                    if left[n] and all(n in reach[m] for m in reach[n]) and any(readable(n, e) for e in left[n])
                ),
                None,
            )
        if pick is None:
            break
        visit(pick)

    if any(left.values()):
        _report_loops(names, links, outs, deps, got, done, problems)
        return tuple(order + [n for n in names if n not in order]), tuple(ops)
    for n in order:
        emit(n, "set", [link for link in into[n] if (n, link.target.variable.name) not in done])
    for n in order:
        emit(n, "get", [e for e in outs[n] if (n, e.variable.name) not in got])
    return tuple(order), tuple(ops)


def _report_loops(
    names: list[str],
    links: list[Link],
    outs: dict[str, list[Endpoint]],
    deps: dict[tuple[str, str], frozenset],
    got: set,
    done: set,
    problems: list[str],
) -> None:
    """One problem per cycle (strongly connected set) among the variables the schedule could not order."""
    succ: dict[tuple, list[tuple]] = {}
    for link in links:
        s, t = (link.source.component, link.source.variable.name), (link.target.component, link.target.variable.name)
        if s not in got and t not in done:
            succ.setdefault(("out",) + s, []).append(("in",) + t)
    for n in names:
        for e in outs[n]:
            if (n, e.variable.name) not in got:
                for u in deps[(n, e.variable.name)]:
                    if (n, u) not in done:
                        succ.setdefault(("in", n, u), []).append(("out", n, e.variable.name))
    reach = {v: _reachable(v, succ) for v in succ}
    reported: set = set()
    for v in succ:
        if v in reported or v not in reach[v]:
            continue
        cycle = {w for w in reach[v] if v in reach.get(w, ())}
        reported.update(cycle)
        comps = [n for n in names if any(w[1] == n for w in cycle)]
        labels = [
            link.label
            for link in links
            if ("out", link.source.component, link.source.variable.name) in cycle
            and ("in", link.target.component, link.target.variable.name) in cycle
        ]
        through = [
            f"'{w[1]}.{w[2]}' on '{x[1]}.{x[2]}'"
            for x in sorted(cycle)
            if x[0] == "in"
            for w in succ.get(x, ())
            if w in cycle
        ]
        problems.append(
            f"algebraic loop: components {', '.join(repr(n) for n in comps)} form a cycle of direct "
            f"feedthrough (connections {', '.join(repr(lbl) for lbl in labels)}; outputs depending on inputs: "
            f"{', '.join(through)}); Gauss-Seidel needs an acyclic graph of variables (declare the outputs' "
            "dependencies if they are independent of these inputs, or use algorithm='jacobi', which delays "
            "each connection by one step)"
        )


def _reachable(start, succ: dict) -> set:
    seen, stack = set(), [start]
    while stack:
        for x in succ.get(stack.pop(), ()):
            if x not in seen:
                seen.add(x)
                stack.append(x)
    return seen


def _finite_option(name: str, value, problems: list[str]) -> float | None:
    """An experiment option given through the API as a finite float, else a problem and None."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        problems.append(f"experiment: {name} {value!r} is not a number")
        return None
    if not math.isfinite(x):
        problems.append(f"experiment: {name} {value!r} is not a finite number")
        return None
    return x


def _check_experiment(
    system: System,
    problems: list[str],
    start_time,
    stop_time,
    step_size,
    output_interval,
    max_steps: int,
) -> tuple[float, float | None, float | None, int, int]:
    """Resolve and check the experiment: ``(t0, stop, h, n_steps, record_every)``.

    A value that the SSD gives but :mod:`auvcosim.master.ssd` refused is not
    reported again as missing, and nothing that depends on it is checked.
    """
    refused = system.refused
    h: float | None = None
    if step_size is not None:
        h = _finite_option("step size", step_size, problems)
    elif system.base_step is not None:
        h = system.base_step
    elif "experiment:baseStepSize" not in refused:
        problems.append(
            "experiment: no base step; pass step_size or give osp:FixedStepAlgorithm baseStepSize in the "
            "ssd:DefaultExperiment"
        )
    if h is not None and not h > 0.0:
        problems.append(f"experiment: step size {h:g} s must be positive")
        h = None
    t0: float | None = system.default_experiment.start
    if start_time is not None:
        t0 = _finite_option("start time", start_time, problems)
    elif "experiment:startTime" in refused:
        t0 = None
    stop: float | None = system.default_experiment.stop
    if stop_time is not None:
        stop = _finite_option("stop time", stop_time, problems)
    elif stop is None and "experiment:stopTime" not in refused:
        problems.append("experiment: no stop time; pass stop_time or give ssd:DefaultExperiment stopTime")
    n_steps, every = 0, 1
    if t0 is not None and stop is not None:
        if stop < t0:
            problems.append(f"experiment: stop time {stop:g} s is before the start time {t0:g} s")
        elif h is not None and stop > t0:
            count = (stop - t0) / h
            resolution = math.ulp(max(abs(t0), abs(stop)))
            if not count <= max_steps:  # also for an infinite count
                problems.append(
                    f"experiment: {t0:g} .. {stop:g} s with a step of {h:g} s is {count:.4g} macro steps, more "
                    f"than the limit of {max_steps} (use a larger step or a shorter run, or raise the limit with "
                    f"the environment variable {ENV_MAX_STEPS})"
                )
            elif h < resolution:
                problems.append(
                    f"experiment: the step {h:g} s is below the resolution of time near {max(abs(t0), abs(stop)):g} s "
                    f"({resolution:g} s); successive communication points would coincide"
                )
            elif (ratio := step_ratio(stop - t0, h)) is None:
                problems.append(
                    f"experiment: the interval {t0:g} .. {stop:g} s is not an integer multiple of the step {h:g} s"
                )
            else:
                n_steps = ratio
    if output_interval is not None:
        interval = _finite_option("output interval", output_interval, problems)
        if interval is not None and not interval > 0.0:
            problems.append(f"experiment: output interval {interval:g} s must be positive")
        elif interval is not None and h is not None:
            ratio = step_ratio(interval, h)
            if ratio is None:
                problems.append(f"experiment: output interval {interval:g} s is not a multiple of the step {h:g} s")
            else:
                every = ratio
    return (0.0 if t0 is None else t0), stop, h, n_steps, every


def build_plan(
    system: System,
    fmus: dict[str, FmuInfo | None],
    problems: list[str],
    *,
    parameter_set: str | None = None,
    algorithm: str = "gauss-seidel",
    start_time: float | None = None,
    stop_time: float | None = None,
    step_size: float | None = None,
    output_interval: float | None = None,
    record: Sequence[str] | None = None,
    observe: Sequence[str] = (),
    parameters: dict | None = None,
    max_steps: int | None = None,
    warnings: list[str] | None = None,
) -> Plan:
    """Check the system and the options, then resolve a :class:`Plan`.

    This and :func:`auvcosim.master.system.open_system` are the whole pre-flight
    of a run (:func:`auvcosim.master.system.preflight`): everything refused here
    is refused before any FMU is instantiated.

    Parameters
    ----------
    system, fmus
        As for :func:`auvcosim.master.validate.check_system`.
    problems : list of str
        Problems found while loading (they are reported together with the
        ones found here).
    parameter_set, algorithm, start_time, stop_time, step_size, output_interval, record
        See :func:`auvcosim.master.simulate`.
    observe : sequence of str
        Further ``component.variable`` names to capture for observers.
    parameters : dict, optional
        ``component.variable -> value`` overrides, applied after the
        parameter set's values; each must name a variable that can be set
        before or during initialization (a parameter or an input, not constant).
    max_steps : int, optional
        Most macro steps a run may have; default
        :attr:`auvcosim.master.limits.Limits.max_steps` (environment variable
        ``AUVCOSIM_MAX_STEPS``).
    warnings : list of str, optional
        Appended to with the warnings of :func:`auvcosim.master.validate.check_system`
        (they are also in :attr:`Plan.warnings`).

    Raises
    ------
    InvalidSystemError
        With every problem of loading, of the system and of the options; a
        system that could not be read at all is refused with the problems of
        loading only (nothing else about it would be meaningful).
    """
    source = str(system.origin) if system.origin else None
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
    if not system.readable:
        raise InvalidSystemError(problems or ["system: cannot be read"], source=source)
    limit = Limits.from_env().max_steps if max_steps is None else int(max_steps)
    warned: list[str] = []
    t0, stop, h, n_steps, every = _check_experiment(
        system, problems, start_time, stop_time, step_size, output_interval, limit
    )
    selected = check_system(system, fmus, problems, parameter_set=parameter_set, base_step=h, warnings=warned)
    if warnings is not None:
        warnings.extend(warned)

    if not system.components and not any(r.startswith("element:") for r in system.refused):
        problems.append("system: has no components")  # unless every element was refused (that is the cause)
    if any(fmus.get(c.name) is None for c in system.components) or not system.components:
        raise InvalidSystemError(problems, source=source)
    loaded: dict[str, FmuInfo] = {n: f for n, f in fmus.items() if f is not None}

    system_ok = not problems
    columns = _resolve_record(system, loaded, record, problems)
    n_columns = len(columns)
    if observe:
        have = {e.name for e in columns}
        columns += [e for e in _resolve_record(system, loaded, list(observe), problems) if e.name not in have]
    overrides = _resolve_overrides(system, loaded, parameters or {}, problems)
    links: list[Link] = []
    order: tuple[str, ...] = tuple(c.name for c in system.components)
    schedule: tuple[Op, ...] = ()
    if system_ok:
        links = _links(system, loaded, problems)
        if algorithm == "gauss-seidel":
            order, schedule = _schedule(system, loaded, links, read_variables(links, columns), problems)
    if problems or h is None or stop is None:
        raise InvalidSystemError(problems or ["experiment: has no step or stop time"], source=source)

    values = system.parameter_sets[selected].values if selected else {}
    components = {}
    for comp in system.components:
        fmu = loaded[comp.name]
        given = {n: _coerce(fmu.variables[n], pv.value) for n, pv in values.get(comp.name, {}).items()}
        given.update(overrides.get(comp.name, {}))
        starts = tuple((fmu.variables[n], v) for n, v in given.items())
        m = step_ratio(comp.step_size_hint, h) if comp.step_size_hint is not None else 1
        components[comp.name] = ComponentPlan(comp.name, fmu, m or 1, starts)
    return Plan(
        system=system,
        algorithm=algorithm,
        parameter_set=selected,
        start_time=t0,
        stop_time=stop,
        base_step=h,
        n_steps=n_steps,
        record_every=every,
        order=order,
        components=components,
        links=tuple(links),
        record=tuple(columns),
        schedule=schedule,
        n_columns=n_columns,
        parameters=dict(parameters or {}),
        warnings=tuple(warned),
    )


def _resolve_overrides(
    system: System, fmus: dict[str, FmuInfo], parameters: dict, problems: list[str]
) -> dict[str, dict[str, object]]:
    """``{component: {variable: value}}`` of run-time overrides, every problem appended."""
    out: dict[str, dict[str, object]] = {}
    comp_names = sorted((c.name for c in system.components), key=len, reverse=True)
    for full, value in parameters.items():
        label = f"parameter '{full}'"
        comp = next((c for c in comp_names if str(full).startswith(c + ".")), None)
        if comp is None:
            problems.append(f"{label}: no component of that name (expected component.variable)")
            continue
        fmu = fmus.get(comp)
        if fmu is None:
            continue
        name = full[len(comp) + 1 :]
        var = fmu.variables.get(name)
        if var is None:
            problems.append(f"{label}: component '{comp}' has no variable '{name}'")
            continue
        if not settable(var):
            problems.append(f"{label}: cannot be given a value: {_not_settable(var)}")
            continue
        coerced, why = _coerce_checked(var, value)
        if why is not None:
            problems.append(f"{label}: {why}")
            continue
        out.setdefault(comp, {})[name] = coerced
    return out


def _coerce_checked(var: Variable, value) -> tuple[object, str | None]:
    """``(value converted to the variable's type, None)`` or ``(None, why not)``."""
    kind = var.type
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None, f"value {value!r} is not a real number"
        x = float(value)
        if not math.isfinite(x):
            return None, f"value {value!r} is not finite"
        if var.min is not None and x < var.min or var.max is not None and x > var.max:
            return None, f"value {x!r} is outside the declared range [{var.min}, {var.max}]"
        return x, None
    if kind in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
            return None, f"value {value!r} is not an integer"
        i = int(value)
        if var.min is not None and i < var.min or var.max is not None and i > var.max:
            return None, f"value {i} is outside the declared range [{var.min}, {var.max}]"
        return i, None
    if kind == "Boolean":
        if value in (True, False, 0, 1):
            return bool(value), None
        return None, f"value {value!r} is not a boolean"
    if not isinstance(value, str):
        return None, f"value {value!r} is not a string"
    return value, None
