"""Turn a checked system and run options into a :class:`Plan` the engine executes.

A plan resolves everything that does not change during a run: the base step
and number of steps, each component's decimation factor (its step divided by
the base step), each connection's value references and composite affine
transformation, the start values of the chosen parameter set, the recorded
variables, and, for Gauss-Seidel, the order in which components communicate.

Execution order (Gauss-Seidel)
------------------------------
Component ``X`` must come after component ``S`` when a connection ``S.y ->
X.u`` ends at an input ``u`` on which some *connected* output of ``X``
depends directly (``ModelStructure/Outputs/Unknown dependencies``; a missing
attribute means "all inputs"). The order is a topological order of these
edges, ties broken by document order. A cycle of such edges is an algebraic
loop and a problem naming its components.

The graph is built at component granularity from the outputs that are
connected. An output that is connected nowhere creates no edge, so a plant with
a feedthrough diagnostic output can still close a loop with its controller;
but independent feedthrough paths through one component are not told apart, so
a loop may be reported where a variable-level ordering would exist.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

from .errors import InvalidSystemError
from .fmuinfo import FmuInfo, Variable
from .ssd import System
from .validate import channel_type, check_system, step_ratio, unit_conversion

__all__ = ["ALGORITHMS", "Endpoint", "Link", "ComponentPlan", "Plan", "build_plan", "RECORDABLE_TYPES"]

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
class ComponentPlan:
    """Per component: its FMU, decimation factor and start values to apply."""

    name: str
    fmu: FmuInfo
    decimation: int
    start_values: Tuple[Tuple[Variable, object], ...] = ()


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
        Component names in communication order.
    components : dict of str to ComponentPlan
    links : tuple of Link
    record : tuple of Endpoint
        Recorded columns, in column order.
    """

    system: System
    algorithm: str
    parameter_set: Optional[str]
    start_time: float
    stop_time: float
    base_step: float
    n_steps: int
    record_every: int
    order: Tuple[str, ...]
    components: Dict[str, ComponentPlan]
    links: Tuple[Link, ...]
    record: Tuple[Endpoint, ...]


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


def _resolve_record(system: System, fmus: Dict[str, FmuInfo], names: Optional[Sequence[str]],
                    problems: List[str]) -> List[Endpoint]:
    result: List[Endpoint] = []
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
        comp = next((c for c in comp_names if full.startswith(c + ".")), None)
        if comp is None:
            problems.append(f"record '{full}': no component of that name (expected component.variable)")
            continue
        var = fmus[comp].variables.get(full[len(comp) + 1:])
        if var is None:
            problems.append(f"record '{full}': component '{comp}' has no variable '{full[len(comp) + 1:]}'")
            continue
        if var.type not in RECORDABLE_TYPES:
            problems.append(f"record '{full}': variables of type {var.type} cannot be recorded")
            continue
        if full not in seen:
            seen.add(full)
            result.append(_endpoint(system, comp, var))
    return result


def _links(system: System, fmus: Dict[str, FmuInfo], problems: List[str]) -> List[Link]:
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


def feedthrough(link: Link, fmus: Dict[str, FmuInfo], connected_outputs: Dict[str, set]) -> bool:
    """Whether a connected output of the link's target depends directly on the link's target input."""
    fmu = fmus[link.target.component]
    return any(
        link.target.variable.name in fmu.depends_on(out)
        for out in connected_outputs.get(link.target.component, ())
        if fmu.variables[out].causality == "output"
    )


def _order(system: System, fmus: Dict[str, FmuInfo], links: List[Link], problems: List[str]) -> Tuple[str, ...]:
    names = [c.name for c in system.components]
    index = {n: i for i, n in enumerate(names)}
    connected: Dict[str, set] = {}
    for link in links:
        connected.setdefault(link.source.component, set()).add(link.source.variable.name)
    succ: Dict[str, set] = {n: set() for n in names}
    edge_labels: Dict[Tuple[str, str], List[str]] = {}
    for link in links:
        if feedthrough(link, fmus, connected):
            s, x = link.source.component, link.target.component
            succ[s].add(x)
            edge_labels.setdefault((s, x), []).append(link.label)
    indeg = {n: 0 for n in names}
    for s in names:
        for x in succ[s]:
            indeg[x] += 1
    ready = sorted((n for n in names if indeg[n] == 0), key=index.get)
    order: List[str] = []
    while ready:
        n = ready.pop(0)
        order.append(n)
        for x in succ[n]:
            indeg[x] -= 1
            if indeg[x] == 0:
                ready.append(x)
                ready.sort(key=index.get)
    if len(order) < len(names):
        rest = [n for n in names if n not in order]
        reach = {n: _reachable(n, succ) for n in rest}
        reported = set()
        for n in rest:
            if n in reported or n not in reach[n]:
                continue
            loop = [m for m in rest if m in reach[n] and n in reach[m]]
            reported.update(loop)
            labels = [lbl for (s, x), lbls in edge_labels.items() if s in loop and x in loop for lbl in lbls]
            problems.append(
                f"algebraic loop: components {', '.join(repr(m) for m in loop)} form a cycle of direct "
                f"feedthrough (connections {', '.join(repr(lbl) for lbl in labels)}); Gauss-Seidel needs "
                "an acyclic feedthrough graph (declare the outputs' dependencies if they are independent of "
                "these inputs, or use algorithm='jacobi', which delays each connection by one step)"
            )
        order.extend(rest)
    return tuple(order)


def _reachable(start: str, succ: Dict[str, set]) -> set:
    seen, stack = set(), [start]
    while stack:
        for x in succ[stack.pop()]:
            if x not in seen:
                seen.add(x)
                stack.append(x)
    return seen


def build_plan(
    system: System,
    fmus: Dict[str, Optional[FmuInfo]],
    problems: List[str],
    *,
    parameter_set: Optional[str] = None,
    algorithm: str = "gauss-seidel",
    start_time: Optional[float] = None,
    stop_time: Optional[float] = None,
    step_size: Optional[float] = None,
    output_interval: Optional[float] = None,
    record: Optional[Sequence[str]] = None,
) -> Plan:
    """Check the system and the options, then resolve a :class:`Plan`.

    Parameters
    ----------
    system, fmus
        As for :func:`auvcosim.master.validate.check_system`.
    problems : list of str
        Problems found while loading (they are reported together with the
        ones found here).
    parameter_set, algorithm, start_time, stop_time, step_size, output_interval, record
        See :func:`auvcosim.master.simulate`.

    Raises
    ------
    InvalidSystemError
        With every problem of loading, of the system and of the options.
    """
    source = str(system.origin) if system.origin else None
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
    h = step_size if step_size is not None else system.base_step
    if h is None:
        problems.append(
            "experiment: no base step; pass step_size or give osp:FixedStepAlgorithm baseStepSize in the "
            "ssd:DefaultExperiment"
        )
    elif not h > 0.0:
        problems.append(f"experiment: step size {h} must be positive")
        h = None
    selected = check_system(system, fmus, problems, parameter_set=parameter_set, base_step=h)

    t0 = system.default_experiment.start if start_time is None else float(start_time)
    stop = system.default_experiment.stop if stop_time is None else float(stop_time)
    n_steps, every = 0, 1
    if stop is None:
        problems.append("experiment: no stop time; pass stop_time or give ssd:DefaultExperiment stopTime")
    elif stop < t0:
        problems.append(f"experiment: stop time {stop:g} s is before the start time {t0:g} s")
    elif h is not None and stop > t0:
        ratio = step_ratio(stop - t0, h)
        if ratio is None:
            problems.append(
                f"experiment: the interval {t0:g} .. {stop:g} s is not an integer multiple of the step {h:g} s"
            )
        else:
            n_steps = ratio
    if output_interval is not None and h is not None:
        ratio = step_ratio(float(output_interval), h)
        if ratio is None:
            problems.append(f"experiment: output interval {output_interval:g} s is not a multiple of the step {h:g} s")
        else:
            every = ratio

    if any(fmus.get(c.name) is None for c in system.components) or not system.components:
        if not system.components and not problems:
            problems.append("system: has no components")
        raise InvalidSystemError(problems, source=source)

    system_ok = not problems
    columns = _resolve_record(system, fmus, record, problems)
    links: List[Link] = []
    order: Tuple[str, ...] = tuple(c.name for c in system.components)
    if system_ok:
        links = _links(system, fmus, problems)
        if algorithm == "gauss-seidel":
            order = _order(system, fmus, links, problems)
    if problems:
        raise InvalidSystemError(problems, source=source)

    values = system.parameter_sets[selected].values if selected else {}
    components = {}
    for comp in system.components:
        fmu = fmus[comp.name]
        starts = tuple((fmu.variables[n], _coerce(fmu.variables[n], pv.value))
                       for n, pv in values.get(comp.name, {}).items())
        m = step_ratio(comp.step_size_hint, h) if comp.step_size_hint is not None else 1
        components[comp.name] = ComponentPlan(comp.name, fmu, m, starts)
    return Plan(
        system=system, algorithm=algorithm, parameter_set=selected, start_time=t0, stop_time=stop,
        base_step=h, n_steps=n_steps, record_every=every, order=order, components=components,
        links=tuple(links), record=tuple(columns),
    )
