"""The Section 5 heading system: plant, '+' actuator and yaw controller (paper notes §5).

The setpoint is the controller's internal square wave (``setpoint_source = 1``: +-28.7 deg,
period 100 s, high first), so the system needs no extra source component. Connections::

    plant.psi  -> controller.angle        plant.w   -> controller.rate
    plant.beta -> controller.regressor    controller.u -> actuator.delta_r_cmd
    actuator.delta_r -> plant.delta_r     actuator.delta_r -> controller.delta
    actuator.du_r    -> controller.du

Variants (parameter sets): see :func:`auvcosim.models.params.variants`, and the tuned variants of
:data:`TUNED` (a Section 5 set with the gains an optimize campaign found). The canonical one,
``C-asmc-do-aw-robust-bl`` (ASMC + observer + anti-windup, robust mode, boundary layer, reading C;
the default of ``auvcosim run``), is the one ParameterBinding of each component, so every SSP 1.0
importer runs it; the others are listed per component for our master (:mod:`.sspwriter`).
"""

from ..fmi.spec import UNITS
from ..models import params as P
from .sspwriter import ComponentSpec, ConnectionSpec, Connector, SystemSpec

DEFAULT_VARIANT = "C-asmc-do-aw-robust-bl"

# Tuned variants: name -> (the Section 5 set they start from, controller values over it, source).
# Each value is the best candidate of an optimize campaign over the heading-robustness box, shipped
# with its runs (docs/studies/<study>/tuned.toml; docs/robustness.md, "Baselines and their tuning").
TUNED = {
    "C-pid-tuned": (
        "C-pid",
        {"kp": 44.67092908095176, "ki": 18.209703902898642, "kd": 3.1639771525396942},  # 1, 1/s, s
        "campaigns/heading-tuning-pid.toml, docs/studies/heading-tuning-pid",
    ),
    "C-pid-dzi-tuned": (
        "C-pid",
        # the nominal dead-zone inverse on (paper notes §3, DZI); kp [1], ki [1/s], kd [s]
        {"dz_inverse": 1, "kp": 37.399525264136706, "ki": 19.079819579799327, "kd": 0.7528491968879512},
        "campaigns/heading-tuning-pid-dzi.toml, docs/studies/heading-tuning-pid-dzi",
    ),
    "C-asmc-do-aw-robust-bl-tuned": (
        "C-asmc-do-aw-robust-bl",
        {"lam": 9.816894294489437, "tau": 69.6352053223427, "k02": 6.960483487364741},  # 1/s, 1/s, s4/rad2
        "campaigns/heading-tuning-asmc.toml, docs/studies/heading-tuning-asmc",
    ),
    # Tuned as above with a rudder-activity limit: a run with the rudder's TV above 1 deg/s (chattering) counts as
    # lost (campaigns/heading-tuning-*-smooth.toml). The PID's tuning with the limit found C-pid-tuned's gains bit
    # for bit (the limit does not bind there), so it has no set of its own.
    "C-asmc-do-aw-robust-bl-smooth": (
        "C-asmc-do-aw-robust-bl",
        {"lam": 9.023133668642462, "tau": 22.577308502644296, "k02": 585.0900089226029},  # 1/s, 1/s, s4/rad2
        "campaigns/heading-tuning-asmc-smooth.toml, docs/studies/heading-tuning-asmc-smooth",
    ),
    "C-asmc-robust-bl-smooth": (
        "C-asmc-robust-bl",
        {"lam": 9.757511705234199, "tau": 22.39989216263569, "k02": 9.324308929752634},  # 1/s, 1/s, s4/rad2
        "campaigns/heading-tuning-asmc-bl-smooth.toml, docs/studies/heading-tuning-asmc-bl-smooth",
    ),
    "C-pid-dzi-smooth": (
        "C-pid",
        # the nominal dead-zone inverse on; kp [1], ki [1/s], kd [s]. No candidate kept every tuning run below the
        # limit: this best one chatters on 3 of the 16
        {"dz_inverse": 1, "kp": 39.931662409248474, "ki": 19.66217267562613, "kd": 0.9390435267413114},
        "campaigns/heading-tuning-pid-dzi-smooth.toml, docs/studies/heading-tuning-pid-dzi-smooth",
    ),
}

COMPONENTS = (
    ComponentSpec(
        "plant",
        "AuvHeadingPlant.fmu",
        [
            Connector("delta_r", "input", unit="rad"),
            Connector("psi", "output", unit="rad"),
            Connector("w", "output", unit="rad/s"),
            Connector("beta", "output", unit="rad"),
            Connector("d", "output", unit="rad/s2"),
        ],
    ),
    ComponentSpec(
        "actuator",
        "RudderActuator.fmu",
        [
            Connector("delta_r_cmd", "input", unit="rad"),
            Connector("delta_r", "output", unit="rad"),
            Connector("du_r", "output", unit="rad"),
        ],
    ),
    ComponentSpec(
        "controller",
        "AttitudeController.fmu",
        [
            Connector("angle", "input", unit="rad"),
            Connector("rate", "input", unit="rad/s"),
            Connector("regressor", "input", unit="rad"),
            Connector("delta", "input", unit="rad"),
            Connector("du", "input", unit="rad"),
            Connector("u", "output", unit="rad"),
        ],
    ),
)

CONNECTIONS = (
    ConnectionSpec("plant.psi", "controller.angle"),
    ConnectionSpec("plant.w", "controller.rate"),
    ConnectionSpec("plant.beta", "controller.regressor"),
    ConnectionSpec("controller.u", "actuator.delta_r_cmd"),
    ConnectionSpec("actuator.delta_r", "plant.delta_r"),
    ConnectionSpec("actuator.delta_r", "controller.delta"),
    ConnectionSpec("actuator.du_r", "controller.du"),
)


def variant_parameters(reading, law, mode, switching):
    """FMU parameters of one variant, with the internal square-wave setpoint switched on."""
    prm = P.section5(reading, law, mode, switching)
    prm["controller"]["setpoint_source"] = 1
    prm["controller"]["square_amplitude"] = P.SQUARE_AMPLITUDE
    prm["controller"]["square_period"] = P.SQUARE_PERIOD
    return prm


def parameter_sets():
    """{variant: {component: {parameter: value}}} of every heading variant: params.variants(), then TUNED."""
    sets = {name: variant_parameters(reading, law, mode, sw) for name, reading, law, mode, sw in P.variants()}
    for name, (base, controller, _source) in TUNED.items():
        prm = {c: dict(v) for c, v in sets[base].items()}
        prm["controller"].update(controller)
        sets[name] = prm
    return sets


def heading_system(variants=None, stop_time=P.HORIZON, step=P.SAMPLE_PERIOD):
    """SystemSpec of the heading system with the given variants (default: all of :func:`parameter_sets`)."""
    every = parameter_sets()
    if variants is not None and not set(variants) <= set(every):
        raise ValueError(f"unknown variant in {sorted(variants)}; known: {', '.join(every)}")
    sets = {n: v for n, v in every.items() if variants is None or n in variants}
    used = sorted({k.unit for c in COMPONENTS for k in c.connectors if k.unit})
    default = DEFAULT_VARIANT if DEFAULT_VARIANT in sets else None
    return SystemSpec(
        name="heading",
        components=list(COMPONENTS),
        connections=list(CONNECTIONS),
        parameter_sets=sets,
        units={u: UNITS[u][0] for u in used},
        start_time=0.0,
        stop_time=stop_time,
        base_step=step,
        description="Section 5 heading system: AUV heading plant, '+' rudder actuator, yaw controller",
        default_variant=default,
    )
