"""Metrics and figures of the Section 6 climb (like the paper's Figs. 11-15).

Results are read by column name (``plant.theta``, ``actuator.fin1``, ...; SI units); angles are
reported in degrees.
"""

import math
from pathlib import Path

import numpy as np

from .report import _check_results, _new_figure, _save, column, metrics_table

DEG_PER_RAD = 180.0 / math.pi
RECORD = (
    "plant.y",
    "plant.theta",
    "plant.psi",
    "plant.phi",
    "plant.v",
    "plant.vx",
    "plant.vy",
    "plant.vz",
    "guidance.theta_setpoint",
    "guidance.psi_setpoint",
    "guidance.delta_e_cmd",
    "actuator.delta_r",
    "actuator.delta_e",
    "actuator.delta_d",
    "actuator.fin1",
    "actuator.fin2",
    "actuator.fin3",
    "actuator.fin4",
    "pitch.u",
    "yaw.u",
)
FIGURE_FILES = {
    "pitch": "fig11_pitch.png",
    "yaw": "fig12_yaw.png",
    "roll": "fig13_roll.png",
    "velocity": "fig14_velocity.png",
    "inputs": "fig15_inputs.png",
}
METRIC_KEYS = (
    "t_reach_40_s",
    "pitch_err_mean_deg",
    "pitch_err_max_deg",
    "yaw_dev_max_deg",
    "yaw_dev_after_switch_deg",
    "roll_dev_max_deg",
    "roll_dev_after_switch_deg",
    "fin_saturation_s",
    "t_surface_s",
    "depth_dev_keeping_m",
)


def climb_metrics(result, delta_max, theta_d=40.0 / DEG_PER_RAD, t_switch=4.0, settle_after=6.0, y_d=-30.0, tol=1e-9):
    """Table values of one climb run.

    - ``t_reach_40_s``: first time theta >= theta_d (NaN if never);
    - ``pitch_err_mean_deg`` / ``pitch_err_max_deg``: mean and max |theta - theta_d| from
      ``t_switch + settle_after`` (10 s) to the surfacing time (or the end);
    - ``yaw_dev_max_deg``, ``roll_dev_max_deg``: max |psi|, |phi| over the run (both start
      non-zero: 2.4 and -2.2 deg); ``*_after_switch_deg``: the same from t_switch on;
    - ``fin_saturation_s``: time with any fin at the stop (|fin| >= delta_max - tol);
    - ``t_surface_s``: first time y >= 0 (NaN if never; the model has no free surface);
    - ``depth_dev_keeping_m``: max |y - y_d| during the depth keeping (t <= t_switch).
    """
    t = column(result, "time")
    theta, psi, phi, y = (column(result, f"plant.{n}") for n in ("theta", "psi", "phi", "y"))
    dt = np.diff(t, append=t[-1])
    surf = np.nonzero(y >= 0.0)[0]
    t_surface = float(t[surf[0]]) if surf.size else float("nan")
    end = t_surface if surf.size else t[-1]
    window = (t >= t_switch + settle_after) & (t <= end)
    err = np.abs(theta[window] - theta_d) * DEG_PER_RAD
    reach = np.nonzero(theta >= theta_d)[0]
    fins = np.max(np.abs(np.vstack([column(result, f"actuator.fin{i}") for i in range(1, 5)])), axis=0)
    after = t >= t_switch
    return {
        "t_reach_40_s": float(t[reach[0]]) if reach.size else float("nan"),
        "pitch_err_mean_deg": float(err.mean()) if err.size else float("nan"),
        "pitch_err_max_deg": float(err.max()) if err.size else float("nan"),
        "yaw_dev_max_deg": float(np.max(np.abs(psi)) * DEG_PER_RAD),
        "yaw_dev_after_switch_deg": float(np.max(np.abs(psi[after])) * DEG_PER_RAD),
        "roll_dev_max_deg": float(np.max(np.abs(phi)) * DEG_PER_RAD),
        "roll_dev_after_switch_deg": float(np.max(np.abs(phi[after])) * DEG_PER_RAD),
        "fin_saturation_s": float(np.sum(dt[fins >= delta_max - tol])),
        "t_surface_s": t_surface,
        "depth_dev_keeping_m": float(np.max(np.abs(y[t <= t_switch] - y_d))),
    }


def _angle_figure(results, path, name, title, ylabel, reference=None):
    _check_results(results)
    fig, axes = _new_figure()
    ax = axes[0][0]
    for variant, res in results.items():
        ax.plot(column(res, "time"), column(res, name) * DEG_PER_RAD, lw=1.0, label=variant)
    if reference is not None:
        res = next(iter(results.values()))
        ax.plot(column(res, "time"), column(res, reference) * DEG_PER_RAD, "k--", lw=1.0, label=reference)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig_velocity(results, path):
    _check_results(results)
    fig, axes = _new_figure()
    ax = axes[0][0]
    for variant, res in results.items():
        ax.plot(column(res, "time"), column(res, "plant.v"), lw=1.0, label=f"v {variant}")
    res = next(iter(results.values()))
    for n in ("vx", "vy", "vz"):
        ax.plot(column(res, "time"), column(res, f"plant.{n}"), lw=0.8, ls=":", label=f"{n} {next(iter(results))}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("velocity (m/s)")
    ax.set_title("Velocity (mirrors Fig. 14 of the paper)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig_inputs(results, path, delta_max):
    """Equivalent deflections and the four fins of each variant (mirrors Fig. 15)."""
    _check_results(results)
    fig, axes = _new_figure(2, 1, size=(8.0, 7.0))
    for variant, res in results.items():
        t = column(res, "time")
        for n in ("delta_e", "delta_r", "delta_d"):
            axes[0][0].plot(t, column(res, f"actuator.{n}") * DEG_PER_RAD, lw=0.9, label=f"{n} {variant}")
    res = next(iter(results.values()))
    t = column(res, "time")
    for i in range(1, 5):
        axes[1][0].plot(t, column(res, f"actuator.fin{i}") * DEG_PER_RAD, lw=0.9, label=f"fin{i}")
    for ax in (axes[1][0],):
        for s in (-1, 1):
            ax.axhline(s * delta_max * DEG_PER_RAD, color="k", ls=":", lw=0.8)
    axes[0][0].set_title("Equivalent deflections M+ delta (mirrors Fig. 15 of the paper)")
    axes[1][0].set_title(f"Fin deflections of {next(iter(results))} (stops dotted)")
    for ax in (axes[0][0], axes[1][0]):
        ax.set_xlabel("time (s)")
        ax.set_ylabel("deflection (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    return _save(fig, path)


def write_climb_report(results, out_dir, delta_max, prefix="climb_"):
    """Figs. 11-15 and the climb table (``climb_metrics.md`` / ``.csv``) in ``out_dir``."""
    _check_results(results)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [
        _angle_figure(
            results,
            out / (prefix + FIGURE_FILES["pitch"]),
            "plant.theta",
            "Pitch theta (mirrors Fig. 11 of the paper)",
            "pitch (deg)",
            "guidance.theta_setpoint",
        ),
        _angle_figure(
            results,
            out / (prefix + FIGURE_FILES["yaw"]),
            "plant.psi",
            "Yaw psi (mirrors Fig. 12 of the paper)",
            "yaw (deg)",
        ),
        _angle_figure(
            results,
            out / (prefix + FIGURE_FILES["roll"]),
            "plant.phi",
            "Roll phi (mirrors Fig. 13 of the paper)",
            "roll (deg)",
        ),
        fig_velocity(results, out / (prefix + FIGURE_FILES["velocity"])),
        fig_inputs(results, out / (prefix + FIGURE_FILES["inputs"]), delta_max),
    ]
    return written


def climb_table(rows):
    """Markdown and CSV of [(variant, climb_metrics dict)]."""
    return metrics_table(rows)
