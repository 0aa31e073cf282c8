"""Static rudder authority of the heading plant: can the rudder hold a heading against d(t)?

The heading model (4)-(5) with its sideslip row,

    w_dot    = c1 w + c2 beta + c3 delta + d(t)
    beta_dot = c4 w + c5 beta + c6 delta,

held at a constant heading (w = 0, w_dot = 0) with a slowly varying d (the Section 5 d(t) has
frequencies 0.01 to 0.3 rad/s, far below the plant's poles) settles at beta = -c6 delta / c5, so
the rudder must give ``(c3 - c2 c6 / c5) delta = -d``. With ``|delta| <= delta_max`` the heading
can be held only while ``(c3 - c2 c6 / c5) delta_max >= |d(t)|``; a plant with

    (c3 - c2 c6 / c5) * delta_max < scale * max_t |d(t)|

cannot hold the heading at the worst instant of the run, whatever the control law (the
dead-zone only lowers the usable rudder further). :func:`authority` is the left side,
:func:`max_disturbance` the right side's ``max_t |d(t)|`` over a run's communication points,
computed with the plant's own :func:`auvcosim.models.heading.disturbance`.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from auvcosim.models.heading import disturbance

#: the plant and actuator variables the boundary needs (component.variable)
CONSTANTS = ("plant.c2", "plant.c3", "plant.c5", "plant.c6", "actuator.delta_max")


def authority(c2, c3, c5, c6, delta_max):
    """(c3 - c2 c6 / c5) * delta_max [rad/s^2]: the largest steady yaw moment the rudder can hold."""
    return (np.asarray(c3, float) - np.asarray(c2, float) * np.asarray(c6, float) / np.asarray(c5, float)) * np.asarray(
        delta_max, float
    )


def max_disturbance(start: float, stop: float, step: float) -> float:
    """max |d(t)| [rad/s^2, scale 1] over the communication points ``start + k*step`` up to ``stop``."""
    n = int(round((stop - start) / step))
    return max(abs(disturbance(start + k * step)) for k in range(n + 1))


def plant_constants(manifest: dict, variant: str) -> tuple[dict, str | None]:
    """Nominal values of :data:`CONSTANTS`, ``plant.disturbance`` and ``plant.disturbance_scale`` for
    ``variant``: its parameter set in the campaign's system, then its ``parameters`` overrides.

    Returns ``(values, None)`` or ``({}, why)`` when the system is not there, is not the one the
    campaign ran (SHA-256 differs) or lacks a variable.
    """
    from auvcosim.master import InvalidSystemError, load_system

    from .engine import system_bytes
    from .spec import SpecError, nominal_value

    path = Path(manifest["system"])
    try:
        data = system_bytes(path)
    except (OSError, SpecError):
        return {}, f"the system {path.name} is not readable here"
    if hashlib.sha256(data).hexdigest() != manifest["system_sha256"]:
        return {}, f"the system {path.name} is no longer the one the campaign ran (its SHA-256 differs)"
    settings = manifest["settings"][variant]
    try:
        system = load_system(path, settings.get("parameter_set"))
    except InvalidSystemError as exc:
        return {}, f"the system {path.name} does not load ({exc.problems[0] if exc.problems else exc})"
    overrides = (
        manifest["spec"]["variants"].get(variant, {}).get("parameters", {})
        if isinstance(manifest["spec"].get("variants"), dict)
        else {}
    )
    values: dict = {}
    for name in (*CONSTANTS, "plant.disturbance", "plant.disturbance_scale"):
        value = overrides.get(name, nominal_value(system, settings.get("parameter_set"), name))
        if value is None:
            return {}, f"the system has no value of {name}"
        values[name] = value
    return values, None


def boundary_rows(df, manifest: dict, variant: str, error_bound: float) -> tuple[list[dict], str | None]:
    """Per sample of ``variant``: c2, c3, the authority, scale * max|d|, whether the static test
    predicts a loss, and whether the run was lost (ok and max |e| after settling above the bound)
    or not ok. Sampled values come from the result rows, the others from :func:`plant_constants`."""
    nominal, why = plant_constants(manifest, variant)
    if why:
        return [], why
    settings = manifest["settings"][variant]
    dmax = max_disturbance(float(settings["start_time"] or 0.0), float(settings["stop_time"]), float(settings["step"]))
    d = df[df["variant"] == variant].sort_values("sample")

    def column(name):
        return d[name].to_numpy(float) if name in d else np.full(len(d), float(nominal[name]))

    on = (
        d["plant.disturbance"].to_numpy(bool)
        if "plant.disturbance" in d
        else np.full(len(d), bool(nominal["plant.disturbance"]))
    )
    scale = column("plant.disturbance_scale")
    need = np.where(on, np.abs(scale) * dmax, 0.0)
    auth = authority(*(column(n) for n in CONSTANTS))
    ok = (d["status"] == "ok").to_numpy()
    from .report import loss_metric

    lost = ok & (d[loss_metric(d)].to_numpy(float) > error_bound)
    rows = [
        {
            "sample": int(s),
            "plant.c2": float(c2),
            "plant.c3": float(c3),
            "authority": float(a),
            "scale_max_d": float(n),
            "predicted_lost": bool(a < n),
            "lost": bool(lo),
            "not_ok": bool(not k),
        }
        for s, c2, c3, a, n, lo, k in zip(d["sample"], column("plant.c2"), column("plant.c3"), auth, need, lost, ok)
    ]
    return rows, None


def boundary_c3(c2, c5: float, c6: float, delta_max: float, need: float):
    """c3 on the boundary (c3 - c2 c6 / c5) * delta_max = need, for the figure's line."""
    return need / delta_max + np.asarray(c2, float) * c6 / c5


def describe(nominal: dict, dmax: float) -> str:
    """The boundary in words, with the numbers of this campaign."""
    return (
        f"(c3 - c2*c6/c5) * delta_max = scale * max|d|, c5 = {nominal['plant.c5']:.4g} 1/s, c6 = "
        f"{nominal['plant.c6']:.4g} 1/s, delta_max = {math.degrees(nominal['actuator.delta_max']):.4g} deg,"
        f" max|d| = {dmax:.4g} rad/s^2"
    )
