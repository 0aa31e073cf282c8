"""FMU class of the 6-DOF AUV plant (pure model: auvcosim.models.sixdof, class SixDofPlant).

The build points the ``auvcosim`` imports below at the FMU's bundled copy (src/auvcosim/build.py). This script lives in
its own folder because build_fmu documents each FMU with the readme.md next to its script.
"""

from auvcosim.fmi import base as _base
from auvcosim.fmi import spec as _spec
from auvcosim.models import sixdof as _six
from auvcosim.models import sixdof_params as _prm

Var = _spec.Var
_P = _prm.SixDofParams()
_X0 = _six.SixDofPlant.section6_state(_P)

# SIXDOF_UNITS name -> unit of the FMU unit table (fmi/spec.py UNITS).
_UNIT = {
    "kg/m^3": "kg/m3",
    "m": "m",
    "kg": "kg",
    "kg m^2": "kg.m2",
    "N": "N",
    "1": "1",
    "m/s^2": "m/s2",
    "kg m": "kg.m",
    "N m": "N.m",
    "1/rad": "1/rad",
}

# field -> (meaning, short source; SIXDOF_SOURCES and docs/sixdof-parameters.md give the full basis)
_MEANING = {
    "rho": ("Water density", "assumed: sea water"),
    "g": ("Gravitational acceleration", "standard gravity"),
    "L": ("Vehicle length, reference length of eq. (3)", "Section 6: 2015 mm"),
    "D": ("Hull diameter; reference area S = pi*D^2/4", "Section 6: 200 mm"),
    "m": ("Vehicle mass", "derived from c4 of Section 5; paper notes §6: about 51 kg"),
    "J_x": ("Rigid-body roll moment of inertia", "Table 1"),
    "J_y": ("Rigid-body yaw moment of inertia", "Table 1"),
    "J_z": ("Rigid-body pitch moment of inertia", "Table 1"),
    "x_c": ("CG x position relative to the CB (body frame)", "paper notes §6: assumed 0"),
    "y_c": ("CG y position relative to the CB (negative: CG below CB)", "paper notes §6: assumed -1.5 cm"),
    "z_c": ("CG z position relative to the CB", "paper notes §6: assumed 0"),
    "delta_G": ("Net weight DeltaG = G - B (positive: heavy)", "Table 1"),
    "lambda11": ("Added mass, surge", "paper notes §6: Lamb k1"),
    "lambda22": ("Added mass, heave (body y)", "paper notes §6: Lamb k2"),
    "lambda33": ("Added mass, sway (body z)", "= lambda22"),
    "lambda44": ("Added inertia, roll", "paper notes §6: about 0"),
    "lambda55": ("Added inertia, yaw", "paper notes §6: Lamb k'"),
    "lambda66": ("Added inertia, pitch", "= lambda55"),
    "lambda26": ("Added-mass coupling heave-pitch", "assumed 0"),
    "lambda35": ("Added-mass coupling sway-yaw", "assumed 0"),
    "thrust_default": ("Nominal thrust; the FMU takes the thrust from input T (start 540 N)", "Table 1"),
    "M_xp": ("Propeller reaction torque DeltaM_xp about x", "assumed 0"),
    "C_xs": ("Signed axial-force coefficient, drag = +q*S*C_xs*v_x/v", "Table 1, printed C_XS^alpha"),
    "C_y_alpha": ("Normal-force coefficient per angle of attack", "Table 1"),
    "C_y_delta_e": ("Normal-force coefficient per elevator deflection", "Table 1"),
    "C_y_omega_z": ("Normal-force coefficient per pitch rate omega_z*L/v", "Table 1"),
    "C_z_beta": ("Side-force coefficient per sideslip", "Table 1"),
    "C_z_delta_r": ("Side-force coefficient per rudder deflection", "Table 1"),
    "C_z_omega_y": ("Side-force coefficient per yaw rate omega_y*L/v", "Table 1"),
    "m_x_beta": ("Roll-moment coefficient per sideslip", "Table 1"),
    "m_x_delta_r": ("Roll-moment coefficient per rudder deflection", "assumed 0: X-fin symmetry"),
    "m_x_delta_d": ("Roll-moment coefficient per differential deflection", "Table 1"),
    "m_x_omega_x": ("Roll-damping coefficient per omega_x*L/v", "Table 1"),
    "m_x_omega_y": ("Roll-moment coefficient per omega_y*L/v", "Table 1"),
    "m_y_beta": ("Yaw-moment coefficient per sideslip", "corrected from -0.01: = m_z^alpha"),
    "m_y_delta_r": ("Yaw-moment coefficient per rudder deflection", "derived from c3 of Section 5"),
    "m_y_omega_x": ("Yaw-moment coefficient per omega_x*L/v", "assumed 0"),
    "m_y_omega_y": ("Yaw-damping coefficient per omega_y*L/v", "derived from c1 of Section 5"),
    "m_z_alpha": ("Pitch-moment coefficient per angle of attack", "Table 1"),
    "m_z_delta_e": ("Pitch-moment coefficient per elevator deflection", "assumed: rudder lever arm"),
    "m_z_omega_z": ("Pitch-damping coefficient per omega_z*L/v", "assumed: = m_y^omega_y"),
}

# the bounds of validate_params() (sixdof_params.py): > 0 (open: stated, checked, not declarable) and >= 0
_POSITIVE = ("rho", "g", "L", "D", "m", "J_x", "J_y", "J_z")
_NON_NEGATIVE = ("lambda11", "lambda22", "lambda33", "lambda44", "lambda55", "lambda66")
_HALF_PI = 1.5707963267948966  # rad


def _param_var(name):
    unit = _prm.SIXDOF_UNITS[name]
    meaning, source = _MEANING[name]
    fmu_unit = _UNIT[unit]
    if name in _POSITIVE:
        return Var(
            name, "parameter", f"{meaning} > 0 [{unit}] ({source})", fmu_unit, getattr(_P, name), exclusive_min=0.0
        )
    bound = {"min": 0.0} if name in _NON_NEGATIVE else {}
    desc = f"{meaning}{' >= 0' if bound else ''} [{unit}] ({source})"
    return Var(name, "parameter", desc, fmu_unit, getattr(_P, name), **bound)


# initial-state parameter -> (unit, description); defaults: Section 6 experiment
_INIT = {
    "x0": ("m", "Initial inertial X position"),
    "y0": ("m", "Initial height Y (depth = -Y; Section 6: depth 30 m)"),
    "z0": ("m", "Initial inertial Z position"),
    "psi0": ("rad", "Initial yaw psi (Section 6: 2.4 deg)"),
    "theta0": ("rad", "Initial pitch theta, -90 deg < theta0 < 90 deg (Section 6: 0; open bounds, not declarable)"),
    "phi0": ("rad", "Initial roll phi (Section 6: -2.2 deg)"),
    "vx0": ("m/s", "Initial body surge velocity (default: thrust-drag balance speed at 540 N)"),
    "vy0": ("m/s", "Initial body velocity along y (up)"),
    "vz0": ("m/s", "Initial body velocity along z (starboard)"),
    "wx0": ("rad/s", "Initial roll rate omega_x"),
    "wy0": ("rad/s", "Initial yaw rate omega_y"),
    "wz0": ("rad/s", "Initial pitch rate omega_z"),
}
_INIT_NAMES = tuple(n + "0" for n in _six.STATE_NAMES)
_INIT_BOUNDS = {"theta0": {"exclusive_min": -_HALF_PI, "exclusive_max": _HALF_PI}}

# output -> (unit, description, initial-state parameters its initial value depends on)
_OUTS = {
    "x": ("m", "Inertial X position", ("x0",)),
    "y": ("m", "Height Y (up; depth = -y)", ("y0",)),
    "z": ("m", "Inertial Z position", ("z0",)),
    "depth": ("m", "Depth = -y", ("y0",)),
    "psi": ("rad", "Yaw psi (positive turning left)", ("psi0",)),
    "theta": ("rad", "Pitch theta (positive bow up)", ("theta0",)),
    "phi": ("rad", "Roll phi (right-handed about x: positive starboard down)", ("phi0",)),
    "wx": ("rad/s", "Body roll rate omega_x", ("wx0",)),
    "wy": ("rad/s", "Body yaw rate omega_y", ("wy0",)),
    "wz": ("rad/s", "Body pitch rate omega_z", ("wz0",)),
    "vx": ("m/s", "Body surge velocity v_x", ("vx0",)),
    "vy": ("m/s", "Body velocity v_y (up)", ("vy0",)),
    "vz": ("m/s", "Body velocity v_z (starboard)", ("vz0",)),
    "v": ("m/s", "Speed sqrt(v_x^2 + v_y^2 + v_z^2)", ("vx0", "vy0", "vz0")),
    "alpha": ("rad", "Angle of attack -atan2(v_y, abs(v_x))", ("vx0", "vy0")),
    "beta": ("rad", "Sideslip atan2(v_z, sqrt(v_x^2 + v_y^2))", ("vx0", "vy0", "vz0")),
    "y_dot": (
        "m/s",
        "Vertical speed dY/dt of the kinematics (1), from the state",
        ("theta0", "phi0", "vx0", "vy0", "vz0"),
    ),
    "surfaced": (
        "1",
        "1 while depth <= 0 (the model has no free surface: outside its validity), else 0",
        ("y0",),
    ),
}

# bounds the outputs keep by construction: v >= 0, alpha = -atan2(v_y, abs(v_x)) and
# beta = atan2(v_z, sqrt(v_x^2 + v_y^2)) within [-90 deg, 90 deg]
_OUT_BOUNDS = {
    "v": {"min": 0.0},
    "alpha": {"min": -_HALF_PI, "max": _HALF_PI},
    "beta": {"min": -_HALF_PI, "max": _HALF_PI},
    "surfaced": {"min": 0.0, "max": 1.0},
}


class Auv6DofPlant(_base.ModelSlave):
    """6-DOF AUV plant, kinematics (1)-(2) and simplified dynamics (3), fixed-step RK4."""

    description = (
        "6-DOF AUV plant of Section 2.1: kinematics (1)-(2), simplified coupled dynamics (3), "
        "Table 1 vehicle of Section 6 with documented assumptions; fixed-step RK4"
    )
    VARIABLES = (
        (
            Var("delta_r", "input", "Equivalent rudder (yaw) deflection delta_r; positive turns left", "rad"),
            Var("delta_e", "input", "Equivalent elevator (pitch) deflection delta_e; positive pitches bow up", "rad"),
            Var("delta_d", "input", "Equivalent differential (roll) deflection delta_d; positive rolls to port", "rad"),
            Var("T", "input", "Thrust T (Table 1: 540 N)", "N", _P.thrust_default),
        )
        + tuple(_param_var(f) for f in _prm.SixDofParams.__dataclass_fields__)
        + tuple(
            Var(n, "parameter", _INIT[n][1], _INIT[n][0], x, **_INIT_BOUNDS.get(n, {}))
            for n, x in zip(_INIT_NAMES, _X0)
        )
        + (
            Var(
                "n_substeps",
                "parameter",
                "RK4 sub-steps per communication step (keep h/n_substeps <= 10 ms)",
                "1",
                1,
                type="Integer",
                min=1,
                max=100000,
            ),
            Var(
                "on_surface",
                "parameter",
                "At depth <= 0 (the model has no free surface): 0 = flag (output surfaced = 1, one warning in "
                "the log, the run goes on; default), 1 = stop (the step is refused with fmi2Discard and a message)",
                "1",
                _six.SURFACE_FLAG,
                type="Integer",
                min=0,
                max=1,
            ),
        )
        + tuple(
            Var(n, "output", d, u, 0.0, init_depends=deps, **_OUT_BOUNDS.get(n, {}))
            for n, (u, d, deps) in _OUTS.items()
        )
    )

    MODEL_STATE = _six.SixDofPlant.STATE_SCHEMA

    def make_model(self, v, t0):
        p = _prm.SixDofParams(**{f: v[f] for f in _prm.SixDofParams.__dataclass_fields__})
        x0 = [v[n] for n in _INIT_NAMES]
        return _six.SixDofPlant(p, x0, substeps=v["n_substeps"], t0=t0, on_surface=v["on_surface"])

    def output_functions(self, model):
        values = model.output_values
        return (lambda inputs: values(),)

    def stepper(self, model):
        advance = model.advance

        def step(t, h, inputs):
            first = model.surfaced_at is None
            advance(t, h, inputs)
            if first and model.surfaced_at is not None:
                self.report(
                    f"the vehicle reached the free surface at t = {model.surfaced_at!r} s (depth "
                    f"{-model.x[_six.Y]!r} m); the 6-DOF model has no free surface, so what follows is "
                    "outside its validity (output surfaced = 1; on_surface = 1 stops the run instead)",
                    _base.Fmi2Status.warning,
                )

        return step
