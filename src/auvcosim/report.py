"""Metrics, tables and figures of the canonical Section 5 scenario (paper notes §4 and §5).

Everything here works on column names only, so a result may come from the monolithic loop
(:func:`auvcosim.monolithic.simulate_heading`) or from the co-simulation master: either a numpy
structured array or a mapping ``name -> 1-D array`` with a ``time`` column and columns named
``component.variable`` (``plant.psi``, ``actuator.delta_r``, ``controller.e``, ...).

Units. Results come in SI (rad, rad/s, rad/s^2, s); degrees appear only in the reported numbers
and on plot axes. Every quantity with an angle dimension is shown in degrees (psi, delta_r: deg;
s: deg/s; rho_hat, D_hat, d: deg/s^2). Estimates that are ratios of angles keep their number in
either unit and are shown as they are: h_hat1 (1/s), h_hat2 (1/s^2), b_hat (s^2).

Metrics (keys of :func:`metrics`; the unit is part of the key)::

    IAE_deg_s           integral of |e| dt, e in deg               trapezoid on the recorded grid
    ISE_deg2_s          integral of e^2 dt, e in deg               trapezoid on the recorded grid
    max_abs_delta_deg   max |delta_r| over the record              deg
    sat_fraction        time fraction with |delta_r| >= delta_max - saturation_tol, each sample
                        weighted by the interval it holds (zero-order hold, as the actuator output
                        is held over a communication step)    dimensionless, in [0, 1]
    TV_delta_deg_per_s  total variation sum |delta(t_{n+1}) - delta(t_n)| on the fixed grid
                        t_n = t0 + n*grid (paper notes §2: chattering on 10 ms, not per step), divided by
                        the span of that grid                     deg/s
    max_abs_e_tail_deg  max |e| for t >= tail_start (after the initial transient)     deg
    final_abs_e_deg     |e| at the last recorded time           deg
    tail_start_s        start of the window of max_abs_e_tail_deg                     s

The tracking error is ``controller.e`` (e = psi - psi_d); when a result has no such column it is
computed as ``plant.psi - controller.psi_d``.

Figures mirror Figs. 5-9 of the paper (Section 5). They are drawn on a ``matplotlib.figure.Figure``
with an explicit Agg canvas, so the Agg backend is used without switching the process-wide
backend (``matplotlib.use`` would close the figures of an interactive session) and matplotlib is
imported only when a figure is drawn. PNGs are written at 120 dpi with ``metadata={"Software":
None}``: no version string and no date, so the same data give the same bytes.
"""

import csv
import io
import math
import os
from pathlib import Path

import numpy as np

RAD2DEG = 180.0 / math.pi  # deg per rad
DPI = 120  # resolution of every figure (dots per inch)
PNG_METADATA = {"Software": None}  # no version string; matplotlib writes no date into PNGs

# Key -> (column header with unit, description), in table order.
METRIC_KEYS = {
    "IAE_deg_s": ("IAE (deg*s)", "integral of |e| (trapezoid, recorded grid)"),
    "ISE_deg2_s": ("ISE (deg^2*s)", "integral of e^2 (trapezoid, recorded grid)"),
    "max_abs_delta_deg": ("max |delta_r| (deg)", "largest rudder deflection"),
    "sat_fraction": ("saturated (fraction of time)", "time with |delta_r| >= delta_max - tol"),
    "TV_delta_deg_per_s": ("TV(delta_r) (deg/s)", "total variation of delta_r per second, fixed grid"),
    "max_abs_e_tail_deg": ("max |e| tail (deg)", "largest |e| for t >= tail_start"),
    "final_abs_e_deg": ("final |e| (deg)", "|e| at the last recorded time"),
    "tail_start_s": ("tail start (s)", "start of the max |e| tail window"),
}

# File names written by write_report (before the prefix).
FIGURE_FILES = {
    "heading": "fig5_heading.png",
    "sliding_surface": "fig6_sliding_surface.png",
    "rudder": "fig7_rudder.png",
    "estimates": "fig8_estimates.png",
    "disturbance": "fig9_disturbance.png",
}
TABLE_FILES = ("metrics.md", "metrics.csv")


# ----------------------------------------------------------------------------- column access


def column_names(result):
    """Names of the columns of a structured array or a mapping."""
    names = getattr(getattr(result, "dtype", None), "names", None)
    if names is not None:
        return tuple(names)
    return tuple(result.keys())


def has_column(result, name):
    """True if ``result`` has a column ``name``."""
    return name in column_names(result)


def column(result, name):
    """Column ``name`` of ``result`` as a 1-D float array (KeyError naming the missing column)."""
    if not has_column(result, name):
        raise KeyError(f"result has no column {name!r}; columns are: {', '.join(column_names(result))}")
    values = np.asarray(result[name], dtype=float)
    if values.ndim != 1:
        raise ValueError(f"column {name!r} must be 1-D, got shape {values.shape}")
    return values


def _time(result):
    t = column(result, "time")
    if t.size < 2:
        raise ValueError(f"result needs at least 2 rows to compute metrics, got {t.size}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise ValueError("column 'time' must be finite and strictly increasing")
    return t


def tracking_error(result):
    """Tracking error e = psi - psi_d (rad): ``controller.e`` or, if absent, ``plant.psi - controller.psi_d``."""
    if has_column(result, "controller.e"):
        return column(result, "controller.e")
    return column(result, "plant.psi") - column(result, "controller.psi_d")


# ----------------------------------------------------------------------------- metrics


def _trapezoid(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def resample_zoh(t, y, grid):
    """Samples of ``y`` at ``t_n = t[0] + n*grid`` for every t_n <= t[-1] (zero-order hold).

    When the recorded grid is uniform and ``grid`` is an integer multiple k of its step, this is
    exactly every k-th row (``y[::k]``). Otherwise each t_n takes the last recorded sample at or
    before it (a time within 1e-9*grid after t_n counts as "at"), i.e. the value a zero-order hold
    of the record shows at t_n.

    Returns ``(t_grid, y_grid)``. Raises ValueError if the record is coarser than ``grid``
    (the resampled signal would not be on that grid).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if not grid > 0.0:
        raise ValueError(f"grid = {grid!r} s is not allowed: must be > 0")
    dt = np.diff(t)
    dt_max = float(dt.max())
    if dt_max > grid * (1.0 + 1e-9):
        raise ValueError(
            f"recorded time step {dt_max!r} s is coarser than the metrics grid "
            f"{grid!r} s: record at least every {grid!r} s"
        )
    span = t[-1] - t[0]
    n_last = int(math.floor(span / grid + 1e-9))
    dt_mean = span / dt.size
    ratio = grid / dt_mean
    k = int(round(ratio))
    uniform = float(np.max(np.abs(dt - dt_mean))) <= 1e-6 * dt_mean
    if uniform and k >= 1 and abs(ratio - k) <= 1e-6:
        idx = np.arange(0, n_last * k + 1, k)
        idx = idx[idx < t.size]
    else:
        t_grid = t[0] + grid * np.arange(n_last + 1)
        idx = np.searchsorted(t, t_grid + 1e-9 * grid, side="right") - 1
    t_grid = t[0] + grid * np.arange(idx.size)
    return t_grid, y[idx]


def total_variation_per_second(t, y, grid=0.01):
    """Total variation of ``y`` on the grid ``t0 + n*grid`` divided by the grid's span (unit of y per s)."""
    t_grid, y_grid = resample_zoh(t, y, grid)
    if t_grid.size < 2:
        raise ValueError(f"record of {t[-1] - t[0]!r} s is shorter than one grid step of {grid!r} s")
    return float(np.sum(np.abs(np.diff(y_grid))) / (t_grid[-1] - t_grid[0]))


def saturated_fraction(t, delta, delta_max, saturation_tol=1e-9):
    """Fraction of [t0, t_end] with |delta| >= delta_max - saturation_tol (sample i holds [t_i, t_i+1))."""
    saturated = np.abs(delta[:-1]) >= delta_max - saturation_tol
    return float(np.sum(np.diff(t) * saturated) / (t[-1] - t[0]))


def metrics(result, delta_max, grid=0.01, saturation_tol=1e-9, tail_start=None):
    """Scalar metrics of one run (see the module docstring for each definition).

    Parameters
    ----------
    result : structured array or mapping name -> 1-D array
        Needs ``time``, ``actuator.delta_r`` and ``controller.e`` (or ``plant.psi`` and
        ``controller.psi_d``), SI units.
    delta_max : float
        Rudder saturation limit (rad), e.g. 12 deg = 0.2094 rad in Section 5.
    grid : float
        Grid (s) of the total variation; default 10 ms (paper notes §5).
    saturation_tol : float
        Tolerance (rad) of the saturation test ``|delta| >= delta_max - saturation_tol``.
    tail_start : float or None
        Start (s) of the window of ``max_abs_e_tail_deg``; default the middle of the record
        (the last half, after the initial transient).

    Returns
    -------
    dict with the keys of ``METRIC_KEYS``: ``IAE_deg_s``, ``ISE_deg2_s``, ``max_abs_delta_deg``,
    ``sat_fraction``, ``TV_delta_deg_per_s``, ``max_abs_e_tail_deg``, ``final_abs_e_deg``,
    ``tail_start_s``. A run that diverged (NaN samples) gives NaN metrics.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 10001)
    >>> r = {"time": t, "controller.e": np.full_like(t, np.pi / 180), "actuator.delta_r": 0 * t}
    >>> round(metrics(r, delta_max=0.2)["IAE_deg_s"], 9)
    10.0
    """
    if not delta_max > 0.0:
        raise ValueError(f"delta_max = {delta_max!r} rad is not allowed: must be > 0")
    if not saturation_tol >= 0.0:
        raise ValueError(f"saturation_tol = {saturation_tol!r} rad is not allowed: must be >= 0")
    t = _time(result)
    e_deg = tracking_error(result) * RAD2DEG
    delta = column(result, "actuator.delta_r")
    if tail_start is None:
        tail_start = t[0] + 0.5 * (t[-1] - t[0])
    if not t[0] <= tail_start <= t[-1]:
        raise ValueError(f"tail_start = {tail_start!r} s is not allowed: must be in [{t[0]!r}, {t[-1]!r}] s")
    tail = t >= tail_start
    return {
        "IAE_deg_s": _trapezoid(np.abs(e_deg), t),
        "ISE_deg2_s": _trapezoid(e_deg * e_deg, t),
        "max_abs_delta_deg": float(np.max(np.abs(delta))) * RAD2DEG,
        "sat_fraction": saturated_fraction(t, delta, delta_max, saturation_tol),
        "TV_delta_deg_per_s": total_variation_per_second(t, delta, grid) * RAD2DEG,
        "max_abs_e_tail_deg": float(np.max(np.abs(e_deg[tail]))),
        "final_abs_e_deg": float(abs(e_deg[-1])),
        "tail_start_s": float(tail_start),
    }


# ----------------------------------------------------------------------------- tables


def _keys_of(rows):
    keys = [k for k in METRIC_KEYS if any(k in m for _, m in rows)]
    for _, m in rows:
        keys.extend(k for k in m if k not in keys)
    return keys


def _md_escape(text):
    """Escape the Markdown table separator in a cell ("max |delta_r|" -> "max \\|delta_r\\|")."""
    return text.replace("|", "\\|")


def metrics_table(rows):
    """Markdown table and CSV text of metrics, one row per variant.

    Parameters
    ----------
    rows : list of (variant_name, metrics dict)

    Returns
    -------
    (markdown_str, csv_str). Markdown headers name the unit in words ("IAE (deg*s)"); the CSV
    header is ``variant`` followed by the metric keys, which carry the unit (``IAE_deg_s``).
    Known keys come in ``METRIC_KEYS`` order, others after them; a missing value is an empty cell.
    """
    rows = list(rows)
    keys = _keys_of(rows)
    headers = ["variant"] + [METRIC_KEYS[k][0] if k in METRIC_KEYS else k for k in keys]
    headers = [_md_escape(h) for h in headers]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(["---"] + ["---:"] * len(keys)) + "|"]
    for name, m in rows:
        cells = [_md_escape(str(name))] + [format(m[k], ".6g") if k in m else "" for k in keys]
        lines.append("| " + " | ".join(cells) + " |")
    markdown = "\n".join(lines) + "\n"
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["variant"] + keys)
    for name, m in rows:
        writer.writerow([name] + [repr(float(m[k])) if k in m else "" for k in keys])
    return markdown, buf.getvalue()


# ----------------------------------------------------------------------------- figures


def _new_figure(nrows=1, ncols=1, size=(8.0, 4.5)):
    """A Figure with an Agg canvas (no pyplot, no change of the global backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig, path):
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, format="png", metadata=dict(PNG_METADATA))
    return path


def _check_results(results):
    if not results:
        raise ValueError("results is empty: give at least one {variant_name: result}")


def _varies(values):
    return values.size > 0 and bool(np.nanmax(values) != np.nanmin(values))


def fig_heading(results, path):
    """Yaw psi and reference psi_d (deg) vs time, like Fig. 5. Returns the written path."""
    _check_results(results)
    fig, axes = _new_figure()
    ax = axes[0, 0]
    references = []  # one dashed line per distinct reference (usually one for all variants)
    for name, res in results.items():
        if has_column(res, "controller.psi_d"):
            t, psi_d = column(res, "time"), column(res, "controller.psi_d")
            if not any(
                tr.shape == t.shape and np.allclose(tr, t) and np.allclose(pr, psi_d, atol=1e-12)
                for tr, pr in references
            ):
                label = "psi_d (reference)" if not references else f"psi_d {name}"
                ax.plot(t, psi_d * RAD2DEG, "k--", lw=1.0, label=label, zorder=3)
                references.append((t, psi_d))
    for name, res in results.items():
        ax.plot(column(res, "time"), column(res, "plant.psi") * RAD2DEG, lw=1.0, label=f"psi {name}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("heading (deg)")
    ax.set_title("Yaw output psi and reference psi_d (mirrors Fig. 5 of the paper)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    return _save(fig, path)


def fig_sliding_surface(results, path):
    """Sliding surface s = (w - psi_d_dot) + lam*e (deg/s) vs time, like Fig. 6. Returns the path."""
    _check_results(results)
    fig, axes = _new_figure()
    ax = axes[0, 0]
    for name, res in results.items():
        ax.plot(column(res, "time"), column(res, "controller.s") * RAD2DEG, lw=1.0, label=f"s {name}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("s (deg/s)")
    ax.set_title("Sliding surface s (mirrors Fig. 6 of the paper)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    return _save(fig, path)


RUDDER_ZOOM_START = 5.0  # s: the right-hand panels of Fig. 7 start here, after the initial transient


def fig_rudder(results, path, delta_max):
    """Rudder deflection delta_r (deg) with the +-delta_max limits, like Fig. 7. Returns the path.

    One row per variant (laws drawn in one panel hide each other: their deflections agree to a
    fraction of a degree): on the left the whole run on the +-delta_max scale, so the stops show;
    on the right the same signal from :data:`RUDDER_ZOOM_START` on, on a scale common to the rows
    (the range of every variant after the start), so the rows compare.
    ``delta_max`` is the saturation limit in rad.
    """
    _check_results(results)
    n = len(results)
    fig, axes = _new_figure(n, 2, size=(11.0, 1.9 * n + 0.9))
    limit = delta_max * RAD2DEG
    late_values = []
    for res in results.values():
        t = column(res, "time")
        late_values.append(column(res, "actuator.delta_r")[t >= RUDDER_ZOOM_START] * RAD2DEG)
    late_all = np.concatenate(late_values)
    if late_all.size:
        lo, hi = float(np.min(late_all)), float(np.max(late_all))
        pad = 0.1 * (hi - lo) if hi > lo else 0.1
        zoom_range = (lo - pad, hi + pad)
    for k, (name, res) in enumerate(results.items()):
        t, delta = column(res, "time"), column(res, "actuator.delta_r") * RAD2DEG
        color = f"C{k % 10}"
        full, zoom = axes[k, 0], axes[k, 1]
        full.plot(t, delta, lw=0.8, color=color)
        for y in (limit, -limit):
            full.axhline(y, color="k", ls=":", lw=1.0)
        full.set_ylim(-1.15 * limit, 1.15 * limit)
        full.set_title(f"{name}: whole run (dotted: +-delta_max = +-{limit:.4g} deg)", fontsize=9, loc="left")
        late = t >= RUDDER_ZOOM_START
        if late_all.size:
            zoom.plot(t[late], delta[late], lw=0.8, color=color)
            zoom.set_ylim(*zoom_range)
        zoom.set_title(f"{name}: from t = {RUDDER_ZOOM_START:g} s, scale common to the rows", fontsize=9, loc="left")
        for ax in (full, zoom):
            ax.set_ylabel("delta_r (deg)")
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("Control input, rudder deflection delta_r, one row per variant (mirrors Fig. 7 of the paper)")
    return _save(fig, path)


# (column, axis label, factor): rho_hat has the unit of D (angle/s^2), shown in deg/s^2.
ESTIMATES = (
    ("controller.h_hat1", "h_hat1 (1/s)", 1.0),
    ("controller.h_hat2", "h_hat2 (1/s^2)", 1.0),
    ("controller.b_hat", "b_hat (s^2)", 1.0),
    ("controller.rho_hat", "rho_hat (deg/s^2)", RAD2DEG),
)


def fig_estimates(results, path):
    """Parameter estimates h_hat1, h_hat2, b_hat, rho_hat in a 2x2 grid, like Fig. 8. Returns the path.

    Variants whose four estimates never change (laws without adaptation, e.g. PID) are left out.
    In the observer law (26)-(30) the ``b_hat`` column holds b1_hat, the estimate of 1/mu.
    """
    _check_results(results)
    fig, axes = _new_figure(2, 2, size=(10.0, 7.0))
    shown = {
        name: res
        for name, res in results.items()
        if any(has_column(res, c) and _varies(column(res, c)) for c, _, _ in ESTIMATES)
    }
    for ax, (col, label, factor) in zip(axes.flat, ESTIMATES):
        for name, res in shown.items():
            if has_column(res, col):
                ax.plot(column(res, "time"), column(res, col) * factor, lw=1.0, label=name)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
        ax.set_title(label.split(" ")[0])
        ax.grid(True, alpha=0.3)
        if shown:
            ax.legend(fontsize="x-small", loc="best")
        else:
            ax.text(0.5, 0.5, "no adaptive variant", ha="center", va="center", transform=ax.transAxes)
    fig.suptitle("Parameter estimation (mirrors Fig. 8 of the paper)")
    return _save(fig, path)


def fig_disturbance(results, path):
    """Disturbance estimate D_hat vs the true lumped term (deg/s^2), like Fig. 9. Returns the path.

    The true term D = f + d(t) (f = 0 in Section 5) is drawn from the first result that has a
    ``plant.d`` column; without one only the estimates are drawn. Variants whose D_hat never
    changes (laws without the observer) are left out.
    """
    _check_results(results)
    fig, axes = _new_figure()
    ax = axes[0, 0]
    drawn = False
    for res in results.values():
        if has_column(res, "plant.d"):
            ax.plot(column(res, "time"), column(res, "plant.d") * RAD2DEG, "k--", lw=1.2, label="true D = d(t) (f = 0)")
            drawn = True
            break
    for name, res in results.items():
        if has_column(res, "controller.D_hat"):
            d_hat = column(res, "controller.D_hat")
            if _varies(d_hat):
                ax.plot(column(res, "time"), d_hat * RAD2DEG, lw=1.0, label=f"D_hat {name}")
                drawn = True
    if drawn:
        ax.legend(fontsize="small", loc="best")
    else:
        ax.text(0.5, 0.5, "no observer variant and no plant.d", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("D (deg/s^2)")
    ax.set_title("Disturbance estimation D_hat (mirrors Fig. 9 of the paper)")
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


# ----------------------------------------------------------------------------- report


def write_report(results, out_dir, delta_max, prefix=""):
    """Write Figs. 5-9 and ``metrics.md`` / ``metrics.csv`` into ``out_dir``.

    Parameters
    ----------
    results : dict {variant_name: result}
        Runs in SI units; table rows and legend entries follow the dict order.
    out_dir : str or path
        Output folder, created if needed; nothing is written outside it.
    delta_max : float
        Rudder saturation limit (rad).
    prefix : str
        Prepended to every file name (e.g. ``"C-"``); must not contain a path separator.

    Returns
    -------
    list of pathlib.Path: the five PNGs (``FIGURE_FILES`` order), then metrics.md, metrics.csv.
    """
    _check_results(results)
    prefix = str(prefix)
    if "/" in prefix or os.sep in prefix or (os.altsep and os.altsep in prefix) or prefix in (".", ".."):
        raise ValueError(f"prefix = {prefix!r} is not allowed: it must be a plain file-name prefix")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [
        fig_heading(results, out / (prefix + FIGURE_FILES["heading"])),
        fig_sliding_surface(results, out / (prefix + FIGURE_FILES["sliding_surface"])),
        fig_rudder(results, out / (prefix + FIGURE_FILES["rudder"]), delta_max),
        fig_estimates(results, out / (prefix + FIGURE_FILES["estimates"])),
        fig_disturbance(results, out / (prefix + FIGURE_FILES["disturbance"])),
    ]
    rows = [(name, metrics(res, delta_max)) for name, res in results.items()]
    markdown, csv_text = metrics_table(rows)
    for fname, text in zip(TABLE_FILES, (markdown, csv_text)):
        p = out / (prefix + fname)
        with open(p, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        written.append(p)
    return written
