"""Monolithic reference: the heading system's pure models stepped in one process, without FMI.

The order of evaluation at each macro step t_k = t0 + k*h is the one our master's Gauss-Seidel
algorithm produces for the Section 5 system (plant -> controller -> actuator, then the inputs fed
back from later components, then every component steps from t_k to t_k + h):

1. plant outputs psi, w, beta at t_k (no feedthrough);
2. controller outputs at t_k from those measurements and its setpoint (a sample instant is
   computed from the inputs present at t_k);
3. actuator outputs from the controller's u (static servo: feedthrough);
4. the controller's realised-deflection and deficit inputs are set from the actuator;
5. plant, controller and actuator step over [t_k, t_k + h] with their inputs held.

Co-simulated trajectories in Gauss-Seidel mode agree with this to rounding error.
"""

import numpy as np

from .models.actuator import Actuator, ActuatorParams
from .models.controller import OUTPUT_NAMES, Controller, ControllerParams
from .models.heading import HeadingParams, HeadingPlant

PLANT_PARAMS = ("c1", "c2", "c3", "c4", "c5", "c6", "disturbance", "disturbance_scale")


def simulate_heading(params, stop_time=200.0, step=1e-3, start_time=0.0, substeps=None, setpoint=None, record_every=1):
    """Run the Section 5 heading loop monolithically.

    Parameters
    ----------
    params : dict
        ``{"plant": {...}, "actuator": {...}, "controller": {...}}`` as given by
        :func:`auvcosim.models.params.section5` (FMU parameter names).
    stop_time, step, start_time : float
        Horizon (s), macro step (s), start (s). The number of steps is round((stop-start)/step).
    substeps : int or None
        RK4 sub-steps of the plant per step; None: the plant's ``n_substeps`` in ``params`` (or 1).
    setpoint : callable or None
        ``r(t)`` in rad for the controller's setpoint input (ignored with the internal square wave).
    record_every : int
        Record one row every this many steps (plus the row at the start time).

    Returns
    -------
    numpy structured array with columns time, plant.psi, plant.w, plant.beta, actuator.delta_r,
    actuator.du_r and controller.<output> for every controller output.
    """
    pp = dict(params["plant"])
    plant = HeadingPlant(
        HeadingParams(**{k: pp[k] for k in PLANT_PARAMS if k in pp}),
        psi0=pp.get("psi0", 0.0),
        w0=pp.get("w0", 0.0),
        beta0=pp.get("beta0", 0.0),
        substeps=pp.get("n_substeps", 1) if substeps is None else substeps,
        t0=start_time,
    )
    act = Actuator(ActuatorParams(**params["actuator"]))
    ctrl = Controller(ControllerParams(**params["controller"]), t0=start_time)
    n_steps = int(round((stop_time - start_time) / step))
    names = ["time", "plant.psi", "plant.w", "plant.beta", "actuator.delta_r", "actuator.du_r"] + [
        f"controller.{n}" for n in OUTPUT_NAMES
    ]
    rows = []
    delta, du = 0.0, 0.0
    act.initialize(0.0, 0.0, 0.0)
    for k in range(n_steps + 1):
        t = start_time + k * step
        y = plant.outputs()
        r = setpoint(t) if setpoint is not None else 0.0
        inputs = (y["psi"], y["w"], y["beta"], delta, du, r)
        cout = ctrl.outputs(inputs)
        aout = act.outputs(cout["u"], 0.0, 0.0)
        delta, du = aout["delta_r"], aout["du_r"]
        inputs = (y["psi"], y["w"], y["beta"], delta, du, r)
        if k % record_every == 0:
            rows.append((t, y["psi"], y["w"], y["beta"], delta, du) + tuple(cout[n] for n in OUTPUT_NAMES))
        if k == n_steps:
            break
        plant.step(t, step, delta, 0.0)
        ctrl.step(t, step, inputs)
        act.step(t, step, cout["u"], 0.0, 0.0)
    return np.array(rows, dtype=[(n, "f8") for n in names])
