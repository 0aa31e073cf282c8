"""Section 5 parameter sets in reading C (default) and reading U1 (paper notes §4).

All values are SI (rad, rad/s, s). ``section5(...)`` returns, per component, the FMU parameter
names and values; ``SOURCES`` says where each value comes from.

Reading C: states in rad, c3 and c6 per degree of rudder, so in SI c3 = 1.8207*180/pi and
c6 = -0.102*180/pi; d(t) in rad/s^2 as printed; all gains as printed.

Reading U1: everything printed in degrees. In SI: c3 = 1.8207 and c6 = -0.102 per rad, d(t) times
pi/180, every gain of a law quadratic in angle (k1, k01, k2, k02, k05 and the implicit gain k08 of
c3_hat_dot) times (180/pi)^2, and k, phi, iota, rho(0), D_hat(0) times pi/180; the rest unchanged.
"""

import math

from .actuator import ALLOC_CLIP, LAYOUT_PLUS
from .controller import (
    LAW_ASMC,
    LAW_ASMC_DO,
    LAW_ASMC_DO_AW,
    LAW_PID,
    MODE_LITERAL,
    MODE_ROBUST,
    SETPOINT_SQUARE,
    SWITCH_BOUNDARY,
    SWITCH_SGN,
    ControllerParams,
)

DEG = math.pi / 180.0
RAD2 = (180.0 / math.pi) ** 2  # (deg/rad)^2 = 3282.8

READINGS = ("C", "U1")

# Canonical scenario (paper notes §5): initial state, square wave, horizon.
PSI0 = 10.0 * DEG  # rad, Section 5 initial heading
W0 = 3.0 * DEG  # rad/s, Section 5 initial yaw rate
SQUARE_AMPLITUDE = 0.5009  # rad (28.7 deg), Section 5 / paper notes §5
SQUARE_PERIOD = 100.0  # s, paper notes §5 (the paper gives none)
HORIZON = 200.0  # s, paper notes §5
SAMPLE_PERIOD = 1e-3  # s, paper notes §5 controller period

# The law of the heading system's default parameter set C-asmc-do-aw-robust-bl (src/auvcosim/systems/
# heading.py): reading C, ASMC + observer + anti-windup, robust mode, boundary layer.
DEFAULT_VARIANT = ("C", LAW_ASMC_DO_AW, MODE_ROBUST, SWITCH_BOUNDARY)


def plant_params(reading="C"):
    """Heading-plant FMU parameters for a reading."""
    _check_reading(reading)
    c3, c6 = (1.8207 / DEG, -0.102 / DEG) if reading == "C" else (1.8207, -0.102)
    return {
        "c1": -4.695,
        "c2": 10.735,
        "c3": c3,
        "c4": 0.2623,
        "c5": -1.274,
        "c6": c6,
        "disturbance": True,
        "disturbance_scale": 1.0 if reading == "C" else DEG,
        "psi0": PSI0,
        "w0": W0,
        "beta0": 0.0,
        "n_substeps": 1,  # RK4 over the 1 ms communication step (paper notes §5)
    }


def actuator_params(reading="C"):
    """Actuator FMU parameters: Section 5 dead-zone and saturation, '+' layout (same in both readings)."""
    _check_reading(reading)
    return {
        "layout": LAYOUT_PLUS,
        "allocation": ALLOC_CLIP,
        "m_l": 0.3,
        "m_r": 0.12,
        "b_l": 1.3 * DEG,
        "b_r": 1.0 * DEG,
        "delta_max": 12.0 * DEG,
        "tau_servo": 0.0,
        "rate_max": 0.0,
    }


def controller_params(reading="C", law=LAW_ASMC_DO_AW, mode=MODE_LITERAL, switching=SWITCH_SGN):
    """Controller FMU parameters for a reading and a law/mode/switching choice."""
    _check_reading(reading)
    base = ControllerParams()
    p = {f: getattr(base, f) for f in ControllerParams.__dataclass_fields__}
    p.update(law=law, mode=mode, switching=switching, sample_period=SAMPLE_PERIOD)
    if reading == "U1":
        for name in ("k1", "k01", "k2", "k02", "k05", "k08"):
            p[name] = p[name] * RAD2
        for name in ("k", "phi", "iota", "rho_0", "D_hat_0", "rho_max"):
            p[name] = p[name] * DEG
        p["c3bar"] = 2.0 * 1.8207
        p["b_max"] = p["b_max"] / DEG  # b = 1/c3 is 180/pi times larger in U1
    return p


def section5(reading="C", law=LAW_ASMC_DO_AW, mode=MODE_LITERAL, switching=SWITCH_SGN):
    """All three components' parameters for one Section 5 variant."""
    return {
        "plant": plant_params(reading),
        "actuator": actuator_params(reading),
        "controller": controller_params(reading, law, mode, switching),
    }


def fmu_defaults():
    """Start values of the three heading FMUs: the canonical Section 5 case (paper notes §5).

    The plant with the Section 5 initial state and disturbance on, the actuator with the Section 5
    dead-zone and stop, the controller with the law of the heading system's default parameter
    set (:data:`DEFAULT_VARIANT`) and its internal square-wave setpoint on. So an importer that
    ignores SSP parameter sets (fmpy's ``simulate_ssp``, ``fmucontainer``) runs the canonical
    scenario, and one FMU loaded with its defaults does what it does there.
    """
    prm = section5(*DEFAULT_VARIANT)
    prm["controller"].update(
        setpoint_source=SETPOINT_SQUARE, square_amplitude=SQUARE_AMPLITUDE, square_period=SQUARE_PERIOD
    )
    return prm


LAW_KEYS = {LAW_PID: "pid", LAW_ASMC: "asmc", LAW_ASMC_DO: "asmc-do", LAW_ASMC_DO_AW: "asmc-do-aw"}
MODE_KEYS = {MODE_LITERAL: "literal", MODE_ROBUST: "robust"}
SWITCH_KEYS = {SWITCH_SGN: "sgn", SWITCH_BOUNDARY: "bl"}


def variant_name(reading, law, mode=MODE_LITERAL, switching=SWITCH_SGN):
    """e.g. ``C-asmc-do-aw-robust-bl``; PID has no mode or switching: ``C-pid``."""
    if law == LAW_PID:
        return f"{reading}-pid"
    return f"{reading}-{LAW_KEYS[law]}-{MODE_KEYS[mode]}-{SWITCH_KEYS[switching]}"


def variants(readings=READINGS):
    """All Section 5 variants: (name, reading, law, mode, switching).

    Reading C: PID and every law x mode x switching. Reading U1: PID and the main variants
    (every law, literal and robust, with the boundary layer).
    """
    out = []
    for reading in readings:
        out.append((variant_name(reading, LAW_PID), reading, LAW_PID, MODE_LITERAL, SWITCH_SGN))
        for law in (LAW_ASMC, LAW_ASMC_DO, LAW_ASMC_DO_AW):
            for mode in (MODE_LITERAL, MODE_ROBUST):
                switchings = (SWITCH_SGN, SWITCH_BOUNDARY) if reading == "C" else (SWITCH_BOUNDARY,)
                for sw in switchings:
                    out.append((variant_name(reading, law, mode, sw), reading, law, mode, sw))
    return out


SOURCES = {
    "c1, c2, c4, c5": "Section 5, as printed (1/s, 1/s^2, 1, 1/s)",
    "c3, c6": "Section 5 printed per degree of rudder; reading C multiplies by 180/pi (paper notes §4)",
    "d(t)": "Section 5; rad/s^2 in reading C, times pi/180 in U1",
    "psi0, w0": "Section 5: 10 deg, 3 deg/s",
    "m_l, m_r, b_l, b_r": "Section 5: 0.3, 0.12, 1.3 deg, 1 deg; dead-zone (20)-(22) corrected (paper notes §3)",
    "delta_max": "Section 5, saturation (35): 12 deg",
    "tau, k, kstar, lam, k1..k3, k01..k07": "Section 5",
    "initial estimates": "Section 5: h=[-1,2], rho=0.5, b=0, g=0, mu=0, w_hat=0, D_hat=0.6, c3_hat=0",
    "kp, ki, kd": "Section 5 PID: 4, 0.01, 9",
    "wn_ref, square wave, horizon, T": "paper notes §5 canonical scenario (the paper gives none)",
    "phi": "paper notes §2: about 0.5 rad/s",
    "c3bar": "Assumption 2; value chosen 2*c3 (paper notes §2)",
    "iota": "not in the paper; assumed 1e-4 rad/s (reading C)",
    "k08": "implicit 1 of c3_hat_dot in (39)",
    "b_min, b_max, c3_min, rho_max, sigma_rho": "robust mode only; assumed (controller.py)",
}


def _check_reading(reading):
    if reading not in READINGS:
        raise ValueError(f"reading = {reading!r} is not allowed: allowed values are {', '.join(READINGS)}")
