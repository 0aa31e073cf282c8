"""Sample-period studies: variant names read as law and setting, the rule that selects the box samples
(chatter or not held in the Section 5 setting), counts with their Wilson intervals, and the figure."""

import math

import numpy as np
import pandas as pd
import pytest

from auvcosim.campaign import periods
from auvcosim.campaign.report import wilson

VARIANTS = ["lit-0.5ms", "lit-1ms", "lit-2ms", "lit-1ms-h1ms", "rob-0.5ms", "rob-1ms", "rob-2ms", "rob-1ms-h1ms"]
BOUND = math.radians(10.0)


def test_variant_names_give_law_setting_and_period():
    s = {x.variant: x for x in periods.settings(VARIANTS)}
    assert s["lit-0.5ms"].law == "lit" and s["lit-0.5ms"].period == pytest.approx(5e-4)
    assert s["rob-1ms-h1ms"].setting == periods.REFERENCE and s["rob-1ms-h1ms"].period == pytest.approx(1e-3)
    assert periods.laws(VARIANTS) == ["lit", "rob"]
    assert periods.setting_names(VARIANTS) == ["0.5ms", "1ms", "2ms", periods.REFERENCE]
    with pytest.raises(ValueError, match="'pid' is not named"):
        periods.settings(["pid"])


def frame():
    """10 samples: `lit` chatters on samples 0-3 in the Section 5 setting and at 1 and 2 ms, on 0-1 at
    0.5 ms; sample 9 is lost by both laws everywhere; `rob` never chatters."""
    rows = []
    for v in VARIANTS:
        law, setting = v.split("-", 1)
        for s in range(10):
            chatter = law == "lit" and (s < 4 if setting != "0.5ms" else s < 2)
            rows.append({"sample": s, "variant": v, "status": "ok", "IAE": 0.3 + 0.01 * s,
                         "tv_per_s": math.radians(500.0 if chatter else 0.2),
                         "max_abs_e_steady": 1.0 if s == 9 else 0.01, "sat_fraction": 0.0})  # fmt: skip
    return pd.DataFrame(rows)


def test_selected_samples_are_those_that_chatter_or_are_lost_in_the_section5_setting():
    df = frame()
    assert periods.selected_samples(df, VARIANTS, BOUND) == [0, 1, 2, 3, 9]
    # a chatter only at 2 ms (not in the Section 5 setting) does not select a sample
    df.loc[(df["variant"] == "rob-2ms") & (df["sample"] == 5), "tv_per_s"] = 1.0
    assert periods.selected_samples(df, VARIANTS, BOUND) == [0, 1, 2, 3, 9]


def test_box_rows_count_chatter_and_lost_with_wilson_intervals():
    df = frame()
    rows = {(r["law"], r["setting"]): r for r in periods.box_rows(df, VARIANTS, BOUND, [0, 1, 2, 3, 9])}
    lit05, lit1 = rows[("lit", "0.5ms")], rows[("lit", "1ms")]
    assert (lit05["runs"], lit05["chatter"], lit1["chatter"]) == (5, 2, 4)
    assert (lit1["chatter_low"], lit1["chatter_high"]) == pytest.approx(wilson(4, 5))
    assert lit1["lost"] == 1 and rows[("rob", "2ms")]["chatter"] == 0
    # the median IAE over the samples the law holds in every setting (sample 9 is lost): 0, 1, 2, 3
    assert lit1["n_held_every_setting"] == 4
    assert lit1["IAE_p50_held"] == pytest.approx(np.median([0.30, 0.31, 0.32, 0.33]))


def test_period_rows_and_the_figure(tmp_path):
    df = frame()
    nominal = periods.period_rows(df, VARIANTS, BOUND, sample=9)
    assert [r["lost"] for r in nominal] == [True] * len(VARIANTS)
    assert nominal[0]["law"] == "lit" and nominal[0]["tv_per_s"] == pytest.approx(math.radians(0.2))
    box = periods.box_rows(df, VARIANTS, BOUND, [0, 1, 2, 3, 9])
    path = periods.fig_sample_period(periods.period_rows(df, VARIANTS, BOUND, sample=0), box, 5, tmp_path / "p.png")
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_the_figure_has_one_count_panel_per_law_and_units_on_every_axis(tmp_path, monkeypatch):
    from auvcosim.campaign import report

    saved = []
    monkeypatch.setattr(report, "_save", lambda fig, path: saved.append(fig) or path)
    df = frame()
    box = periods.box_rows(df, VARIANTS, BOUND, [0, 1, 2, 3, 9])
    periods.fig_sample_period(periods.period_rows(df, VARIANTS, BOUND, sample=0), box, 5, tmp_path / "p.png")
    (fig,) = saved
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 3 + len(periods.laws(VARIANTS))  # nominal IAE, nominal TV, box IAE; a panel per law
    assert [ax.get_title() for ax in shown[3:]] == periods.laws(VARIANTS)
    for ax in shown:
        assert ax.get_xlabel() == "controller sample period T [ms]"
        assert ax.get_ylabel().endswith("]") and "[" in ax.get_ylabel(), ax.get_ylabel()
    assert all(ax.get_yscale() == "log" for ax in shown[:3])  # values that span decades
    assert all(ax.get_ylim() == pytest.approx((-0.04, 1.04)) for ax in shown[3:])  # fractions of the samples
    # the chattering fractions of `lit` at T = 0.5, 1, 2 ms: 2, 4 and 4 of the 5 samples
    lines = shown[3].get_lines()
    assert any(np.allclose(line.get_ydata(), [0.4, 0.8, 0.8]) for line in lines)
