"""The Section 5 heading system: plant, '+' actuator and yaw controller (paper notes §5).

The setpoint is the controller's internal square wave (``setpoint_source = 1``: +-28.7 deg,
period 100 s, high first), so the system needs no extra source component. Connections::

    plant.psi  -> controller.angle        plant.w   -> controller.rate
    plant.beta -> controller.regressor    controller.u -> actuator.delta_r_cmd
    actuator.delta_r -> plant.delta_r     actuator.delta_r -> controller.delta
    actuator.du_r    -> controller.du

Variants (parameter sets): see :func:`auvcosim.models.params.variants`. The canonical one,
``C-asmc-do-aw-robust-bl`` (ASMC + observer + anti-windup, robust mode, boundary layer, reading C;
the default of ``auvcosim run``), is the one ParameterBinding of each component, so every SSP 1.0
importer runs it; the others are listed per component for our master (:mod:`.sspwriter`).
"""

from ..fmi.spec import UNITS
from ..models import params as P
from .sspwriter import ComponentSpec, ConnectionSpec, Connector, SystemSpec

DEFAULT_VARIANT = "C-asmc-do-aw-robust-bl"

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


def heading_system(variants=None, stop_time=P.HORIZON, step=P.SAMPLE_PERIOD):
    """SystemSpec of the heading system with the given variants (default: all of params.variants())."""
    chosen = P.variants() if variants is None else [v for v in P.variants() if v[0] in variants]
    if variants is not None and len(chosen) != len(set(variants)):
        known = ", ".join(v[0] for v in P.variants())
        raise ValueError(f"unknown variant in {sorted(variants)}; known: {known}")
    sets = {name: variant_parameters(reading, law, mode, sw) for name, reading, law, mode, sw in chosen}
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
