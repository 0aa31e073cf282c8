"""Every number that docs/robustness.md (sections (b) Sobol, (c) sample period, (d) phi x k, the intro
and Method) and docs/results.md quote from those studies, recomputed from the shipped study data
(docs/studies/<study>/) and formatted as the docs print it: each quoted string must appear in the docs.

``python tests/campaign/test_numbers_sensitivity.py`` prints the strings (to write the docs from).
"""

from __future__ import annotations

import json
import math
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "docs" / "studies"
DOCS = (ROOT / "docs" / "robustness.md", ROOT / "docs" / "results.md")
DEG = 180.0 / math.pi


def g(x: float, digits: int = 4) -> str:
    """``digits`` significant digits, no exponent below 1e5 (the docs' number format)."""
    x = float(x)
    if x == 0:
        return "0"
    if abs(x) >= 10 ** (digits - 1):
        return f"{x:.0f}"
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(x))))
    return f"{x:.{decimals}f}"


def pct(x: float, digits: int = 3) -> str:
    return g(100.0 * x, digits) + " %"


def interval(lo: float, hi: float, digits: int = 2) -> str:
    return f"[{g(lo, digits)}, {g(hi, digits)}]"


@cache
def study(name: str) -> tuple[pd.DataFrame, dict]:
    meta = json.loads((STUDIES / name / "study.json").read_text("utf-8"))
    return pd.read_parquet(STUDIES / name / "results.parquet"), meta


def csv(name: str, table: str) -> pd.DataFrame:
    return pd.read_csv(STUDIES / name / table)


def docs_text() -> str:
    return "\n".join(p.read_text("utf-8") for p in DOCS)


# --------------------------------------------------------------------------- (c) sample period

LAW_NAMES = {
    "pid": "PID (`C-pid`)",
    "asmc-sgn-literal": "ASMC sgn literal (`C-asmc-literal-sgn`)",
    "asmc-bl-literal": "ASMC bl literal (`C-asmc-literal-bl`)",
    "asmc-bl-robust": "ASMC bl robust (`C-asmc-robust-bl`)",
    "asmc-do-aw-bl-literal": "ASMC + observer + AW bl literal (`C-asmc-do-aw-literal-bl`)",
    "asmc-do-aw-bl-robust": "ASMC + observer + AW bl robust (`C-asmc-do-aw-robust-bl`)",
}


def nominal_period_quotes() -> list[str]:
    from auvcosim.campaign import periods

    df, meta = study("sample-period")
    variants = meta["manifest"]["variants"]
    rows = periods.period_rows(df, variants, meta["manifest"]["spec"]["metrics"]["error_bound"])
    order = periods.setting_names(variants)
    out = []
    for law in periods.laws(variants):
        mine = {r["setting"]: r for r in rows if r["law"] == law}
        cells = []
        for key, fmt in (("IAE", lambda x: g(x * DEG)), ("tv_per_s", lambda x: g(x * DEG, 3)),
                         ("sat_fraction", lambda x: g(x * 200.0, 2))):  # fmt: skip
            plain = " / ".join(fmt(mine[s][key]) for s in order[:-1])
            cells.append(f"{plain} ({fmt(mine[order[-1]][key])})")
        out.append(f"| {LAW_NAMES[law]} | " + " | ".join(cells) + " |")
    by = {(r["law"], r["setting"]): r for r in rows}
    sgn = by[("asmc-sgn-literal", "2ms")]["IAE"] / by[("asmc-sgn-literal", "0.25ms")]["IAE"]
    out.append(f"x{g(sgn, 2)} from 0.25 to 2 ms")
    step = max(abs(by[(law, periods.REFERENCE)]["IAE"] / by[(law, "1ms")]["IAE"] - 1.0)
               for law in ("asmc-bl-literal", "asmc-bl-robust", "asmc-do-aw-bl-robust"))  # fmt: skip
    out.append(f"moves their IAE by at most {pct(step, 2)}")
    lit = {k[1]: r for k, r in by.items() if k[0] == "asmc-do-aw-bl-literal"}
    tv = {k: g(r["tv_per_s"] * DEG, 3) for k, r in lit.items()}
    out.append(f"(TV {tv['1ms']} deg/s, {tv[periods.REFERENCE]} in the Section 5 setting, against {tv['0.25ms']} at"
               " 0.25 and 0.5 ms)")  # fmt: skip
    assert g(lit["0.25ms"]["tv_per_s"] * DEG, 3) == g(lit["0.5ms"]["tv_per_s"] * DEG, 3)
    out.append(f"({g(lit['2ms']['sat_fraction'] * 200.0, 2)} s of 200 s, b_hat drifting to"
               f" {g(lit['2ms']['b_hat_final'], 3)} s^2 against {g(lit['0.25ms']['b_hat_final'], 3)})")  # fmt: skip
    # spreads quoted in the text: IAE range over T relative to its mean, per converged law
    spreads = []
    for law in ("asmc-bl-literal", "asmc-bl-robust", "asmc-do-aw-bl-robust"):
        iae = np.array([r["IAE"] for r in rows if r["law"] == law and r["setting"] != periods.REFERENCE])
        spreads.append(np.ptp(iae) / iae.mean())
        out.append(f"`{law}` IAE within {pct(spreads[-1], 2)}")
    out.append(f"(IAE within {pct(max(spreads), 2)}")  # results.md
    sgn_iae = " / ".join(g(by[("asmc-sgn-literal", t)]["IAE"] * DEG) for t in order[:-1])
    out.append(f"{sgn_iae} deg*s at T = 0.25 / 0.5 / 1 / 2 ms")  # results.md
    return out


# --------------------------------------------------------------------------- (d) phi x k


def phik_quotes() -> list[str]:
    df, _ = study("boundary-layer-grid")
    out = []
    for v in ("asmc-bl-robust", "asmc-do-aw-bl-robust"):
        d = df[df["variant"] == v]
        iae, tv = d["IAE"].to_numpy() * DEG, d["tv_per_s"].to_numpy() * DEG
        lo, hi = d.iloc[int(np.argmin(iae))], d.iloc[int(np.argmax(iae))]
        out.append(f"`{v}`: IAE {g(iae.min())} deg*s (phi {g(lo['controller.phi'] * DEG, 3)} deg/s, k "
                   f"{g(lo['controller.k'] * DEG, 4)} deg/s2) to {g(iae.max())} (phi {g(hi['controller.phi'] * DEG, 4)}"
                   f" deg/s, k {g(hi['controller.k'] * DEG, 3)} deg/s2)")  # fmt: skip
        if v == "asmc-bl-robust":
            out.append(f"up to {pct(1.0 - iae.min() / iae.max(), 2)} less IAE than the widest layer")
        smooth = tv[tv < 1.0]
        out.append(f"`{v}`: TV {g(smooth.min(), 3)} to {g(smooth.max(), 3)} deg/s in {len(smooth)} of {len(tv)} cells")
    a = df[df["variant"] == "asmc-bl-robust"].set_index("sample")["IAE"].to_numpy()
    b = df[df["variant"] == "asmc-do-aw-bl-robust"].set_index("sample")["IAE"].to_numpy()
    out.append(f"worse in {int((b > a).sum())} of {len(a)} cells (median {g(np.median(b - a) * DEG, 3)} deg*s)")
    d = df[df["variant"] == "asmc-do-aw-bl-robust"]
    top = d.iloc[int(np.argmax(d["tv_per_s"].to_numpy()))]
    out.append(f"TV {g(top['tv_per_s'] * DEG, 3)} deg/s at phi {g(top['controller.phi'] * DEG, 3)} deg/s, k "
               f"{g(top['controller.k'] * DEG, 4)} deg/s2")  # fmt: skip
    return out


def box_period_quotes() -> list[str]:
    """The 96-sample study (three boundary-layer laws, plant at 0.5 ms): the rule's choice of samples and
    the counts over all 96, which the 27-sample study of the six laws cannot give."""
    from auvcosim.campaign import periods

    df, meta = study("sample-period-box")
    variants = meta["manifest"]["variants"]
    bound = meta["manifest"]["spec"]["metrics"]["error_bound"]
    chosen = periods.selected_samples(df, variants, bound)
    n_all = meta["manifest"]["n_samples"]
    out = [f"selects {len(chosen)} of the {n_all} samples"]
    ref = df[df["variant"].str.endswith(periods.REFERENCE)]
    from auvcosim.campaign.report import held_mask

    lost_every = ref.assign(_lost=~held_mask(ref, bound)).groupby("sample")["_lost"].all()
    out.append(f"{int(lost_every.sum())} lost by every law")
    lit = "asmc-bl-literal"
    ref_chatter = ref[(ref["variant"] == f"{lit}-{periods.REFERENCE}")
                      & (ref["tv_per_s"] > periods.CHATTER_TV)]["sample"]  # fmt: skip
    only = set(ref_chatter) - set(lost_every[lost_every].index)
    out.append(f"the other {len(chosen) - int(lost_every.sum())}\nchatter with the literal law only")
    assert set(chosen) == only | set(lost_every[lost_every].index)
    order = periods.setting_names(variants)
    rows = periods.box_rows(df, variants, bound, list(range(n_all)))
    for law in periods.laws(variants):
        mine = {r["setting"]: r for r in rows if r["law"] == law}
        cells = [f"{mine[s]['chatter']} {interval(mine[s]['chatter_low'], mine[s]['chatter_high'])}" for s in order]
        lost = " / ".join(str(mine[s]["lost"]) for s in order)
        out.append(f"| {LAW_NAMES[law]} | all ({n_all}) | " + " / ".join(cells) + f" | {lost} |")
    allrows = {(r["law"], r["setting"]): r for r in rows}
    out.append(f"{allrows[(lit, periods.REFERENCE)]['chatter']} of {n_all} in the Section 5 setting and"
               f" {allrows[(lit, '1ms')]['chatter']} of {n_all} at T = 1 ms")  # fmt: skip
    a05 = allrows[(lit, "0.5ms")]
    out.append(f"{a05['chatter']} of {n_all} {interval(a05['chatter_low'], a05['chatter_high'])} at 0.5 ms and"
               f" {allrows[(lit, '2ms')]['chatter']} of {n_all} at 2 ms")  # fmt: skip
    out.append(f"at 2 ms the robust laws chatter on {allrows[('asmc-bl-robust', '2ms')]['chatter']} and"
               f" {allrows[('asmc-do-aw-bl-robust', '2ms')]['chatter']} of the {n_all} plants")  # fmt: skip
    # outside the 27 samples no law chatters or is lost at 1 ms: what the 27-sample study leaves out
    rest = [s for s in range(n_all) if s not in chosen]
    for r in periods.box_rows(df, variants, bound, rest):
        if r["setting"] in ("1ms", periods.REFERENCE, "0.5ms"):
            assert r["chatter"] == 0 and r["lost"] == 0, r
    out.append(f"On the other {len(rest)} samples no law chatters or is lost at T = 0.5 or 1 ms")
    # convergence per plant over all 96: IAE at 1 ms against 0.5 ms (the same 0.5 ms plant step)
    for law in periods.laws(variants):
        k, total, largest, (lo, hi) = _within(df, law, "0.5ms", "1ms", bound, range(n_all))
        out.append(f"`{law}`: IAE at 1 ms within 1 % of 0.5 ms on {k} of {total} held plants"
                   f" (off by more on {total - k}, 95 % {interval(lo, hi)}; largest {pct(largest, 2)})")  # fmt: skip
    return out


def _count(r: dict, key: str) -> str:
    return f"{r[key]} {interval(r[key + '_low'], r[key + '_high'])}"


def _within(df, law: str, a: str, b: str, bound: float, samples) -> tuple[int, int, float, tuple[float, float]]:
    """Over the samples the law holds in settings ``a`` and ``b``: how many have IAE in ``b`` within 1 % of
    IAE in ``a``, out of how many, the largest relative difference, and the 95 % Wilson interval of the
    fraction off by more."""
    from auvcosim.campaign.report import held_mask, wilson

    x = df[(df["variant"] == f"{law}-{a}") & df["sample"].isin(samples)].set_index("sample").sort_index()
    y = df[(df["variant"] == f"{law}-{b}") & df["sample"].isin(samples)].set_index("sample").sort_index()
    assert list(x.index) == list(y.index)
    ok = held_mask(x.reset_index(), bound) & held_mask(y.reset_index(), bound)
    rel = np.abs(y["IAE"].to_numpy()[ok] / x["IAE"].to_numpy()[ok] - 1.0)
    off = int((rel > 0.01).sum())
    return len(rel) - off, len(rel), float(rel.max()), wilson(off, len(rel))


def fine_box_quotes() -> list[str]:
    """The six laws on the 27 selected box samples at T = 0.25 .. 2 ms, the plant at 0.25 ms for every T."""
    from auvcosim.campaign import periods
    from auvcosim.campaign.spec import run_samples

    df, meta = study("sample-period-box-fine")
    m = meta["manifest"]
    variants, bound = m["variants"], m["spec"]["metrics"]["error_bound"]
    chosen = run_samples(m)
    n = len(chosen)
    order = periods.setting_names(variants)
    assert order == ["0.25ms", "0.5ms", "1ms", "2ms", periods.REFERENCE]
    rows = periods.box_rows(df, variants, bound, chosen)
    by = {(r["law"], r["setting"]): r for r in rows}
    lawnames = periods.laws(variants)
    out = [f"{meta['runs']} runs", f"{n} samples x {len(lawnames)} laws x {len(order)} settings"]
    for law in lawnames:
        chat = " / ".join(_count(by[(law, s)], "chatter") for s in order)
        lost = {_count(by[(law, s)], "lost") for s in order}
        lost_text = (
            f"{lost.pop()} at each" if len(lost) == 1 else " / ".join(_count(by[(law, s)], "lost") for s in order)
        )
        out.append(f"| {LAW_NAMES[law]} | {chat} | {lost_text} |")
    # the lost samples: the same for every law and setting
    from auvcosim.campaign.report import held_mask

    lost_sets = {v: frozenset(df[(df["variant"] == v) & ~held_mask(df, bound)]["sample"]) for v in variants}
    assert len(set(lost_sets.values())) == 1
    lost = sorted(next(iter(lost_sets.values())))
    out.append(f"the same {len(lost)} samples ({', '.join(map(str, lost))}) are lost by every law at every T")
    lit = "asmc-bl-literal"
    lit25 = by[(lit, "0.25ms")]
    chat25 = sorted(df[(df["variant"] == f"{lit}-0.25ms") & (df["tv_per_s"] > periods.CHATTER_TV)]["sample"])
    out.append(f"at T = 0.25 ms the literal law still chatters on {lit25['chatter']} of the {n} samples"
               f" {interval(lit25['chatter_low'], lit25['chatter_high'])} (samples"
               f" {', '.join(map(str, chat25))})")  # fmt: skip
    assert set(chat25) <= set(lost)  # only on the lost plants
    held = [x for x in chosen if x not in lost]
    for law in ("asmc-bl-literal", "asmc-do-aw-bl-literal"):
        held_rows = {r["setting"]: r for r in periods.box_rows(df, variants, bound, held) if r["law"] == law}
        on = sorted(df[(df["variant"] == f"{law}-0.25ms") & df["sample"].isin(held)
                       & (df["tv_per_s"] > periods.CHATTER_TV)]["sample"])  # fmt: skip
        out.append(f"`{law}` chatters at T = 0.25 ms on {_count(held_rows['0.25ms'], 'chatter')} of the {len(held)}"
                   f" held samples" + (f" (sample {', '.join(map(str, on))})" if on else ""))  # fmt: skip
    out.append(f"on {by[('asmc-do-aw-bl-literal', '0.5ms')]['chatter']} of the {n} at 0.5 ms")
    tv = df[(df["variant"] == f"{lit}-0.25ms") & df["sample"].isin(chat25)]["tv_per_s"].to_numpy() * DEG
    out.append(f"TV {g(tv.min(), 3)} deg/s" if len(tv) == 1 else f"TV {g(tv.min(), 3)} to {g(tv.max(), 3)} deg/s")
    # IAE convergence per law: 1 ms and 0.5 ms against 0.25 ms, the Section 5 setting against 1 ms
    for law in lawnames:
        for a, b in (("0.25ms", "0.5ms"), ("0.25ms", "1ms")):
            k, total, largest, (lo, hi) = _within(df, law, a, b, bound, chosen)
            out.append(f"| {LAW_NAMES[law]} | {b.removesuffix('ms')} ms | {k} of {total} | "
                       f"{interval(lo, hi)} | {pct(largest, 2)} |")  # fmt: skip
    conv = {(law, b): _within(df, law, "0.25ms", b, bound, chosen) for law in lawnames for b in ("0.5ms", "1ms")}
    smooth_laws = ("pid", "asmc-bl-robust", "asmc-do-aw-bl-robust")
    at05 = max(conv[(law, "0.5ms")][2] for law in smooth_laws)
    k1 = {conv[(law, "1ms")][:2] for law in smooth_laws if law != "pid"}
    assert len(k1) == 1
    k, total = k1.pop()
    at1 = max(conv[(law, "1ms")][2] for law in smooth_laws)
    out.append(f"converged at 0.5 ms to {pct(at05, 2)} and at 1 ms to 1 % on {k} of {total} held plants"
               f" (to {pct(at1, 2)} on all)")  # fmt: skip
    lits = [conv[(law, "1ms")][0] for law in ("asmc-bl-literal", "asmc-do-aw-bl-literal")]
    out.append(f"not converged at 1 ms ({lits[0]} and {lits[1]} of {total} within 1 %)")
    out.append(f"each sample's IAE within {pct(conv[('pid', '1ms')][2], 2)} of its 0.25 ms value at 1 ms")
    out.append(f"and at 2 ms on {by[('asmc-bl-robust', '2ms')]['chatter']} and"
               f" {by[('asmc-do-aw-bl-robust', '2ms')]['chatter']} of the {n}")  # fmt: skip
    # the plant step: T = 1 ms with the plant at 1 ms (Section 5) against 0.25 ms
    same = [law for law in lawnames if by[(law, "1ms")]["chatter"] == by[(law, periods.REFERENCE)]["chatter"]]
    assert same == lawnames
    smooth = [law for law in lawnames if by[(law, "1ms")]["chatter"] <= 1]
    worst = max(_within(df, law, "1ms", periods.REFERENCE, bound, chosen)[2] for law in smooth
                if law in ("pid", "asmc-bl-robust", "asmc-do-aw-bl-robust"))  # fmt: skip
    out.append(f"moves the IAE of PID and the two robust laws by at most {pct(worst, 2)}")
    # the sgn law: its rudder moves about the same angle per sample at every T; IAE grows with T
    sgn = "asmc-sgn-literal"
    per_sample = []
    for s in order[:-1]:
        x = df[df["variant"] == f"{sgn}-{s}"]
        per_sample.append(np.median(x["tv_per_s"].to_numpy() * DEG * float(s.removesuffix("ms")) * 1e-3))
    out.append(f"{g(min(per_sample), 3)} to {g(max(per_sample), 3)} deg per sample")
    out.append(f"its TV is about {g(float(np.median(per_sample)), 2)} deg / T")
    iae = [by[(sgn, s)]["IAE_p50_held"] * DEG for s in order[:-1]]
    out.append(f"median IAE {' / '.join(g(x) for x in iae)} deg*s at T = 0.25 / 0.5 / 1 / 2 ms")
    pid = [by[("pid", s)]["IAE_p50_held"] * DEG for s in order]
    out.append(f"PID: median IAE {' / '.join(g(x) for x in pid[:-1])} ({g(pid[-1])}) deg*s")
    # against the 96-sample study on the same samples: the plant step at T = 0.5 ms
    old, old_meta = study("sample-period-box")
    old_rows = {(r["law"], r["setting"]): r
                for r in periods.box_rows(old, old_meta["manifest"]["variants"], bound, chosen)}  # fmt: skip
    for law in ("asmc-bl-literal", "asmc-bl-robust", "asmc-do-aw-bl-robust"):
        out.append(f"`{law}`: {by[(law, '0.5ms')]['chatter']} with the plant at 0.25 ms,"
                   f" {old_rows[(law, '0.5ms')]['chatter']} with the plant at 0.5 ms")  # fmt: skip
    return out


def test_the_fine_box_study_runs_the_samples_the_rule_picks_from_the_96_sample_study():
    from auvcosim.campaign import load_spec, periods

    old, meta = study("sample-period-box")
    rule = periods.selected_samples(
        old, meta["manifest"]["variants"], meta["manifest"]["spec"]["metrics"]["error_bound"]
    )
    spec = load_spec(ROOT / "campaigns" / "sample-period-box-fine.toml")
    assert spec.design.run_samples() == rule
    # the same table as the 96-sample study's: same box, seed and size
    assert study("sample-period-box-fine")[1]["samples_sha256"] == meta["samples_sha256"]
    # the six laws of the nominal study
    nominal = study("sample-period")[1]["manifest"]["variants"]
    assert periods.laws([v.name for v in spec.variants]) == periods.laws(nominal)


# --------------------------------------------------------------------------- (b) Sobol

PARAM_NAMES = {
    "plant.c1": "c1",
    "plant.c2": "c2",
    "plant.c3": "c3",
    "actuator.b_l": "b_l",
    "actuator.b_r": "b_r",
    "actuator.m_l": "m_l",
    "actuator.m_r": "m_r",
    "plant.disturbance_scale": "disturbance scale",
    "plant.psi0": "psi0",
}


def pm(value: float, conf: float) -> str:
    return f"{value:.3f} +- {conf:.3f}"


def sobol_quotes() -> list[str]:
    from auvcosim.campaign import load_spec, sample_table
    from auvcosim.campaign.report import wilson

    df, meta = study("heading-sobol")
    sob = csv("heading-sobol", "sobol.csv")
    sob = sob[sob["metric"] == "IAE"].set_index("parameter")
    given = csv("heading-sobol", "sensitivity.csv")
    given = given[given["metric"] == "IAE"]
    conv = csv("heading-sobol", "sobol-convergence.csv")
    conv = conv[conv["metric"] == "IAE"]
    n_runs = len(df)
    lost = int((df["max_abs_e_steady"] > meta["manifest"]["spec"]["metrics"]["error_bound"]).sum())
    not_ok = int((df["status"] != "ok").sum())
    lo, hi = wilson(lost + not_ok, n_runs)
    out = [f"{n_runs} runs", f"{not_ok} failed and {lost} lost (95 % interval {interval(lo, hi, 2)})"]
    # the holdable box: the authority test at its worst corner (spec ranges: c2 high, c3 low, scale high)
    from auvcosim.campaign.authority import authority, max_disturbance
    from auvcosim.models.actuator import ActuatorParams
    from auvcosim.models.heading import HeadingParams

    spec = meta["manifest"]["spec"]["parameters"]
    hp, dm = HeadingParams(), ActuatorParams().delta_max
    need = spec["plant.disturbance_scale"]["high"] * max_disturbance(0.0, 200.0, 1e-3)

    def margin(c3_factor):
        return authority(hp.c2 * spec["plant.c2"]["high"], hp.c3 * c3_factor, hp.c5, hp.c6, dm) / need

    corner = authority(hp.c2 * spec["plant.c2"]["high"], hp.c3 * spec["plant.c3"]["low"], hp.c5, hp.c6, dm)
    out.append(f"(c3 - c2 c6/c5) delta_max = {g(corner, 3)} rad/s^2 against scale max abs(d) = {g(need, 3)},"
               f" a margin of {g(corner / need, 3)}")  # fmt: skip
    out.append(f"(at c3 x0.68 the margin is {g(margin(0.68), 3)}, below x0.65 the corner's rudder")
    assert margin(0.65) < 1.0 < margin(0.68)
    iae = df["IAE"].to_numpy() * DEG
    out.append(f"IAE {g(iae.min(), 3)} to {g(iae.max(), 3)} deg*s (median {g(np.median(iae), 3)})")
    for p, name in PARAM_NAMES.items():
        r = sob.loc[p]
        gd = {row["index"]: row for _, row in given[given["parameter"] == p].iterrows()}
        out.append(f"| {name} | {pm(r['S1'], r['S1_conf'])} | {pm(r['ST'], r['ST_conf'])} | "
                   f"{pm(gd['delta']['value'], gd['delta']['conf'])} | "
                   f"{pm(gd['S1 (RBD-FAST)']['value'], gd['S1 (RBD-FAST)']['conf'])} |")  # fmt: skip
    widths = pd.concat([sob["S1_conf"].rename("w").to_frame().assign(k="S1"),
                        sob["ST_conf"].rename("w").to_frame().assign(k="ST")])  # fmt: skip
    top = widths["w"].idxmax(), widths.loc[widths["w"] == widths["w"].max(), "k"].iloc[0]
    out.append(f"largest half-width {widths['w'].max():.3f} ({top[1]} of {PARAM_NAMES[top[0]]})")
    biggest = sob["ST"].idxmax()
    best = sob.loc[biggest]
    out.append(f"largest index ST of {PARAM_NAMES[biggest]} = {pm(best['ST'], best['ST_conf'])}")
    for n in sorted(set(conv["N"])):
        part = conv[conv["N"] == n]
        w = max(part["S1_conf"].max(), part["ST_conf"].max())
        if n in (32, 256, 1024, 2048):
            out.append(f"N = {n}: {w:.3f}")
    out.append(f"(sums: S1 {sob['S1'].sum():.2f}, ST {sob['ST'].sum():.2f})")
    out.append(f"then c3\n  (ST {sob.loc['plant.c3', 'ST']:.3f})")
    out.append(f"holdable box c3 has ST {sob.loc['plant.c3', 'ST']:.3f} and c2 {sob.loc['plant.c2', 'ST']:.3f}")
    screened = ["plant.c1", "plant.c2", "actuator.b_r", "actuator.m_l", "actuator.m_r"]
    assert (sob.loc[screened, "ST"] + sob.loc[screened, "ST_conf"] < 0.005).all()  # "ST below 0.005"
    second = sob.loc[["actuator.b_l", "plant.disturbance_scale"]]
    assert ((second["ST"] >= 0.06) & (second["ST"] < 0.07)).all()  # "each with ST 0.06 to 0.07"
    assert abs(second["ST"].diff().iloc[-1]) < second["ST_conf"].sum()  # "intervals that overlap"
    others = given[given["parameter"] != "plant.psi0"]
    d = others[others["index"] == "delta"]["value"]
    rbd = others[others["index"] == "S1 (RBD-FAST)"]["conf"]
    out.append(f"delta sits at {d.min():.2f} to {d.max():.2f} for every other parameter")
    out.append(f"RBD-FAST's intervals of +-{rbd.min():.2f} to +-{rbd.max():.2f}")
    n_given = int(given["n"].iloc[0])
    out.append(f"{n_given} A and B rows")
    # effects in words, from the Saltelli pairs (rows A and AB_j differ in parameter j only): the
    # least-squares slope of the IAE change on the parameter change over the N pairs, times the range
    table = sample_table(load_spec(ROOT / "campaigns" / "heading-sobol.toml"))
    per = len(table.names) + 2
    y = df.set_index("sample")["IAE"].to_numpy() * DEG
    a_rows = np.arange(0, len(y), per)
    assert len(table) == len(y)
    for p, factor in (("actuator.b_l", DEG), ("plant.disturbance_scale", 1.0)):
        j = table.names.index(p)
        x = table.values[j] * factor
        dx, dy = x[a_rows + 1 + j] - x[a_rows], y[a_rows + 1 + j] - y[a_rows]
        slope = float(dx @ dy / (dx @ dx))
        span = float(x.max() - x.min())
        out.append(f"{PARAM_NAMES[p]}: {g(slope * span, 2)} deg*s over its range"
                   f" ({pct(slope * span / np.median(y), 2)} of the median IAE)")  # fmt: skip
    psi0 = np.abs(table.values[table.names.index("plant.psi0")] * DEG)
    far, near = y[psi0 > 24.0].mean(), y[psi0 < 6.0].mean()
    out.append(f"mean IAE {g(far, 3)} deg*s with abs(psi0) > 24 deg against {g(near, 3)} with abs(psi0) < 6 deg")
    return out


def intro_quotes() -> list[str]:
    """The sizes of the studies table (runs from each study.json, N and D from the Sobol design)."""
    _, sobol = study("heading-sobol")
    d = len(sobol["manifest"]["parameters"])
    n = sobol["runs"] // (d + 2)
    out = [f"Saltelli, N = {n}, D = {d}, over the holdable box | {sobol['runs']} |"]
    runs = " + ".join(
        str(study(n)[1]["runs"]) for n in ("sample-period", "sample-period-box", "sample-period-box-fine")
    )
    out.append(f"| {runs} |")
    out.append(f"grid 5 x 5 x 2 laws, nominal plant | {study('boundary-layer-grid')[1]['runs']} |")
    return out


SECTIONS = {
    "intro": intro_quotes,
    "(b) Sobol": sobol_quotes,
    "(c) nominal": nominal_period_quotes,
    "(c) box": box_period_quotes,
    "(c) box, six laws": fine_box_quotes,
    "(d) phi x k": phik_quotes,
}


@pytest.mark.parametrize("section", list(SECTIONS))
def test_every_quoted_number_is_recomputed_from_the_shipped_data(section):
    text = docs_text()
    missing = [q for q in SECTIONS[section]() if q not in text]
    assert not missing, "\n".join(missing)


def test_number_format():
    assert [g(114.5746), g(0.09249, 3), g(90420.4, 3), g(12.1749), g(0.0)] == ["114.6", "0.0925", "90420", "12.17", "0"]
    assert pct(0.9608, 3) == "96.1 %" and interval(0.2, 0.3812) == "[0.20, 0.38]"


if __name__ == "__main__":
    for name, fn in SECTIONS.items():
        if len(sys.argv) > 1 and name not in sys.argv[1:]:
            continue
        print(f"## {name}")
        for q in fn():
            print(q)
