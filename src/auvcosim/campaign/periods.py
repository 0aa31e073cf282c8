"""Sample-period studies: the laws of a campaign at several controller sample periods T.

The variants of ``campaigns/sample-period.toml``, ``sample-period-box.toml`` and
``sample-period-box-fine.toml`` are named ``<law>-<T>ms`` (controller sample period T, master and
plant at the campaign's step, the same for every T) and ``<law>-1ms-h1ms`` (the Section 5 setting:
master, plant and controller at 1 ms).
:func:`settings` reads those names; :func:`period_rows` gives per law and setting the metrics of one
sample (the nominal plant) and :func:`box_rows` the counts over a set of box samples: how many
chatter (rudder TV above :data:`CHATTER_TV`), how many are lost (:func:`auvcosim.campaign.report.held_mask`'s
rule), with their Wilson intervals, and the median IAE over the samples held in every setting.
:func:`selected_samples` is the rule that picks the box samples to look at: those where some law
chatters or is lost in the Section 5 setting (``campaigns/sample-period-box-fine.toml`` runs the six laws
on the samples it picks). :func:`fig_sample_period` draws the nominal and the box results.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: rudder total variation per second above which a run chatters [rad/s]: 1 deg/s, assumed; the smooth
#: laws stay at 0.03-0.4 deg/s on the heading box, the chattering runs of the literal law at 10-1e4 deg/s
CHATTER_TV = math.radians(1.0)
REFERENCE = "1ms-h1ms"  # the Section 5 setting: master, plant and controller at 1 ms

_NAME = re.compile(r"(?P<law>.+)-(?P<setting>(?:\d+(?:\.\d+)?ms)(?:-h1ms)?)")


@dataclass(frozen=True)
class Setting:
    """One variant of a sample-period study."""

    variant: str
    law: str
    setting: str  # "0.25ms", ..., or REFERENCE
    period: float  # s: the controller's sample period T


def settings(variants) -> list[Setting]:
    """The :class:`Setting` of each variant name; ValueError naming a name that is not ``<law>-<T>ms``."""
    out = []
    for v in variants:
        m = _NAME.fullmatch(v)
        if not m:
            raise ValueError(f"variant {v!r} is not named <law>-<T>ms or <law>-{REFERENCE}")
        setting = m.group("setting")
        period = float(setting.split("ms")[0]) * 1e-3
        out.append(Setting(v, m.group("law"), setting, period))
    return out


def laws(variants) -> list[str]:
    """The laws in the order of their first variant."""
    return list(dict.fromkeys(s.law for s in settings(variants)))


def setting_names(variants) -> list[str]:
    """The settings, the sample periods in increasing order and the reference last."""
    names = {s.setting: s.period for s in settings(variants)}
    plain = sorted((n for n in names if n != REFERENCE), key=lambda n: names[n])
    return plain + ([REFERENCE] if REFERENCE in names else [])


def period_rows(df, variants, error_bound: float | None, sample: int = 0) -> list[dict]:
    """Per law and setting, the metrics of ``sample`` (SI): IAE, rudder TV per second, the fraction of
    time at the stop, b_hat at the end (where recorded), status and whether the run is lost."""
    from .report import held_mask

    d = df[df["sample"] == sample].assign(_held=held_mask(df[df["sample"] == sample], error_bound))
    by = {r["variant"]: r for r in d.to_dict("records")}
    rows = []
    for s in settings(variants):
        r = by[s.variant]
        rows.append({"law": s.law, "setting": s.setting, "T_s": s.period, "status": r["status"],
                     "lost": r["status"] == "ok" and not r["_held"], "IAE": r["IAE"], "tv_per_s": r["tv_per_s"],
                     "sat_fraction": r["sat_fraction"],
                     "b_hat_final": r.get("final.controller.b_hat", math.nan)})  # fmt: skip
    return rows


def selected_samples(df, variants, error_bound: float | None) -> list[int]:
    """The box samples where, in the Section 5 setting (:data:`REFERENCE`), some law chatters (TV per
    second above :data:`CHATTER_TV`) or does not hold (lost or not ok)."""
    from .report import held_mask

    ref = [s.variant for s in settings(variants) if s.setting == REFERENCE]
    d = df[df["variant"].isin(ref)]
    bad = ~held_mask(d, error_bound) | (d["tv_per_s"].to_numpy(float) > CHATTER_TV)
    return sorted(int(x) for x in set(d.loc[bad, "sample"]))


def box_rows(df, variants, error_bound: float | None, samples) -> list[dict]:
    """Per law and setting over ``samples``: runs, chattering runs (TV above :data:`CHATTER_TV`, ok runs),
    lost or not ok runs, each with its 95 % Wilson interval; and the median IAE [SI] over the samples
    that the law holds in every setting (the same plants for every T)."""
    from .report import held_mask, wilson

    samples = list(samples)
    d = df[df["sample"].isin(samples)]
    d = d.assign(_held=held_mask(d, error_bound))
    rows = []
    all_settings = settings(variants)
    for law in laws(variants):
        mine = [s for s in all_settings if s.law == law]
        held_all = set(samples)
        for s in mine:
            x = d[d["variant"] == s.variant]
            held_all &= set(x.loc[x["_held"], "sample"])
        for s in mine:
            x = d[d["variant"] == s.variant]
            n = len(x)
            chatter = int(((x["status"] == "ok") & (x["tv_per_s"].to_numpy(float) > CHATTER_TV)).sum())
            lost = int((~x["_held"]).sum())
            iae = x[x["sample"].isin(held_all)]["IAE"].to_numpy(float)
            c_lo, c_hi = wilson(chatter, n)
            l_lo, l_hi = wilson(lost, n)
            rows.append({"law": law, "setting": s.setting, "T_s": s.period, "runs": n, "chatter": chatter,
                         "chatter_low": c_lo, "chatter_high": c_hi, "lost": lost, "lost_low": l_lo,
                         "lost_high": l_hi, "n_held_every_setting": len(held_all),
                         "IAE_p50_held": float(np.median(iae)) if len(iae) else math.nan})  # fmt: skip
    return rows


def fig_sample_period(nominal: list[dict], box: list[dict], n_box: int, path: Path) -> Path:
    """Top row: IAE and rudder TV against T on the nominal plant (one line per law, the Section 5
    setting as an open marker at 1 ms, both on log scales: the laws' values span decades) and the
    median IAE over the ``n_box`` box samples each law holds in every setting. Below, one panel per
    law (their counts coincide): the fractions of the ``n_box`` box samples that chatter and that are
    lost against T, with their 95 % Wilson intervals."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    from .report import COLORS, _figure, _save

    lawnames = list(dict.fromkeys(r["law"] for r in nominal + box))
    ncols = 3
    nrows = 1 + math.ceil(len(lawnames) / ncols)
    fig, axes = _figure(nrows, ncols, (12.0, 3.3 * nrows + 0.6))
    fmt = FuncFormatter(lambda v, _: f"{v:g}")

    def periods_axis(ax):
        ax.set_xscale("log", base=2)
        ax.set_xticks([0.25, 0.5, 1, 2], ["0.25", "0.5", "1", "2"])
        ax.set_xlim(0.2, 2.5)
        ax.set_xlabel("controller sample period T [ms]", fontsize=9)
        ax.grid(True, lw=0.3, which="both")

    top = (
        (axes[0][0], nominal, "IAE", math.degrees(1.0), "IAE, nominal plant [deg*s]"),
        (axes[0][1], nominal, "tv_per_s", math.degrees(1.0), "rudder TV per second, nominal plant [deg/s]"),
        (axes[0][2], box, "IAE_p50_held", math.degrees(1.0), "median IAE, box samples held at every T [deg*s]"),
    )
    for ax, rows, key, factor, label in top:
        values = [r[key] * factor for r in rows if np.isfinite(r[key]) and r[key] > 0]
        for k, law in enumerate(lawnames):
            mine = [r for r in rows if r["law"] == law and np.isfinite(r[key])]
            plain = sorted((r for r in mine if r["setting"] != REFERENCE), key=lambda r: r["T_s"])
            ref = [r for r in mine if r["setting"] == REFERENCE]
            color = COLORS[k % len(COLORS)]
            ax.plot([r["T_s"] * 1e3 for r in plain], [r[key] * factor for r in plain], "o-", ms=4, lw=1.0,
                    color=color, label=law)  # fmt: skip
            if ref:
                ax.plot([ref[0]["T_s"] * 1e3], [ref[0][key] * factor], "s", ms=8, mfc="none", color=color)
        periods_axis(ax)
        ax.set_yscale("log")
        # within two decades, ticks at 1, 2, 3, 5 x 10^n so that the axis has numbers to read
        narrow = bool(values) and max(values) / min(values) < 100.0
        ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 3.0, 5.0) if narrow else (1.0,)))
        ax.yaxis.set_major_formatter(fmt)
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
        ax.set_ylabel(label, fontsize=9)
    handles, names = axes[0][0].get_legend_handles_labels()
    for k, law in enumerate(lawnames):
        ax = axes[1 + k // ncols][k % ncols]
        mine = [r for r in box if r["law"] == law]
        for key, marker, color, shift in (("chatter", "o", "#d62728", 0.97), ("lost", "D", "#1f77b4", 1.03)):
            plain = sorted((r for r in mine if r["setting"] != REFERENCE), key=lambda r: r["T_s"])
            ref = [r for r in mine if r["setting"] == REFERENCE]
            for group, style in ((plain, "-"), (ref, "none")):
                if not group:
                    continue
                x = [r["T_s"] * 1e3 * shift * (1.06 if group is ref else 1.0) for r in group]
                y = [r[key] / r["runs"] for r in group]
                err = [
                    [yy - r[f"{key}_low"] for yy, r in zip(y, group)],
                    [r[f"{key}_high"] - yy for yy, r in zip(y, group)],
                ]
                name = ("chattering" if key == "chatter" else "lost") if group is plain else None
                ax.errorbar(x, y, yerr=err, marker=marker, ms=5, lw=1.0, ls=style, capsize=2, color=color,
                            mfc="none" if group is ref else color, label=name)  # fmt: skip
        periods_axis(ax)
        ax.set_ylim(-0.04, 1.04)
        ax.set_title(law, fontsize=9)
        ax.set_ylabel(f"fraction of the {n_box} box samples [1]", fontsize=9)
        if k == 0:
            ax.legend(fontsize=7, loc="center left")
    for k in range(len(lawnames), ncols * (nrows - 1)):
        axes[1 + k // ncols][k % ncols].set_visible(False)
    height = fig.get_figheight()
    fig.suptitle("Sample period T, the plant step the same for every T (0.25 ms); open markers: the Section 5 "
                 "setting (master, plant and T at 1 ms)\nbars: 95 % Wilson intervals of the fractions over the "
                 f"{n_box} box samples", fontsize=10, y=1.0 - 0.1 / height, va="top")  # fmt: skip
    # the laws' legend in one row under the title, above the panels whose lines it names
    fig.legend(handles, names, loc="upper center", ncol=len(names), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 1.0 - 0.5 / height))  # fmt: skip
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.8 / height))
    return _save(fig, path)


def _read(study: Path):
    import json

    import pandas as pd

    meta = json.loads((study / "study.json").read_text("utf-8"))
    return pd.read_parquet(study / "results.parquet"), meta


def main(argv=None) -> None:
    """``python -m auvcosim.campaign.periods NOMINAL_STUDY BOX_STUDY OUT.png``: the figure of
    :func:`fig_sample_period` from two shipped studies (``docs/studies/sample-period`` and
    ``docs/studies/sample-period-box-fine``), the box counts over the box study's samples: those its
    ``design.only`` runs, or for a study of the whole table those :func:`selected_samples` picks."""
    import argparse

    from .spec import run_samples

    ap = argparse.ArgumentParser(prog="python -m auvcosim.campaign.periods", description=main.__doc__)
    ap.add_argument("nominal", type=Path)
    ap.add_argument("box", type=Path)
    ap.add_argument("out", type=Path)
    args = ap.parse_args(argv)
    try:
        df, meta = _read(args.nominal)
        bdf, bmeta = _read(args.box)
        bound = meta["manifest"]["spec"]["metrics"].get("error_bound")
        nominal = period_rows(df, meta["manifest"]["variants"], bound)
        bvariants = bmeta["manifest"]["variants"]
        bbound = bmeta["manifest"]["spec"]["metrics"].get("error_bound")
        if "only" in bmeta["manifest"]["spec"]["design"]:
            chosen = run_samples(bmeta["manifest"])
        else:
            chosen = selected_samples(bdf, bvariants, bbound)
        box = box_rows(bdf, bvariants, bbound, chosen)
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"auvcosim: error: {type(exc).__name__}: {exc}") from None
    print(fig_sample_period(nominal, box, len(chosen), args.out))


if __name__ == "__main__":
    main()
