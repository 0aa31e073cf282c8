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

A cycle of this graph is an algebraic loop. Classical Gauss-Seidel masters
break it by delaying a connection by one step, and so does this one by
default: :func:`choose_delayed` picks the connections (the fewest; see there
for the tie-breaks), whose targets are then set at the start of each pass
from the values their sources gave at the previous communication point (at
``t0``: the values after initialization); the plan lists them
(:attr:`Plan.delayed`, ``Result.meta["delayed"]`` and a warning). FMUs that
declare no output dependencies count as having feedthrough from every input
to every output (FMI 2.0), which is where such cycles usually come from. With
``strict=True`` a cycle is refused instead: one problem per cycle naming its
components with counts, the connections and dependency pairs in
``InvalidSystemError.details``. Otherwise :func:`_schedule` emits a topological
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

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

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
    delayed : tuple of str
        Gauss-Seidel: labels of the connections delayed by one step to break
        cycles of direct feedthrough (empty when there is none, or ``strict``).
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
    delayed: tuple[str, ...] = ()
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


def family_of(var: Variable) -> str:
    """The get/set family (buffer type) of a variable: ``Real``, ``Integer``, ``Boolean``, ``String``
    for FMI 2.0; ``fmi1Boolean`` (a C ``char``) and the others for FMI 1.0; the FMI 3.0 type
    (``Float64``, ``Int32``, ...; ``fmi3Boolean`` a C ``bool``, ``fmi3String``; enumerations travel as
    ``Int64``) for FMI 3.0."""
    if var.fmi_version == "3.0":
        if var.type == "Enumeration":
            return "Int64"
        if var.fmi_type in ("Boolean", "String"):
            return f"fmi3{var.fmi_type}"
        return var.fmi_type
    family = channel_type(var.type)
    if var.fmi_version == "1.0" and family == "Boolean":
        return "fmi1Boolean"
    return family


def _endpoint(system: System, comp: str, var: Variable) -> Endpoint:
    return Endpoint(comp, var, family_of(var), _unit_of(system, comp, var))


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
            for var in fmu.variables.values():  # arrays as their elements
                if var.causality in ("input", "output") and var.type in RECORDABLE_TYPES and not var.shape:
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
        parts = [found]
        if found.shape:  # an array: one column per element
            parts = [v for v in fmus[owner].variables.values() if v.parent == found.name]
        for part in parts:
            label = f"{owner}.{part.name}"
            if label not in seen:
                seen.add(label)
                result.append(_endpoint(system, owner, part))
    return result


def _links(system: System, fmus: dict[str, FmuInfo], problems: list[str]) -> list[Link]:
    """One Link per connection; a connection of two FMI 3.0 arrays is one Link per element."""
    links = []
    for conn in system.connections:
        start_comp, end_comp = system.component(conn.start_element), system.component(conn.end_element)
        assert start_comp is not None and end_comp is not None  # checked by check_system before
        start_c, end_c = start_comp.connector(conn.start_connector), end_comp.connector(conn.end_connector)
        assert start_c is not None and end_c is not None
        src_var = fmus[conn.start_element].variables[conn.start_connector]
        dst_var = fmus[conn.end_element].variables[conn.end_connector]
        factor, offset = 1.0, 0.0
        if src_var.type == "Real":
            uf, uo = unit_conversion(system, conn, start_c, end_c, problems)
            factor, offset = conn.factor * uf, conn.factor * uo + conn.offset
        if src_var.shape or dst_var.shape:
            if src_var.size != dst_var.size or bool(src_var.shape) != bool(dst_var.shape):
                problems.append(
                    f"connection '{conn.label}': sizes differ ({src_var.size} value(s) -> {dst_var.size}); an "
                    "array connects to an array of the same size, an element (name[i]) to a scalar"
                )
                continue
            pairs = zip(
                [v for v in fmus[conn.start_element].variables.values() if v.parent == src_var.name],
                [v for v in fmus[conn.end_element].variables.values() if v.parent == dst_var.name],
            )
        else:
            pairs = zip([src_var], [dst_var])
        for s_var, d_var in pairs:
            src = _endpoint(system, conn.start_element, s_var)
            dst = _endpoint(system, conn.end_element, d_var)
            links.append(Link(conn.label, src, dst, factor, offset))
    return links


def _merge_array_sets(ops: list[Op]) -> list[Op]:
    """Set all elements of one FMI 3.0 input array in one op (the last that sets any of them).

    FMI 3.0 sets an array as a whole; outputs that depend on an array depend on all of its
    elements, so setting the earlier elements later is still in time for them.
    """
    last: dict[tuple[str, str], int] = {}
    for i, op in enumerate(ops):
        for link in op.links:
            parent = link.target.variable.parent
            if parent is not None:
                last[(op.component, parent)] = i
    if not last:
        return ops
    moved: dict[int, list[Link]] = {}
    out: list[Op] = []
    for i, op in enumerate(ops):
        if op.kind != "set":
            out.append(op)
            continue
        keep = []
        for link in op.links:
            parent = link.target.variable.parent
            j = last.get((op.component, parent)) if parent is not None else None
            if j is not None and j != i:
                moved.setdefault(j, []).append(link)
            else:
                keep.append(link)
        out.append(Op(op.component, "set", links=tuple(keep)))
    merged = []
    for i, op in enumerate(out):
        if i in moved:
            op = Op(op.component, "set", links=tuple(moved[i]) + op.links)
        if op.kind == "get" or op.links:
            merged.append(op)
    return merged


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
    system: System,
    fmus: dict[str, FmuInfo],
    links: list[Link],
    reads: list[Endpoint],
    problems: list[str],
    delayed: frozenset = frozenset(),
    details: list[str] | None = None,
) -> tuple[tuple[str, ...], tuple[Op, ...]]:
    """Component order and Gauss-Seidel operations (algorithm in the module docstring).

    Links whose label is in ``delayed`` are set first, before any read of the pass, from the
    values their sources gave at the previous communication point. Cycles left are appended to
    ``problems`` (a summary each) and ``details`` (every connection and dependency).
    """
    details = [] if details is None else details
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
    for n in names:  # delayed connections first: their sources' buffers still hold the previous values
        early = tuple(link for link in into[n] if link.label in delayed)
        if early:
            ops.append(Op(n, "set", links=early))
            done.update((n, link.target.variable.name) for link in early)

    def readable(n: str, e: Endpoint) -> bool:  # once the ready inputs of n are set
        return all((n, u) in done or source[(n, u)] in got for u in deps[(n, e.variable.name)])

    def emit(n: str, kind: str, items: list[Any]) -> None:
        if not items:
            return
        if ops and ops[-1].component == n and ops[-1].kind == kind:
            last = ops.pop()
            earlier: list[Any] = list(last.links) if kind == "set" else list(last.reads)
            items = earlier + items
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
        declared = {(n, o): d for n in names for o, d in fmus[n].output_dependencies.items()}
        _report_loops(names, links, outs, deps, got, done, problems, details, declared)
        return tuple(order + [n for n in names if n not in order]), tuple(ops)
    for n in order:
        emit(n, "set", [link for link in into[n] if (n, link.target.variable.name) not in done])
    for n in order:
        emit(n, "get", [e for e in outs[n] if (n, e.variable.name) not in got])
    return tuple(order), tuple(ops)


MAX_SUBSET_CHECKS = 20000
"""Acyclicity checks the exact choice of delayed connections may make before it falls back to
the greedy choice (assumed: a fraction of a second; far more than any system seen here needs)."""


def _variable_graph(
    names: list[str], fmus: dict[str, FmuInfo], links: list[Link], reads: list[Endpoint]
) -> tuple[dict[tuple, list[tuple]], dict[tuple, Link]]:
    """The graph of :mod:`.plan`'s module docstring; edges from links are mapped to their link."""
    succ: dict[tuple, list[tuple]] = {}
    by_edge: dict[tuple, Link] = {}
    into: dict[str, set[str]] = {n: set() for n in names}
    for link in links:
        into[link.target.component].add(link.target.variable.name)
        a = ("out", link.source.component, link.source.variable.name)
        b = ("in", link.target.component, link.target.variable.name)
        succ.setdefault(a, []).append(b)
        by_edge[(a, b)] = link
    seen = set()
    for e in [link.source for link in links] + list(reads):
        key = (e.component, e.variable.name)
        if key in seen:
            continue
        seen.add(key)
        for u in sorted(_dependencies(fmus[e.component], e.variable, frozenset(into[e.component]))):
            succ.setdefault(("in", e.component, u), []).append(("out", e.component, e.variable.name))
    return succ, by_edge


def _acyclic(succ: dict[tuple, list[tuple]], removed: set) -> bool:
    """True if the graph without the edges in ``removed`` has no cycle (iterative DFS)."""
    state: dict[tuple, int] = {}  # 1 on the stack, 2 done
    for root in succ:
        if root in state:
            continue
        stack = [(root, iter(succ.get(root, ())))]
        state[root] = 1
        while stack:
            node, it = stack[-1]
            for nxt in it:
                if (node, nxt) in removed:
                    continue
                st = state.get(nxt)
                if st == 1:
                    return False
                if st is None:
                    state[nxt] = 1
                    stack.append((nxt, iter(succ.get(nxt, ()))))
                    break
            else:
                state[node] = 2
                stack.pop()
    return True


def choose_delayed(
    system: System, fmus: dict[str, FmuInfo], links: list[Link], reads: list[Endpoint]
) -> tuple[tuple[Link, ...], str]:
    """Connections to delay by one step so that Gauss-Seidel can order the rest; and how they were chosen.

    Only connections can be delayed (feedthrough is inside the FMUs). Among the connections on
    cycles of the variable graph, the choice is, in this order of preference:

    1. the fewest connections whose removal leaves the graph acyclic (exact search by
       increasing size, at most :data:`MAX_SUBSET_CHECKS` checks);
    2. the fewest into inputs on which some output's dependence is *declared* in the FMU's
       ModelStructure (delaying where the dependence is only assumed, because the FMU declares
       none, costs nothing if the FMU has no real feedthrough there);
    3. the fewest "forward" connections (from a component earlier in the SSD's order to a later
       one): classical Gauss-Seidel runs components in their order and delays what flows back;
    4. the earliest connections in the SSD's order.

    If the exact search exceeds its budget, a greedy pass takes, while a cycle remains, the best
    connection by the keys 2-4 among those still on a cycle (not guaranteed the fewest; the
    method is stated in the returned text).
    """
    names = [c.name for c in system.components]
    succ, by_edge = _variable_graph(names, fmus, links, reads)
    if _acyclic(succ, set()):
        return (), "none needed"
    position = {n: i for i, n in enumerate(names)}
    index = {link.label: i for i, link in enumerate(links)}

    def declared(link: Link) -> int:
        fmu, u = fmus[link.target.component], link.target.variable.name
        return int(any(d is not None and u in d for d in fmu.output_dependencies.values()))

    def key(link: Link) -> tuple[int, int, int]:
        forward = int(position[link.target.component] > position[link.source.component])
        return declared(link), forward, index[link.label]

    # candidates: connections inside a strongly connected set of the graph
    reach = {v: _reachable(v, succ) for v in list(succ)}
    edge_of: dict[str, set] = {}  # label -> its edges (an array connection has one per element)
    for edge, link in by_edge.items():
        edge_of.setdefault(link.label, set()).add(edge)
    first_of: dict[str, Link] = {}
    for (a, b), link in by_edge.items():
        if a in reach.get(b, set()):
            first_of.setdefault(link.label, link)
    candidates = sorted(first_of.values(), key=key)
    checks = 0
    for size in range(1, len(candidates) + 1):
        best = None
        for combo in itertools.combinations(candidates, size):
            checks += 1
            if checks > MAX_SUBSET_CHECKS:
                break
            if _acyclic(succ, set().union(*(edge_of[link.label] for link in combo))):
                score = tuple(map(sum, zip(*(key(link)[:2] for link in combo)))) + (
                    sorted(index[link.label] for link in combo),
                )
                if best is None or score < best[0]:
                    best = (score, combo)
        if best is not None:
            chosen = tuple(sorted(best[1], key=lambda link: index[link.label]))
            return chosen, "exact: the fewest connections"
        if checks > MAX_SUBSET_CHECKS:
            break
    removed: set = set()
    chosen_list: list[Link] = []
    while not _acyclic(succ, removed):
        reach = {v: _reachable_without(v, succ, removed) for v in list(succ)}
        on_cycle = [link for (a, b), link in by_edge.items() if (a, b) not in removed and a in reach.get(b, set())]
        pick = min(on_cycle, key=key)
        removed |= edge_of[pick.label]
        chosen_list.append(pick)
    return tuple(sorted(chosen_list, key=lambda link: index[link.label])), (
        f"greedy (the exact search stopped after {MAX_SUBSET_CHECKS} checks; not necessarily the fewest)"
    )


def _reachable_without(start, succ: dict, removed: set) -> set:
    seen, stack = set(), [start]
    while stack:
        node = stack.pop()
        for x in succ.get(node, ()):
            if (node, x) not in removed and x not in seen:
                seen.add(x)
                stack.append(x)
    return seen


def _report_loops(
    names: list[str],
    links: list[Link],
    outs: dict[str, list[Endpoint]],
    deps: dict[tuple[str, str], frozenset],
    got: set,
    done: set,
    problems: list[str],
    details: list[str],
    fmus_deps: dict[tuple[str, str], frozenset | None],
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
        assumed = sum(
            1 for x in cycle if x[0] == "out" and fmus_deps.get((x[1], x[2])) is None and (x[1], x[2]) in fmus_deps
        )
        n_deps = sum(1 for x in cycle if x[0] == "in" for w in succ.get(x, ()) if w in cycle)
        problems.append(
            f"algebraic loop: components {', '.join(repr(n) for n in comps)} form a cycle of direct "
            f"feedthrough through {len(labels)} connection(s) and {n_deps} output-on-input dependencies"
            + (f" ({assumed} output(s) declare no dependencies: all assumed)" if assumed else "")
            + "; strict Gauss-Seidel refuses it (without strict it delays connections to break the cycle; or "
            "declare the outputs' dependencies, or use algorithm='jacobi'); details: --verbose or "
            "InvalidSystemError.details"
        )
        details.append(
            f"algebraic loop of {', '.join(repr(n) for n in comps)}: connections "
            f"{', '.join(repr(lbl) for lbl in labels)}; outputs depending on inputs: {', '.join(through)}"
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
    strict: bool = False,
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
    strict : bool
        Gauss-Seidel: refuse a cycle of direct feedthrough (algebraic loop)
        instead of delaying connections to break it (:func:`choose_delayed`).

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
    delayed: tuple[Link, ...] = ()
    details: list[str] = []
    if system_ok:
        links = _links(system, loaded, problems)
        if algorithm == "gauss-seidel":
            reads = read_variables(links, columns)
            if not strict:
                delayed, _how = choose_delayed(system, loaded, links, reads)
            order, schedule = _schedule(
                system, loaded, links, reads, problems, frozenset(link.label for link in delayed), details
            )
            schedule = tuple(_merge_array_sets(list(schedule)))
    if problems or h is None or stop is None:
        raise InvalidSystemError(problems or ["experiment: has no step or stop time"], source=source, details=details)
    for link in delayed:
        note = (
            f"connection '{link.label}': delayed by one step (Gauss-Seidel breaks a cycle of direct feedthrough "
            "there; strict=True refuses such systems)"
        )
        warned.append(note)
        if warnings is not None:
            warnings.append(note)

    values = system.parameter_sets[selected].values if selected else {}
    arrays = [
        f"parameter '{comp}.{n}': an FMI 3.0 array or array element cannot be given a value here (SSP 1.0 "
        "parameter sets hold scalars); it keeps its start value"
        for comp, given in list(values.items()) + list(overrides.items())
        if comp in loaded
        for n in given
        if n in loaded[comp].variables and (loaded[comp].variables[n].shape or loaded[comp].variables[n].parent)
    ]
    if arrays:
        raise InvalidSystemError(arrays, source=source)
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
        delayed=tuple(link.label for link in delayed),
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
