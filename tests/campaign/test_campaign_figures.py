"""Campaign and paper figures that read: each figure function writes its PNG, and the axes are what
the figure states (one panel per law where laws overlap, index axes clipped to the index range,
logarithmic colours and axes where values span decades, a unit on every axis)."""

import math

import numpy as np
import pandas as pd
import pytest

from auvcosim import report as paper_report
from auvcosim.campaign import report

DEG = math.pi / 180.0
UNITS = {"IAE": "rad*s", "tv_per_s": "rad/s", "sat_fraction": "1", "plant.c3": "1/s2", "actuator.m_l": "1"}


@pytest.fixture
def captured(monkeypatch):
    """The Figure objects the figure functions save (the PNG is written as usual)."""
    figs = []

    def keep(save):
        def wrapped(fig, path):
            figs.append(fig)
            return save(fig, path)

        return wrapped

    monkeypatch.setattr(report, "_save", keep(report._save))
    monkeypatch.setattr(paper_report, "_save", keep(paper_report._save))
    return figs


def frame(n=40, seed=3):
    """Two laws on the same n samples: `calm` with a TV near 0.2 deg/s, `chatter` with TVs over
    four decades (a law whose values would flatten the other's in a shared panel)."""
    rng = np.random.default_rng(seed)
    c3 = rng.uniform(50.0, 150.0, n)
    m_l = rng.uniform(0.15, 0.45, n)
    rows = []
    for v, tv in (("calm", 0.2 + 0.01 * rng.standard_normal(n)), ("chatter", 10.0 ** rng.uniform(-1, 4, n))):
        for s in range(n):
            rows.append({"sample": s, "variant": v, "plant.c3": c3[s], "actuator.m_l": m_l[s],
                         "IAE": (20.0 + c3[s] / 10.0 + (5.0 if v == "chatter" else 0.0)) * DEG,
                         "tv_per_s": tv[s] * DEG, "sat_fraction": 0.0, "max_abs_e_steady": 0.01,
                         "status": "ok"})  # fmt: skip
    return pd.DataFrame(rows)


def units_of(ax):
    return all(label.endswith("]") and "[" in label for label in (ax.get_xlabel(), ax.get_ylabel()) if label)


def test_metric_against_parameters_one_row_per_law_with_its_own_axis(captured, tmp_path):
    df = frame()
    path = report._fig_vs_parameters(df, "tv_per_s", ["plant.c3", "actuator.m_l"], UNITS, ["calm", "chatter"],
                                     tmp_path / "tv.png")  # fmt: skip
    assert path.read_bytes()[:4] == b"\x89PNG"
    (fig,) = captured
    axes = np.array(fig.axes).reshape(2, 2)
    assert [ax.get_yscale() for ax in axes[:, 0]] == ["linear", "log"]  # the chattering law's row alone is log
    calm_top = axes[0, 0].get_ylim()[1]
    assert calm_top < 1.0  # deg/s: not stretched to the other law's 1e4
    assert axes[1, 0].get_ylim()[1] > 1e3
    for ax in axes.flat:
        assert len(ax.collections) == 1  # one law per panel
    assert axes[1, 0].get_xlabel() == "plant.c3 [1/s2]" and axes[1, 1].get_xlabel() == "actuator.m_l [1]"
    assert "[deg/s]" in axes[0, 0].get_ylabel() and "[deg/s]" in axes[1, 0].get_ylabel()


def test_sobol_bars_are_clipped_to_the_index_range(captured, tmp_path):
    params = ["a", "b"]
    rows = [{"variant": "v", "metric": "IAE", "parameter": p, "S1": s1, "S1_conf": 8.0, "ST": st, "ST_conf": 4.0}
            for p, s1, st in (("a", 0.3, 0.5), ("b", 0.01, 0.02))]  # fmt: skip
    report._fig_sobol(rows, "IAE", ["v"], params, tmp_path / "s.png")
    (fig,) = captured
    ax = fig.axes[0]
    assert ax.get_ylim() == pytest.approx(report.INDEX_AXIS)  # not -8 .. 8 for the half-widths
    assert any("clipped" in t.get_text() for t in ax.texts)
    assert ax.get_ylabel().endswith("[1]")


def test_sobol_convergence_has_the_half_width_panel_and_the_005_line(captured, tmp_path):
    rows = []
    for n in (8, 16, 32, 64):
        for p, value in (("a", 0.6), ("b", 0.1)):
            half = 0.4 / math.sqrt(n / 8)
            rows.append({"variant": "v", "metric": "IAE", "N": n, "parameter": p, "S1": value, "S1_conf": half,
                         "ST": value, "ST_conf": half / 2})  # fmt: skip
    report._fig_sobol_convergence(rows, "IAE", ["v"], ["a", "b"], tmp_path / "c.png")
    (fig,) = captured
    st, s1, widths = fig.axes[:3]
    assert st.get_ylim() == pytest.approx(report.INDEX_AXIS) and s1.get_ylim() == pytest.approx(report.INDEX_AXIS)
    assert widths.get_yscale() == "log" and widths.get_xscale() == "log"
    largest = [line for line in widths.get_lines() if line.get_label() == "largest half-width of S1"][0]
    assert list(largest.get_ydata()) == pytest.approx([0.4 / math.sqrt(n / 8) for n in (8, 16, 32, 64)])
    assert any(line.get_label() == "0.05" for line in widths.get_lines())
    assert all(units_of(ax) for ax in fig.axes)


def test_heatmap_of_a_metric_over_decades_has_a_log_colour_scale(captured, tmp_path):
    import matplotlib.colors

    rows = []
    for i, phi in enumerate((0.1, 0.5, 2.0)):
        for j, k in enumerate((0.0, 0.5)):
            tv = 300.0 if (i, j) == (0, 1) else 0.18 + 0.01 * i  # one cell 1000 times the others
            rows.append({"sample": 2 * i + j, "variant": "v", "controller.phi": phi, "controller.k": k,
                         "tv_per_s": tv * DEG, "status": "ok"})  # fmt: skip
    df = pd.DataFrame(rows)
    report._fig_heatmaps(df, "tv_per_s", ["controller.phi", "controller.k"],
                         {"tv_per_s": "rad/s", "controller.phi": "rad/s", "controller.k": "rad/s2"}, ["v"],
                         tmp_path / "h.png")  # fmt: skip
    (fig,) = captured
    image = fig.axes[0].images[0]
    assert isinstance(image.norm, matplotlib.colors.LogNorm)
    assert image.norm.vmin == pytest.approx(0.18 / DEG * DEG) and image.norm.vmax == pytest.approx(300.0)
    assert "log scale" in fig.axes[-1].get_ylabel()  # the colour bar says so
    assert fig.axes[0].get_xlabel() == "controller.phi [deg/s]"


def test_paired_difference_one_panel_per_law_against_the_first(captured, tmp_path):
    df = frame()
    df = pd.concat([df, df[df["variant"] == "calm"].assign(variant="third", IAE=lambda d: d["IAE"] - DEG)])
    report._fig_paired(df, "IAE", UNITS, ["calm", "chatter", "third"], None, tmp_path / "p.png")
    (fig,) = captured
    a, b = fig.axes[:2]
    assert "chatter lower on 0/40" in a.get_title() and "third lower on 40/40" in b.get_title()
    assert list(b.get_lines()[0].get_ydata()) == pytest.approx([-1.0] * 40)  # deg*s, sorted per sample
    assert a.get_ylabel() == "delta IAE [deg*s]"


def test_distributions_leave_out_a_metric_equal_in_every_run(captured, tmp_path):
    df = frame()
    report._fig_distributions(df, ["IAE", "sat_fraction", "tv_per_s"], UNITS, ["calm", "chatter"], tmp_path / "d.png")
    (fig,) = captured
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_xlabel() for ax in visible] == ["IAE [deg*s]", "actuator TV per second [deg/s]"]
    assert "time at the stop = 0" in fig._suptitle.get_text()


def test_paper_rudder_figure_one_row_per_law_full_scale_and_zoom(captured, tmp_path):
    t = np.arange(0.0, 20.0, 0.01)
    delta_max = 12 * DEG
    results = {}
    for k, name in enumerate(("law-a", "law-b", "law-c")):
        delta = np.where(t < 0.5, -delta_max, (0.5 + 0.1 * k) * DEG * np.sin(t))
        results[name] = {"time": t, "actuator.delta_r": delta}
    path = paper_report.fig_rudder(results, tmp_path / "r.png", delta_max)
    assert path.read_bytes()[:4] == b"\x89PNG"
    (fig,) = captured
    axes = np.array(fig.axes).reshape(3, 2)
    for full, zoom in axes:
        assert len(full.get_lines()) == 3 and len(zoom.get_lines()) == 1  # the law, and the two stops on the left
        assert full.get_ylim() == pytest.approx((-1.15 * 12, 1.15 * 12))
        # the zoom: every law's range after 5 s (the largest amplitude 0.7 deg), the same in every row
        lo, hi = zoom.get_ylim()
        assert -1.3 * 0.7 < lo < -0.95 * 0.7 and 0.95 * 0.7 < hi < 1.3 * 0.7
        assert zoom.get_ylim() == axes[0, 1].get_ylim()
        assert full.get_ylabel() == "delta_r (deg)"
    assert [ax.get_xlabel() for ax in axes[-1]] == ["time (s)", "time (s)"]
