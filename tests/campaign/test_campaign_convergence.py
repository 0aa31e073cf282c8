"""The convergence rule of a tuning (auvcosim.campaign.convergence) on histories made by hand."""

import math

import pytest

from auvcosim.campaign.convergence import best_by_generation, convergence, main


def history(per_generation, population=2):
    """history.csv rows: each generation's candidates as (statistic, lost), the objective with a 1e6 penalty."""
    rows = []
    for g, cands in enumerate(per_generation):
        for s, lost in cands:
            rows.append(
                {"generation": str(g), "statistic": str(s), "lost": str(lost), "objective": str(s + 1e6 * lost)}
            )
    assert all(len(c) == population for c in per_generation)
    return rows


def test_the_best_so_far_per_generation():
    rows = history([[(5.0, 1), (9.0, 0)], [(3.0, 0), (8.0, 0)], [(4.0, 0), (2.0, 2)]])
    assert [b["statistic"] for b in best_by_generation(rows)] == [9.0, 3.0, 3.0]
    assert [b["lost"] for b in best_by_generation(rows)] == [0, 0, 0]


def test_converged_when_the_statistic_stopped_improving_within_the_tolerance():
    gens = [[(10.0 - g, 0), (20.0, 0)] for g in range(5)] + [[(5.999, 0), (20.0, 0)]] + [[(7.0, 0), (9.0, 0)]] * 4
    c = convergence(history(gens), 1e-3, 4)
    assert c.generations == 10 and c.last_improvement == 6
    assert c.best == 5.999 and c.best_before == 5.999 and c.relative_improvement == 0.0 and c.converged
    c5 = convergence(history(gens), 1e-3, 5)  # from generation 5 (best 6) to 10 (best 5.999): 1.7e-4
    assert c5.relative_improvement == pytest.approx(1e-3 / 6) and c5.converged
    c6 = convergence(history(gens), 1e-4, 5)
    assert not c6.converged


def test_the_best_is_ranked_by_runs_not_held_then_the_statistic_not_by_the_written_objective():
    # history.csv writes the objective to 10 digits: with 2 runs not held, 2.252087 and 2.250563 both read
    # 2000002.252 (the first would be kept as the best); the statistic column tells them apart
    rows = [
        {"generation": "0", "statistic": "2.252087", "lost": "2", "objective": "2000002.252"},
        {"generation": "0", "statistic": "nan", "lost": "3", "objective": "4000000"},
        {"generation": "1", "statistic": "2.250563", "lost": "2", "objective": "2000002.252"},
        {"generation": "1", "statistic": "1.5", "lost": "3", "objective": "3000001.5"},
    ]
    best = best_by_generation(rows)
    assert [b["statistic"] for b in best] == [2.252087, 2.250563] and [b["lost"] for b in best] == [2, 2]
    c = convergence(rows, 1e-3, 1)
    assert c.relative_improvement == pytest.approx((2.252087 - 2.250563) / 2.252087, rel=1e-12)
    assert c.last_improvement == 2 and c.converged


def test_a_change_of_the_runs_not_held_is_never_converged():
    # the penalty of 1e6 per run would make any relative change of the objective look small
    gens = [[(1.0, 1), (2.0, 1)]] * 3 + [[(1.5, 0), (2.0, 1)]]
    c = convergence(history(gens), 1e-3, 2)
    assert (c.lost, c.lost_before) == (0, 1) and not c.converged


def test_bad_input_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(ValueError, match="needs more"):
        convergence(history([[(1.0, 0), (2.0, 0)]] * 3), 1e-3, 3)
    with pytest.raises(ValueError, match="without a gap"):
        convergence([{"generation": "1", "statistic": "1", "lost": "0", "objective": "1"}] * 2, 1e-3, 1)
    with pytest.raises(ValueError, match="tolerance"):
        convergence(history([[(1.0, 0), (2.0, 0)]] * 3), math.nan, 1)
    assert main([str(tmp_path / "none.csv")]) == 2
    assert "none.csv" in capsys.readouterr().err
    p = tmp_path / "history.csv"
    p.write_text("generation,statistic,lost,objective\n0,2,0,2\n1,1,0,1\n2,1,0,1\n", "utf-8")
    assert main([str(p), "--generations", "1"]) == 0
    assert "converged" in capsys.readouterr().out
    assert main([str(p), "--generations", "2"]) == 1
