"""The convergence rule of a tuning (the optimize design): has the best objective stopped improving?

The best candidate after generation ``g`` is the one of lowest objective among generations
1 .. g (:func:`auvcosim.campaign.optimize.history`'s ``best_objective``); its objective is
``statistic + lost_penalty * lost``. A tuning of ``G`` generations has *converged* at relative
tolerance ``tol`` over ``K`` generations when the best after generation ``G`` loses as many runs
as the best after ``G - K`` and its statistic is lower by at most ``tol`` times the latter's::

    lost_best(G) == lost_best(G - K)  and  S_best(G - K) - S_best(G) <= tol * |S_best(G - K)|

The statistic, not the objective, is compared: with runs not held the penalty (1e6) would hide
any change of the statistic from a relative tolerance. The optimizer's budget is raised
until a tuning meets the rule; ``docs/robustness.md`` states the tolerance and ``K`` it uses.

    python -m auvcosim.campaign.convergence docs/studies/<tuning>/history.csv --tolerance 1e-3 --generations 10

prints the rule's numbers for one shipped tuning and exits with 0 when it has converged, 1 when not
and 2 on bad input.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Convergence", "best_by_generation", "convergence", "main", "rank"]


@dataclass(frozen=True)
class Convergence:
    """The rule's numbers for one tuning."""

    generations: int  # G, the generations run
    window: int  # K
    tolerance: float
    best: float  # S_best(G), the statistic of the best candidate
    best_before: float  # S_best(G - K)
    lost: int  # lost_best(G), the runs the best candidate does not hold
    lost_before: int  # lost_best(G - K)
    relative_improvement: float  # (S_best(G - K) - S_best(G)) / |S_best(G - K)|
    last_improvement: int  # the last generation that lowered the best objective (1-based)
    converged: bool


def rank(row: dict) -> tuple[int, float]:
    """A candidate's place in the optimizer's order: runs not held, then the statistic (NaN when it holds none).

    The objective's two parts, ``statistic + lost_penalty * lost``, compared apart: ``history.csv``
    writes the objective to 10 significant digits, which with a penalty of 1e6 cannot tell apart
    statistics closer than 1e-3, while the statistic column keeps them."""
    stat = float(row["statistic"])
    return int(float(row["lost"])), stat if math.isfinite(stat) else math.inf


def best_by_generation(rows: list[dict]) -> list[dict]:
    """The best candidate (its ``objective``, ``statistic``, ``lost``) after each generation, from
    ``history.csv`` rows (``generation`` 0-based), in the order of :func:`rank`; the first of equal
    ones is kept."""
    if not rows:
        raise ValueError("no candidate in the history")
    per: dict[int, list[dict]] = {}
    for r in rows:
        per.setdefault(int(r["generation"]), []).append(r)
    if sorted(per) != list(range(len(per))):
        raise ValueError(f"the history's generations are not 0 .. {len(per) - 1} without a gap")
    out: list[dict] = []
    best: dict | None = None
    for g in range(len(per)):
        for r in per[g]:
            if best is None or rank(r) < rank(best):
                best = {"objective": float(r["objective"]), "statistic": float(r["statistic"]), "lost": rank(r)[0]}
        assert best is not None
        out.append(dict(best))
    return out


def convergence(rows: list[dict], tolerance: float, generations: int) -> Convergence:
    """The rule at ``tolerance`` over the last ``generations`` generations (ValueError if the history is shorter)."""
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance {tolerance!r} must be a finite number >= 0")
    if generations < 1:
        raise ValueError(f"generations {generations!r} must be >= 1")
    best = best_by_generation(rows)
    g = len(best)
    if g <= generations:
        raise ValueError(f"the history has {g} generations, the rule looks {generations} back: it needs more")
    now, before = best[-1], best[-1 - generations]
    s1, s0 = now["statistic"], before["statistic"]
    rel = (s0 - s1) / abs(s0) if s0 else (0.0 if s1 == s0 else math.inf)
    if not math.isfinite(rel):
        rel = math.inf  # a best that holds no run has no statistic
    last = max(i + 1 for i in range(g) if i == 0 or rank(best[i]) < rank(best[i - 1]))
    ok = now["lost"] == before["lost"] and rel <= tolerance
    return Convergence(g, generations, tolerance, s1, s0, now["lost"], before["lost"], rel, last, ok)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m auvcosim.campaign.convergence", description=__doc__.split("\n")[0])
    ap.add_argument("history", type=Path, help="history.csv of a tuning (a campaign report's or a shipped study's)")
    ap.add_argument("--tolerance", type=float, default=1e-3, help="relative tolerance (default 1e-3)")
    ap.add_argument("--generations", type=int, default=10, help="K, generations looked back (default 10)")
    a = ap.parse_args(argv)
    try:
        with open(a.history, encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
        c = convergence(rows, a.tolerance, a.generations)
    except (OSError, ValueError, KeyError) as exc:
        print(f"convergence: {a.history}: {exc}", file=sys.stderr)
        return 2
    print(
        f"{a.history}: {c.generations} generations; best statistic {c.best:.6g} ({c.lost} runs not held) after "
        f"the last, {c.best_before:.6g} ({c.lost_before} not held) {c.window} generations before: relative "
        f"improvement {c.relative_improvement:.3g} "
        f"({'<=' if c.converged else '>'} {c.tolerance:g}); last improvement in generation {c.last_improvement}: "
        + ("converged" if c.converged else "not converged")
    )
    return 0 if c.converged else 1


if __name__ == "__main__":
    sys.exit(main())
