"""FMU class of the rudder actuator (pure model: auvcosim.models.actuator).

The build points the ``auvcosim`` imports below at the FMU's bundled copy (src/auvcosim/build.py).
"""

from auvcosim.fmi import base as _base
from auvcosim.fmi import spec as _spec
from auvcosim.models import actuator as _act
from auvcosim.models import params as _params

Var = _spec.Var
# Start values: the Section 5 actuator (paper notes §3 and §5), '+' layout, per-fin clipping
_D = _params.fmu_defaults()["actuator"]
_CMD = ("delta_r_cmd", "delta_e_cmd", "delta_d_cmd")
_STOP = {"min": -1.5707963267948966, "max": 1.5707963267948966}  # rad, the largest allowed delta_max
# at initialization every output is the static map of the commands (the servo states start at its
# target, so tau_servo and rate_max do not matter there): mixing, dead-zone, saturation, allocation
_INIT = _CMD + ("layout", "allocation", "m_l", "m_r", "b_l", "b_r", "delta_max")


class RudderActuator(_base.ModelSlave):
    """Fin servos: mixing ('+' or 'x'), dead-zone (20)-(22), saturation (35), allocation, servo lag."""

    description = (
        "Rudder actuator: X or + fin mixing, per-fin non-symmetric dead-zone (eqs. 20-22, "
        "corrected) and saturation (35), clip or direction-keeping allocation, optional "
        "servo lag and rate limit"
    )
    VARIABLES = (
        Var("delta_r_cmd", "input", "Commanded equivalent yaw deflection delta_r", "rad"),
        Var("delta_e_cmd", "input", "Commanded equivalent pitch deflection delta_e", "rad"),
        Var("delta_d_cmd", "input", "Commanded equivalent roll (differential) deflection delta_d", "rad"),
        Var(
            "layout",
            "parameter",
            "Fin layout: 0 = '+' (rudder pair, elevator pair), 1 = 'x' (four fins)",
            "1",
            _D["layout"],
            type="Integer",
            min=0,
            max=1,
        ),
        Var(
            "allocation",
            "parameter",
            "Allocation: 0 = per-fin clipping, 1 = common scale factor (keeps the command direction)",
            "1",
            _D["allocation"],
            type="Integer",
            min=0,
            max=1,
        ),
        Var(
            "m_l",
            "parameter",
            "Dead-zone slope left of the dead band m_l > 0 (Section 5: 0.3; 0 is refused, an open bound)",
            "1",
            _D["m_l"],
            exclusive_min=0.0,
        ),
        Var(
            "m_r",
            "parameter",
            "Dead-zone slope right of the dead band m_r > 0 (Section 5: 0.12; 0 is refused, an open bound)",
            "1",
            _D["m_r"],
            exclusive_min=0.0,
        ),
        Var(
            "b_l",
            "parameter",
            "Dead-zone width left, 0 <= b_l <= 90 deg (Section 5: 1.3 deg)",
            "rad",
            _D["b_l"],
            min=0.0,
            max=1.5707963267948966,
        ),
        Var(
            "b_r",
            "parameter",
            "Dead-zone width right, 0 <= b_r <= 90 deg (Section 5: 1 deg)",
            "rad",
            _D["b_r"],
            min=0.0,
            max=1.5707963267948966,
        ),
        Var(
            "delta_max",
            "parameter",
            "Fin saturation limit, 0 < delta_max <= 90 deg, eq. (35) (Section 5: 12 deg; 0 is refused, an open bound)",
            "rad",
            _D["delta_max"],
            exclusive_min=0.0,
            max=1.5707963267948966,
        ),
        Var(
            "tau_servo", "parameter", "Servo first-order lag time constant >= 0, 0 = off", "s", _D["tau_servo"], min=0.0
        ),
        Var("rate_max", "parameter", "Fin rate limit >= 0, 0 = off", "rad/s", _D["rate_max"], min=0.0),
    ) + tuple(
        # fins and realised deflections never pass the stop delta_max <= pi/2; the deficits are unbounded
        Var(n, "output", d, "rad", 0.0, depends=_CMD, init_depends=_INIT, **({} if n.startswith("du") else _STOP))
        for n, d in (
            ("fin1", "Fin 1 deflection (see the fin table in the documentation)"),
            ("fin2", "Fin 2 deflection"),
            ("fin3", "Fin 3 deflection"),
            ("fin4", "Fin 4 deflection"),
            ("delta_r", "Realised equivalent yaw deflection M+ delta"),
            ("delta_e", "Realised equivalent pitch deflection"),
            ("delta_d", "Realised equivalent roll deflection"),
            ("du_r", "Saturation deficit of the yaw channel, M+ (delta - DZ(M u)) (anti-windup)"),
            ("du_e", "Saturation deficit of the pitch channel"),
            ("du_d", "Saturation deficit of the roll channel"),
        )
    )

    MODEL_STATE = _act.Actuator.STATE_SCHEMA

    def make_model(self, v, t0):
        p = _act.ActuatorParams(**{n: v[n] for n in _act.ActuatorParams.__dataclass_fields__})
        model = _act.Actuator(p)
        model.initialize(v["delta_r_cmd"], v["delta_e_cmd"], v["delta_d_cmd"])
        return model

    def output_functions(self, model):
        values = model.output_values
        return (lambda inputs: values(inputs[0], inputs[1], inputs[2]),)

    def stepper(self, model):
        advance = model.advance
        return lambda t, h, inputs: advance(t, h, inputs[0], inputs[1], inputs[2])
