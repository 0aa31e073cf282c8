"""Check a parsed system against its FMUs and collect every problem.

Nothing is simulated here and nothing stops at the first problem: every check
runs and appends one sentence per problem, each naming the element concerned
(``connection 'a.y -> b.u'``, ``connector 'plant.delta'``, ``component
'plant'``, ``parameter set 'fast'``). :func:`check_system` is used both by
:func:`auvcosim.master.load_system` and before every run.

Checks
------
Connections
    unknown component or connector (connectors must be declared in the SSD);
    direction (the start must be an ``output``, ``parameter`` or
    ``calculatedParameter``, the end an ``input``); type mismatch between the
    two ends (Enumeration and Integer are distinct); an input connected more
    than once; a linear transformation on a non-Real connection; unsupported
    mapping transformations; units that are undefined or whose SI base-unit
    exponents differ.
Connectors
    the FMU has no such variable; the SSD kind disagrees with the FMU's
    causality; the SSD type disagrees with the FMU's type; a unit that
    ``ssd:Units`` does not define. (An FMU input that the SSD does not list
    keeps its start value.)
Parameter sets
    the selected name does not exist (the problem lists the available
    names, bound and listed variants alike); in *every* set (the bound ones
    and the variants listed in ``auvcosim.variants`` annotations, see
    :mod:`auvcosim.master.ssd`), a parameter the FMU does not have, one that the
    master may not set (settable: causality ``parameter`` with variability
    ``fixed`` or ``tunable``, set before ``fmi2EnterInitializationMode``;
    causality ``input``, not constant, set in initialization mode, where
    FMI 2.0 allows setting inputs; not outputs, calculated parameters,
    locals or constants), a value of the wrong type,
    outside the variable's ``min``/``max`` or not one of an Enumeration's
    items. (NaN, infinite values and duplicates are refused by
    :mod:`auvcosim.master.ssd`.)
Components
    missing or unusable FMU (reported by the loader); step size hints that
    are not positive integer multiples of the base step; an FMU that may be
    instantiated only once per process used by several components.
Warnings (the run goes on)
    an input declared in the SSD that is not connected (it keeps its start
    value); the selected parameter set gives values to some components but
    none to others that have parameters (those run with their FMUs' start
    values); a component with ParameterBindings of different parameter sets
    (an SSP 1.0 importer merges them all, libcosim applies the first, so other
    tools do not run the set selected here).

Consequences are not reported twice: an element, unit or experiment value that
:mod:`auvcosim.master.ssd` refused (:attr:`System.refused
<auvcosim.master.ssd.System.refused>`) and a component whose FMU could not be
read are left out of the checks that would only repeat the cause.
"""

from __future__ import annotations

import math

from .fmuinfo import FmuInfo, Variable
from .ssd import Component, Connection, Connector, ParameterValue, System

__all__ = [
    "check_system",
    "select_parameter_set",
    "step_ratio",
    "channel_type",
    "unit_conversion",
    "SETTABLE_CAUSALITIES",
    "SETTABLE_VARIABILITIES",
]

SOURCE_KINDS = ("output", "parameter", "calculatedParameter")
SETTABLE_CAUSALITIES = ("parameter", "input")
SETTABLE_VARIABILITIES = ("fixed", "tunable")  # of parameters; an input may be anything but constant
RATIO_TOLERANCE = 1e-9  # relative; assumed: far above float rounding of k*h, far below any intended mismatch


def channel_type(type_name: str) -> str:
    """The FMI 2.0 get/set family of a type (Enumeration travels as Integer)."""
    return "Integer" if type_name == "Enumeration" else type_name


def step_ratio(value: float, base: float) -> int | None:
    """``value / base`` if it is a positive integer (to :data:`RATIO_TOLERANCE`), else None."""
    q = value / base
    if not math.isfinite(q):
        return None
    n = round(q)
    if n < 1 or abs(n * base - value) > RATIO_TOLERANCE * max(abs(value), base):
        return None
    return n


def select_parameter_set(system: System, name: str | None, problems: list[str]) -> str | None:
    """The variant to apply: ``name`` if it exists, else the first one (or None if there are none).

    A ``name`` that does not exist is a problem listing the available names.
    """
    available = list(system.parameter_sets)
    if name is None:
        return available[0] if available else None
    if name not in system.parameter_sets:
        listed = ", ".join(f"'{n}'" for n in available) if available else "none (the system has no parameter bindings)"
        problems.append(f"parameter set '{name}': not found; available: {listed}")
        return None
    return name


def unit_conversion(
    system: System, conn: Connection, start: Connector, end: Connector, problems: list[str]
) -> tuple[float, float]:
    """Factor and offset converting a value in ``start.unit`` to ``end.unit``.

    ``x_SI = f * x + o`` for each unit, so ``x_end = (f_s * x + o_s - o_e) / f_e``.
    Identity if either connector has no unit or the connection suppresses
    unit conversion.
    """
    if conn.suppress_unit_conversion or not start.unit or not end.unit or start.unit == end.unit:
        return 1.0, 0.0
    us, ue = system.units.get(start.unit), system.units.get(end.unit)
    if us is None or ue is None:
        return 1.0, 0.0  # undefined units are reported per connector
    if us.exponents != ue.exponents:
        problems.append(
            f"connection '{conn.label}': units '{us.name}' and '{ue.name}' have different SI base units; "
            "they cannot be converted"
        )
        return 1.0, 0.0
    return us.factor / ue.factor, (us.offset - ue.offset) / ue.factor


def settable(var: Variable) -> bool:
    """True if a parameter set may give ``var`` a value (see the module docstring)."""
    if var.causality == "input":
        return var.variability != "constant"
    return var.causality == "parameter" and var.variability in SETTABLE_VARIABILITIES


def _check_value(var: Variable, pv: ParameterValue, label: str, problems: list[str]) -> None:
    vtype = var.type
    ok = (
        pv.type == vtype
        or (vtype == "Real" and pv.type == "Integer")
        or (vtype == "Enumeration" and pv.type == "Integer")
    )
    if not ok:
        problems.append(f"{label}: value of type {pv.type} for a variable of type {vtype}")
        return
    if vtype in ("Real", "Integer", "Enumeration"):
        x = float(pv.value)  # finite: ssd refuses NaN and infinite values
        unit = f" {var.unit}" if var.unit and vtype == "Real" else ""
        low = f"{var.min:g}" if var.min is not None else "-inf"
        high = f"{var.max:g}" if var.max is not None else "+inf"
        if (var.min is not None and x < var.min) or (var.max is not None and x > var.max):
            problems.append(
                f"{label}: value {pv.value}{unit} is outside the variable's range [{low}, {high}]{unit} "
                "declared by the FMU"
            )
        elif vtype == "Enumeration" and var.items and int(x) not in var.items:
            problems.append(
                f"{label}: value {pv.value} is not one of the Enumeration's items ({', '.join(map(str, var.items))})"
            )


def _not_settable(var: Variable) -> str:
    if var.variability == "constant":
        return "it is a constant (variability 'constant')"
    return {
        "output": "it is an output, computed by the FMU",
        "calculatedParameter": "it is a calculated parameter, computed by the FMU from its parameters",
        "local": "it is a local variable of the FMU",
        "independent": "it is the independent variable (time)",
    }.get(var.causality, f"its causality is '{var.causality}', variability '{var.variability}'")


def _check_parameters(system: System, fmus: dict[str, FmuInfo | None], problems: list[str]) -> None:
    for ps in system.parameter_sets.values():
        for comp_name, values in ps.values.items():
            fmu = fmus.get(comp_name)
            if fmu is None:
                continue
            for pname, pv in values.items():
                label = f"parameter set '{ps.name}', component '{comp_name}', parameter '{pname}'"
                var = fmu.variables.get(pname)
                if var is None:
                    problems.append(f"{label}: the FMU '{fmu.path.name}' has no such variable")
                    continue
                if not settable(var):
                    problems.append(f"{label}: cannot be given a value: {_not_settable(var)}")
                    continue
                _check_value(var, pv, label, problems)


def _coverage_warning(system: System, fmus: dict[str, FmuInfo | None], selected: str | None) -> str | None:
    """The warning for a parameter set that gives values to some components but not to others."""
    if selected is None:
        return None
    given = system.parameter_sets[selected].values
    if not any(given.values()):
        return None
    left = [
        c.name
        for c in system.components
        if not given.get(c.name)
        and (fmu := fmus.get(c.name)) is not None
        and any(settable(v) for v in fmu.variables.values())
    ]
    if not left:
        return None
    names = ", ".join(f"'{n}'" for n in left)
    return (
        f"parameter set '{selected}': gives no values to component{'s' if len(left) > 1 else ''} {names}, "
        f"which {'run' if len(left) > 1 else 'runs'} with the start values of {'their' if len(left) > 1 else 'its'} "
        "FMU's parameters"
    )


def _check_units(comp: Component, system: System, problems: list[str]) -> None:
    for c in comp.connectors:
        if c.unit and c.unit not in system.units and f"unit:{c.unit}" not in system.refused:
            problems.append(f"connector '{comp.name}.{c.name}': unit '{c.unit}' is not defined in ssd:Units")


def _check_connectors(comp: Component, fmu: FmuInfo, problems: list[str]) -> set[str]:
    """Check the SSD's connectors against the FMU; returns the names of the ones found wrong."""
    wrong = set()
    for c in comp.connectors:
        label = f"connector '{comp.name}.{c.name}'"
        var = fmu.variables.get(c.name)
        if var is None:
            problems.append(f"{label}: the FMU '{fmu.path.name}' has no variable '{c.name}'")
            wrong.add(c.name)
            continue
        if c.kind and c.kind != var.causality:
            problems.append(f"{label}: kind '{c.kind}' in the SSD but causality '{var.causality}' in the FMU")
            wrong.add(c.name)
        elif c.type and c.type != var.type:
            problems.append(f"{label}: type {c.type} in the SSD but {var.type} in the FMU")
            wrong.add(c.name)
    return wrong


def check_system(
    system: System,
    fmus: dict[str, FmuInfo | None],
    problems: list[str],
    *,
    parameter_set: str | None = None,
    base_step: float | None = None,
    warnings: list[str] | None = None,
) -> str | None:
    """Run every static check of the module docstring.

    Parameters
    ----------
    system : System
    fmus : dict of str to FmuInfo or None
        Per component; None where the FMU could not be read (its
        FMU-dependent checks are skipped, the loader already reported why).
    problems : list of str
        Appended to.
    parameter_set : str, optional
        Variant to check against (default: the first one).
    base_step : float, optional
        If given, step size hints are checked against it.
    warnings : list of str, optional
        Appended to with the warnings of the module docstring.

    Returns
    -------
    str or None
        The name of the selected parameter set.
    """
    selected = select_parameter_set(system, parameter_set, problems)
    comps = {c.name: c for c in system.components}

    by_source: dict[str, list[str]] = {}
    wrong: set[tuple[str, str]] = set()  # (component, connector) already reported
    for comp in system.components:
        _check_units(comp, system, problems)
        fmu = fmus.get(comp.name)
        if fmu is not None:
            wrong.update((comp.name, c) for c in _check_connectors(comp, fmu, problems))
            by_source.setdefault(str(fmu.path), []).append(comp.name)
        else:  # the loader reported why; nothing about its connectors can be checked
            wrong.update((comp.name, c.name) for c in comp.connectors)
        if base_step is not None and comp.step_size_hint is not None:
            if step_ratio(comp.step_size_hint, base_step) is None:
                problems.append(
                    f"component '{comp.name}': step size hint {comp.step_size_hint:g} s is not an integer "
                    f"multiple of the base step {base_step:g} s"
                )
    for names in by_source.values():
        first = fmus[names[0]]
        if len(names) > 1 and first is not None and first.only_one_per_process:
            problems.append(
                f"component '{names[1]}': FMU '{first.path.name}' can be instantiated only once per process "
                f"but is used by {', '.join(names)}"
            )

    for ps in system.parameter_sets.values():
        for comp_name in ps.values:
            if comp_name not in comps:
                problems.append(f"parameter set '{ps.name}': component '{comp_name}' does not exist")
    _check_parameters(system, fmus, problems)

    connected_by: dict[tuple[str, str], str] = {}
    for conn in system.connections:
        label = f"connection '{conn.label}'"
        ends: list[Connector | None] = []  # the SSD connectors, None if unknown or already reported wrong
        for elem, cname in ((conn.start_element, conn.start_connector), (conn.end_element, conn.end_connector)):
            owner = comps.get(elem)
            if owner is None:
                if f"element:{elem}" not in system.refused:
                    problems.append(f"{label}: unknown component '{elem}'")
                ends.append(None)
                continue
            connector = owner.connector(cname)
            if connector is None:
                problems.append(f"{label}: component '{elem}' has no connector '{cname}' in the SSD")
                ends.append(None)
                continue
            ends.append(None if (elem, cname) in wrong else connector)
        start, end = ends
        if start is not None and start.kind and start.kind not in SOURCE_KINDS:
            problems.append(
                f"{label}: starts at '{conn.start_element}.{start.name}', which is {_a(start.kind)}; "
                "a connection must start at an output, parameter or calculatedParameter"
            )
        if end is not None and end.kind and end.kind != "input":
            problems.append(
                f"{label}: ends at '{conn.end_element}.{end.name}', which is {_a(end.kind)}; "
                "a connection must end at an input"
            )
        end_comp = comps.get(conn.end_element)
        if end_comp is not None and end_comp.connector(conn.end_connector) is not None:
            key = (conn.end_element, conn.end_connector)
            if key in connected_by:
                problems.append(
                    f"connector '{conn.end_element}.{conn.end_connector}': input connected twice "
                    f"(by '{connected_by[key]}' and '{conn.label}')"
                )
            else:
                connected_by[key] = conn.label
        if conn.transformation:
            problems.append(f"{label}: ssc:{conn.transformation} is not supported")
        if start is None or end is None:
            continue
        ts = _effective_type(start, fmus.get(conn.start_element))
        te = _effective_type(end, fmus.get(conn.end_element))
        if ts and te and ts != te:
            problems.append(f"{label}: type mismatch, {ts} -> {te}")
        elif (conn.factor != 1.0 or conn.offset != 0.0) and (ts or te) not in (None, "Real"):
            problems.append(f"{label}: a LinearTransformation is only allowed on Real connections, not {ts or te}")
        if (start.unit or end.unit) and ts == te == "Real":
            unit_conversion(system, conn, start, end, problems)

    if warnings is not None:
        for comp in system.components:
            for c in comp.connectors:
                if c.kind == "input" and (comp.name, c.name) not in connected_by and (comp.name, c.name) not in wrong:
                    warnings.append(
                        f"connector '{comp.name}.{c.name}': input declared in the SSD but not connected; "
                        "it keeps the FMU's start value"
                    )
        for warning in (_coverage_warning(system, fmus, selected), _merge_warning(system)):
            if warning:
                warnings.append(warning)
    return selected


def _merge_warning(system: System) -> str | None:
    """The warning for components bound to several parameter sets, which other importers read differently."""
    mixed = [c.name for c in system.components if len({b.set_name for b in c.parameter_bindings}) > 1]
    if not mixed:
        return None
    names = ", ".join(f"'{n}'" for n in mixed)
    return (
        f"component{'s' if len(mixed) > 1 else ''} {names}: ParameterBindings of different parameter sets; an SSP 1.0 "
        "importer merges all bindings of a component (the last values win) and libcosim applies the first, so "
        "other tools do not run the set selected here (portable: one binding per component, the other sets listed "
        "in an 'auvcosim.variants' annotation)"
    )


def _a(kind: str) -> str:
    """``kind`` with its indefinite article ("an input", "a parameter")."""
    return f"{'an' if kind[:1] in 'aeiou' else 'a'} {kind}"


def _effective_type(connector: Connector, fmu: FmuInfo | None) -> str | None:
    if connector.type:
        return connector.type
    if fmu is not None and connector.name in fmu.variables:
        return fmu.variables[connector.name].type
    return None
