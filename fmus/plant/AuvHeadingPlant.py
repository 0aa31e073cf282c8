"""FMU class of the reduced heading plant (pure model: auvcosim.models.heading).

build_fmus.py copies this script into the FMU under a module name unique to the build, bundles
the model code next to it as the package ``auvcosim_<hash>`` and points the imports below at it,
so FMUs of different builds never share code (see src/auvcosim/build.py).
"""

from auvcosim.fmi import base as _base
from auvcosim.fmi import spec as _spec
from auvcosim.models import heading as _heading
from auvcosim.models import params as _params

Var = _spec.Var
# Start values: the canonical Section 5 case (paper notes §5), reading C (paper notes §4)
_D = _params.fmu_defaults()["plant"]


class AuvHeadingPlant(_base.ModelSlave):
    """Reduced AUV heading model, eqs. (4)-(5) and the sideslip row (paper notes §1), fixed-step RK4."""

    description = (
        "Reduced AUV heading plant: psi_dot = w, w_dot = c1 w + c2 beta + c3 delta_r + D, "
        "beta_dot = c4 w + c5 beta + c6 delta_r (eqs. 4-5); fixed-step RK4"
    )
    VARIABLES = (
        Var("delta_r", "input", "Realised equivalent rudder deflection delta_r", "rad"),
        Var("D", "input", "Lumped term D = f + d of eq. (5), added to d(t) when disturbance is on", "rad/s2"),
        Var("c1", "parameter", "Yaw damping coefficient c1, eq. (5) (Section 5: -4.695)", "1/s", _D["c1"]),
        Var("c2", "parameter", "Sideslip coupling c2, eq. (5) (Section 5: 10.735)", "1/s2", _D["c2"]),
        Var(
            "c3",
            "parameter",
            "Control gain c3 > 0 per rad of rudder, eq. (5) (reading C: 1.8207*180/pi; Assumption 2: "
            "0 is refused, an open bound FMI cannot declare)",
            "1/s2",
            _D["c3"],
            exclusive_min=0.0,
        ),
        Var("c4", "parameter", "Sideslip row coefficient c4 (Section 5: 0.2623)", "1", _D["c4"]),
        Var("c5", "parameter", "Sideslip row coefficient c5 (Section 5: -1.274)", "1/s", _D["c5"]),
        Var(
            "c6",
            "parameter",
            "Sideslip row rudder coefficient c6 per rad (reading C: -0.102*180/pi)",
            "1/s",
            _D["c6"],
        ),
        Var(
            "disturbance",
            "parameter",
            "Add the Section 5 disturbance d(t) to D (default: on, Section 5)",
            "1",
            _D["disturbance"],
            type="Boolean",
        ),
        Var(
            "disturbance_scale",
            "parameter",
            "Multiplier of d(t): 1 in reading C, pi/180 in reading U1",
            "1",
            _D["disturbance_scale"],
        ),
        Var("psi0", "parameter", "Initial heading psi(t0) (Section 5: 10 deg)", "rad", _D["psi0"]),
        Var("w0", "parameter", "Initial yaw rate w(t0) (Section 5: 3 deg/s)", "rad/s", _D["w0"]),
        Var("beta0", "parameter", "Initial sideslip beta(t0) (Section 5: 0)", "rad", _D["beta0"]),
        Var(
            "n_substeps",
            "parameter",
            "RK4 sub-steps per communication step",
            "1",
            _D["n_substeps"],
            type="Integer",
            min=1,
            max=100000,
        ),
        Var("psi", "output", "Heading (yaw) angle psi", "rad", 0.0, init_depends=("psi0",)),
        Var("w", "output", "Yaw rate w = omega_y", "rad/s", 0.0, init_depends=("w0",)),
        Var("beta", "output", "Sideslip angle beta", "rad", 0.0, init_depends=("beta0",)),
        Var(
            "d",
            "output",
            "Section 5 disturbance d(t) at the current time (0 when off)",
            "rad/s2",
            0.0,
            init_depends=("disturbance", "disturbance_scale"),
        ),
    )

    OUTPUT_GROUPS = (("psi", "w", "beta"), ("d",))
    MODEL_STATE = _heading.HeadingPlant.STATE_SCHEMA

    def make_model(self, v, t0):
        p = _heading.HeadingParams(
            c1=v["c1"],
            c2=v["c2"],
            c3=v["c3"],
            c4=v["c4"],
            c5=v["c5"],
            c6=v["c6"],
            disturbance=bool(v["disturbance"]),
            disturbance_scale=v["disturbance_scale"],
        )
        return _heading.HeadingPlant(p, psi0=v["psi0"], w0=v["w0"], beta0=v["beta0"], substeps=v["n_substeps"], t0=t0)

    def output_functions(self, model):
        return (lambda inputs: model.x, lambda inputs: (model.disturbance_now(),))

    def stepper(self, model):
        advance = model.advance
        return lambda t, h, inputs: advance(t, h, inputs[0], inputs[1])
