"""Tests of auvcosim.report: metrics against closed-form answers, tables, PNG output, one real run."""

import csv
import io
import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvcosim import report
from auvcosim.models.controller import LAW_ASMC_DO_AW, LAW_PID
from auvcosim.models.params import section5
from auvcosim.monolithic import simulate_heading

DEG = math.pi / 180.0
DELTA_MAX = 12.0 * DEG  # rad, Section 5 saturation (35)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic(n_steps=10000, step=1e-3, e=None, delta=None):
    """Structured array with the report's columns on the grid t_k = k*step (rad, SI)."""
    k = np.arange(n_steps + 1)
    t = k * step
    names = [
        "time",
        "plant.psi",
        "plant.d",
        "actuator.delta_r",
        "controller.e",
        "controller.s",
        "controller.psi_d",
        "controller.h_hat1",
        "controller.h_hat2",
        "controller.b_hat",
        "controller.rho_hat",
        "controller.D_hat",
    ]
    out = np.zeros(t.size, dtype=[(n, "f8") for n in names])
    out["time"] = t
    out["controller.e"] = np.zeros_like(t) if e is None else e
    out["actuator.delta_r"] = np.zeros_like(t) if delta is None else delta
    out["controller.psi_d"] = 0.5 * (1.0 - np.exp(-t))
    out["plant.psi"] = out["controller.psi_d"] + out["controller.e"]
    out["controller.s"] = 0.1 * np.sin(t)
    out["plant.d"] = 0.3 * np.sin(0.5 * t)
    out["controller.D_hat"] = 0.3 * np.sin(0.5 * t - 0.2)
    out["controller.h_hat1"] = -1.0 - t / 10
    out["controller.h_hat2"] = 2.0 + t / 10
    out["controller.b_hat"] = 0.01 * t
    out["controller.rho_hat"] = 0.5 + 0.01 * t
    return out


def square(k, amplitude, half_period_steps):
    """+amplitude for the first half period, toggling every half_period_steps samples (integer index)."""
    return amplitude * np.where((k // half_period_steps) % 2 == 0, 1.0, -1.0)


# ----------------------------------------------------------------------------- metrics


def test_constant_error_iae_ise():
    res = synthetic(e=np.full(10001, 1.0 * DEG))  # e = 1 deg over 10 s
    m = report.metrics(res, DELTA_MAX)
    assert_allclose(m["IAE_deg_s"], 10.0, atol=1e-9)
    assert_allclose(m["ISE_deg2_s"], 10.0, atol=1e-9)
    assert_allclose(m["max_abs_e_tail_deg"], 1.0, atol=1e-12)
    assert_allclose(m["final_abs_e_deg"], 1.0, atol=1e-12)
    assert m["tail_start_s"] == pytest.approx(5.0)


def test_mapping_and_error_fallback():
    """A plain mapping works, and e = psi - psi_d when controller.e is absent."""
    res = synthetic(e=np.full(10001, -2.0 * DEG))
    mapping = {n: res[n] for n in res.dtype.names if n != "controller.e"}
    m = report.metrics(mapping, DELTA_MAX)
    assert_allclose(m["IAE_deg_s"], 20.0, atol=1e-9)
    assert_allclose(m["ISE_deg2_s"], 40.0, atol=1e-9)


def test_tail_window_excludes_initial_transient():
    t = np.arange(10001) * 1e-3
    res = synthetic(e=5.0 * DEG * np.exp(-t))
    m = report.metrics(res, DELTA_MAX, tail_start=2.0)
    assert_allclose(m["max_abs_e_tail_deg"], 5.0 * math.exp(-2.0), rtol=1e-12)
    assert_allclose(m["final_abs_e_deg"], 5.0 * math.exp(-10.0), rtol=1e-12)
    with pytest.raises(ValueError, match="tail_start"):
        report.metrics(res, DELTA_MAX, tail_start=11.0)


def test_total_variation_square_wave_1ms_record():
    """Square wave of amplitude A toggling every 20 ms, recorded at 1 ms.

    On the 10 ms grid the samples read A, A, -A, -A, ...: one jump of 2A every 20 ms over 10 s,
    i.e. 500 jumps of 2A in 10 s: TV per second = 100*A.
    """
    amplitude_deg = 3.0
    k = np.arange(10001)
    res = synthetic(delta=square(k, amplitude_deg * DEG, 20))
    m = report.metrics(res, DELTA_MAX)
    assert_allclose(m["TV_delta_deg_per_s"], 100.0 * amplitude_deg, rtol=1e-12)
    assert_allclose(m["max_abs_delta_deg"], amplitude_deg, rtol=1e-12)
    assert m["sat_fraction"] == 0.0


def test_total_variation_ignores_chattering_between_grid_points():
    """A 1 ms chatter (toggling every step) is not seen on the 10 ms grid: every grid sample is even."""
    k = np.arange(10001)
    res = synthetic(delta=square(k, 1.0 * DEG, 1))
    assert_allclose(report.metrics(res, DELTA_MAX)["TV_delta_deg_per_s"], 0.0, atol=1e-12)


def test_total_variation_zoh_path_non_multiple_grid():
    """Recorded at 4 ms (10 ms is not an integer multiple): zero-order hold gives the same answer."""
    k = np.arange(2501)  # 10 s at 4 ms
    t = k * 4e-3
    delta = square(k, 2.0 * DEG, 5)  # toggles every 20 ms
    tv = report.total_variation_per_second(t, delta, grid=0.01) / DEG
    assert_allclose(tv, 200.0, rtol=1e-12)
    t_grid, _ = report.resample_zoh(t, delta, 0.01)
    assert t_grid.size == 1001


def test_resample_every_kth_row_equals_zoh():
    t = np.arange(3001) * 1e-3
    y = np.sin(7.0 * t)
    tg, yg = report.resample_zoh(t, y, 0.01)
    assert_allclose(tg, np.arange(301) * 0.01, atol=1e-12)
    assert_allclose(yg, y[::10], atol=0.0)
    # a slightly jittered (non-uniform) record takes the zero-order-hold path, same samples
    t_jit = t + np.where(np.arange(t.size) % 10 == 0, 0.0, 2e-4)
    _, yg_jit = report.resample_zoh(t_jit, y, 0.01)
    assert_allclose(yg_jit, y[::10], atol=0.0)


def test_record_coarser_than_grid_is_rejected():
    t = np.arange(101) * 0.1
    with pytest.raises(ValueError, match="coarser than the metrics grid"):
        report.total_variation_per_second(t, np.sin(t), grid=0.01)


def test_saturated_half_the_time():
    k = np.arange(10001)
    delta = np.where(k < 5000, DELTA_MAX, 0.5 * DELTA_MAX)  # saturated on [0, 5) s of [0, 10] s
    m = report.metrics(synthetic(delta=delta), DELTA_MAX)
    assert_allclose(m["sat_fraction"], 0.5, atol=1e-12)
    # negative saturation counts too, and the tolerance admits a value just below the limit
    delta = np.where(k < 5000, -(DELTA_MAX - 1e-12), 0.0)
    assert_allclose(report.metrics(synthetic(delta=delta), DELTA_MAX)["sat_fraction"], 0.5, atol=1e-12)


def test_invalid_inputs():
    res = synthetic()
    with pytest.raises(ValueError, match="delta_max"):
        report.metrics(res, 0.0)
    with pytest.raises(KeyError, match="actuator.delta_r"):
        report.metrics({"time": res["time"], "controller.e": res["controller.e"]}, DELTA_MAX)
    with pytest.raises(ValueError, match="strictly increasing"):
        report.metrics(
            {
                "time": res["time"][::-1],
                "controller.e": res["controller.e"],
                "actuator.delta_r": res["actuator.delta_r"],
            },
            DELTA_MAX,
        )


# ----------------------------------------------------------------------------- tables


def test_metrics_table_rows_and_units():
    m1 = report.metrics(synthetic(e=np.full(10001, DEG)), DELTA_MAX)
    m2 = report.metrics(synthetic(), DELTA_MAX)
    markdown, csv_text = report.metrics_table([("C-pid", m1), ("C-asmc-literal-sgn", m2)])
    md_lines = markdown.strip().splitlines()
    assert len(md_lines) == 2 + 2  # header, separator, one row per variant
    assert "IAE (deg*s)" in md_lines[0] and "ISE (deg^2*s)" in md_lines[0]
    assert "TV(delta_r) (deg/s)" in md_lines[0]
    assert md_lines[2].startswith("| C-pid |")
    # "|" inside a header ("max |delta_r|") is escaped: every line has the same number of columns
    n_sep = [len(re.findall(r"(?<!\\)\|", line)) for line in md_lines]
    assert n_sep == [len(report.METRIC_KEYS) + 2] * 4
    table = list(csv.reader(io.StringIO(csv_text)))
    assert len(table) == 1 + 2
    header = table[0]
    assert header[0] == "variant"
    for key in (
        "IAE_deg_s",
        "ISE_deg2_s",
        "max_abs_delta_deg",
        "sat_fraction",
        "TV_delta_deg_per_s",
        "max_abs_e_tail_deg",
        "final_abs_e_deg",
    ):
        assert key in header
    assert [row[0] for row in table[1:]] == ["C-pid", "C-asmc-literal-sgn"]
    assert float(table[1][header.index("IAE_deg_s")]) == pytest.approx(10.0, abs=1e-9)


# ----------------------------------------------------------------------------- figures


def two_variants():
    k = np.arange(2001)
    a = synthetic(n_steps=2000, e=0.5 * DEG * np.cos(k * 1e-3), delta=square(k, DELTA_MAX, 300))
    b = synthetic(n_steps=2000, delta=0.3 * DELTA_MAX * np.sin(k * 1e-3))
    return {"variant-a": a, "variant-b": b}


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 5000
    assert b"tIME" not in data and b"Matplotlib" not in data
    return data


def test_figures_are_png(tmp_path):
    results = two_variants()
    paths = [
        report.fig_heading(results, tmp_path / "h.png"),
        report.fig_sliding_surface(results, tmp_path / "s.png"),
        report.fig_rudder(results, tmp_path / "r.png", DELTA_MAX),
        report.fig_estimates(results, tmp_path / "est.png"),
        report.fig_disturbance(results, tmp_path / "d.png"),
    ]
    for p in paths:
        assert p.parent == tmp_path
        assert_png(p)
    # without plant.d the disturbance figure still draws the estimates
    no_d = {name: {n: r[n] for n in r.dtype.names if n != "plant.d"} for name, r in results.items()}
    assert_png(report.fig_disturbance(no_d, tmp_path / "d2.png"))


def test_write_report_files_and_determinism(tmp_path):
    results = two_variants()
    out = tmp_path / "out" / "nested"
    paths = report.write_report(results, out, DELTA_MAX, prefix="C-")
    names = sorted(p.name for p in paths)
    expected = sorted("C-" + f for f in list(report.FIGURE_FILES.values()) + list(report.TABLE_FILES))
    assert names == expected
    assert sorted(p.name for p in out.iterdir()) == expected  # nothing else written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    first = {p.name: p.read_bytes() for p in paths}
    for p in paths:
        if p.suffix == ".png":
            assert_png(p)
    csv_rows = (out / "C-metrics.csv").read_text().strip().splitlines()
    assert len(csv_rows) == 3
    again = report.write_report(results, out, DELTA_MAX, prefix="C-")
    assert {p.name: p.read_bytes() for p in again} == first  # same data -> same bytes
    with pytest.raises(ValueError, match="prefix"):
        report.write_report(results, out, DELTA_MAX, prefix="../x")


# ----------------------------------------------------------------------------- a real run


@pytest.mark.parametrize("law", [LAW_PID, LAW_ASMC_DO_AW])
def test_short_real_run(law, tmp_path):
    params = section5("C", law)
    params["controller"]["setpoint_source"] = 1  # internal square wave (paper notes §5)
    res = simulate_heading(params, stop_time=5.0, step=1e-3)
    m = report.metrics(res, params["actuator"]["delta_max"])
    assert set(m) == set(report.METRIC_KEYS)
    assert all(math.isfinite(v) for v in m.values())
    assert 0.0 < m["max_abs_delta_deg"] <= 12.0 + 1e-9
    assert 0.0 <= m["sat_fraction"] <= 1.0
    assert m["TV_delta_deg_per_s"] >= 0.0
    # e starts at 10 deg (psi(0) = 10 deg, psi_d(0) = 0): IAE over 5 s is positive and below 5 s * max|e|
    assert 0.0 < m["IAE_deg_s"] < 5.0 * 40.0
    assert m["ISE_deg2_s"] > 0.0
    assert m["final_abs_e_deg"] <= m["max_abs_e_tail_deg"] + 1e-12
    if law == LAW_PID:
        paths = report.write_report({"C-pid": res}, tmp_path, params["actuator"]["delta_max"])
        assert len(paths) == 7
