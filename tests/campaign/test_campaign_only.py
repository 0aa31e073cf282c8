"""``[design] only``: a campaign runs a subset of its design's sample table, the table itself (values and
sample numbers) the full design's, so its rows join those of the full design by sample."""

import copy
import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest
from campaign_support import ISHIGAMI_FACTORS, campaign_env
from test_campaign_spec import RAW, problems_of

from auvcosim.campaign import (
    ResultStore,
    StoreError,
    read_manifest,
    read_results,
    read_samples,
    run_campaign,
    sample_table,
    table_sha256,
    write_report,
)
from auvcosim.campaign.spec import parse_spec, run_samples
from auvcosim.campaign.store import DamagedStore


def test_only_is_normalized_sorted_and_hashed_and_leaves_other_hashes_alone():
    full = parse_spec(copy.deepcopy(RAW), base_dir=None)
    raw = copy.deepcopy(RAW)
    raw["design"]["only"] = [5, 1, 3]
    sub = parse_spec(raw, base_dir=None)
    assert sub.design.only == (1, 3, 5) and sub.design.run_samples() == [1, 3, 5]
    assert full.design.only is None and full.design.run_samples() == list(range(8))
    assert "only" not in full.to_dict()["design"]  # a spec without it hashes as before the option existed
    assert sub.to_dict()["design"]["only"] == [1, 3, 5]
    assert sub.sha256() != full.sha256()
    raw["design"]["only"] = [3, 5, 1]  # the same set in another order: the same campaign
    assert parse_spec(raw, base_dir=None).sha256() == sub.sha256()
    raw["design"]["only"] = [1, 3]
    assert parse_spec(raw, base_dir=None).sha256() != sub.sha256()
    # the table is the full design's, bit for bit
    assert table_sha256(sample_table(sub)) == table_sha256(sample_table(full))
    assert run_samples({"spec": sub.to_dict(), "n_samples": 8}) == [1, 3, 5]
    assert run_samples({"spec": full.to_dict(), "n_samples": 8}) == list(range(8))


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"design/only": []}, "design.only: must be a non-empty list of sample numbers, got []"),
        ({"design/only": 3}, "design.only: must be a non-empty list of sample numbers, got 3"),
        ({"design/only": [1, 2.0]}, "design.only: must hold integer sample numbers, got 2.0"),
        ({"design/only": [1, True]}, "design.only: must hold integer sample numbers, got True"),
        ({"design/only": [0, 8]}, "design.only: sample 8 is outside the table (0 to 7, design.samples = 8)"),
        ({"design/only": [-1]}, "design.only: sample -1 is outside the table (0 to 7, design.samples = 8)"),
        ({"design/only": [2, 4, 2]}, "design.only: sample 2 is given more than once"),
    ],
)
def test_a_bad_only_is_refused_with_one_line_naming_it(changes, expected):
    problems = problems_of(changes)
    assert expected in problems, problems
    assert all("\n" not in p for p in problems)


def test_only_needs_a_design_with_a_sample_table_of_its_own():
    saltelli = problems_of({"design/method": "saltelli", "design/samples": 32, "design/only": [1]})
    assert any(p.startswith("design.only: applies to the montecarlo, lhs, grid designs only, not to saltelli")
               for p in saltelli), saltelli  # fmt: skip
    raw = copy.deepcopy(RAW)
    del raw["parameters"]
    raw["design"] = {"method": "grid", "only": [0]}
    from auvcosim.campaign import SpecError

    with pytest.raises(SpecError) as info:
        parse_spec(raw, base_dir=None)
    assert "design.only: needs a sample table: the design has no uncertain parameter, so only sample 0" in (
        info.value.problems
    )


def test_the_run_limit_counts_the_samples_that_run():
    raw = copy.deepcopy(RAW)
    raw["design"].update(samples=1000, only=[3, 4])
    assert parse_spec(raw, base_dir=None, max_runs=4).design.run_samples() == [3, 4]  # 2 samples x 2 variants
    with pytest.raises(Exception, match="2 samples x 2 variants = 4 runs, over the limit of 3 runs"):
        parse_spec(raw, base_dir=None, max_runs=3)


# --------------------------------------------------------------------------- the store

MANIFEST = {
    "spec": {"name": "s", "variants": {"a": {}, "b": {}}, "design": {"samples": 5, "only": [1, 3]}},
    "spec_sha256": "1" * 64,
    "system": "x.ssp",
    "system_sha256": "2" * 64,
    "parameters": {"plant.c3": "float64"},
    "metrics": ["IAE"],
    "variants": ["a", "b"],
    "n_samples": 5,
}
SAMPLES = pa.table({"sample": pa.array(range(5), pa.int64()), "u:plant.c3": [0.1, 0.3, 0.5, 0.7, 0.9]})


def _row(sample, variant):
    return {"sample": sample, "variant": variant, "plant.c3": 100.0 + sample, "IAE": 1.0 + sample, "status": "ok",
            "message": "", "worker": "w", "wall_s": 0.1, "attempts": 1}  # fmt: skip


def test_the_store_runs_and_accepts_only_the_selected_samples(tmp_path):
    with ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES) as store:
        assert list(store.missing()) == [(1, "a"), (1, "b"), (3, "a"), (3, "b")]
        assert store.n_runs() == 4
        with pytest.raises(StoreError, match=r"sample 2, variant 'a': not a pair of this campaign's design"):
            store.append(_row(2, "a"))
        for s, v in [(1, "a"), (1, "b"), (3, "a")]:
            store.append(_row(s, v))
        assert list(store.missing()) == [(3, "b")]
    with ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES) as store:  # resumed: the same missing pair
        assert list(store.missing()) == [(3, "b")] and store.n_done() == 3
    assert len(read_samples(tmp_path / "c")) == 5  # the whole table is stored


def test_a_stored_row_of_a_sample_outside_only_makes_its_file_damaged(tmp_path):
    # a part written with a wider selection of the same table (sample 2 run too) is not this campaign's
    with ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES) as store:
        store.append(_row(1, "a"))
        store._runs[2] = True  # what a store of the wider selection would accept
        store.append(_row(2, "a"))
    from auvcosim.campaign.store import inspect

    found = inspect(tmp_path / "c", read_manifest(tmp_path / "c"))
    assert [why for _, why in found.damaged] == ["holds a row outside the design (sample 2, variant 'a')"]
    with pytest.raises(DamagedStore, match=r"holds a row outside the design \(sample 2, variant 'a'\)"):
        read_results(tmp_path / "c")


# --------------------------------------------------------------------------- through the engine

BODY = (
    """
name = "t"
[system]
path = "{ssp}"
parameter_set = "C-pid"
[run]
stop_time = 1.0
[design]
method = "lhs"
samples = 6
seed = 11
{only}
"""
    + ISHIGAMI_FACTORS
)


def test_a_campaign_on_a_subset_runs_the_full_designs_samples_and_resumes_reports_and_ships(
    tmp_path, heading_ssp, monkeypatch
):
    from auvcosim.campaign.ship import ship

    for key, value in campaign_env().items():  # the local cluster's workers import the test runners too
        monkeypatch.setenv(key, value)
    monkeypatch.setenv("AUVCOSIM_TEST_DELAY", "0")
    full_spec, sub_spec = tmp_path / "full.toml", tmp_path / "sub.toml"
    full_spec.write_text(BODY.format(ssp=heading_ssp, only=""), "utf-8")
    sub_spec.write_text(BODY.format(ssp=heading_ssp, only="only = [4, 0, 2]"), "utf-8")
    runner = "campaign_runners:make_behaving"
    lines: list[str] = []
    full = run_campaign(full_spec, tmp_path / "full", workers=1, runner=runner, log=lambda s: None)
    sub = run_campaign(sub_spec, tmp_path / "sub", workers=1, runner=runner, log=lines.append)
    assert full["total"] == 12 and sub["total"] == 6 and sub["ran"] == 6 and sub["ok"] == 6
    assert "campaign 't': 3 samples x 2 variants = 6 runs" in lines
    a, b = read_results(tmp_path / "full"), read_results(tmp_path / "sub")
    assert sorted(set(b["sample"])) == [0, 2, 4]
    # the same table (values and numbers) as the full design's, and so the same rows for those samples
    ma, mb = read_manifest(tmp_path / "full"), read_manifest(tmp_path / "sub")
    assert ma["samples_sha256"] == mb["samples_sha256"] and ma["n_samples"] == mb["n_samples"] == 6
    pd.testing.assert_frame_equal(read_samples(tmp_path / "full"), read_samples(tmp_path / "sub"))
    cols = ["sample", "variant", "plant.c1", "plant.c2", "plant.c4", "IAE", "ISE", "status"]
    want = a[a["sample"].isin([0, 2, 4])][cols].reset_index(drop=True)
    pd.testing.assert_frame_equal(b[cols].reset_index(drop=True), want)
    # resumed: nothing runs again
    again = run_campaign(sub_spec, tmp_path / "sub", workers=1, runner=runner, log=lambda s: None)
    assert again["ran"] == 0 and again["already"] == 6 and again["total"] == 6
    # the report counts the runs of the subset, not of the table
    written = write_report(tmp_path / "sub", log=lambda s: None)
    report = next(p for p in written if p.name == "report.md").read_text("utf-8")
    assert "lhs, 6 samples, seed 11; 3 of them run (design.only); 2 variants on the same samples; 6 of 6 runs" in report
    assert "Incomplete" not in report
    # shipped like any study: every run of the subset, the table's hash the full design's
    ship(tmp_path / "sub", tmp_path / "shipped", pairwise=False)
    study = json.loads((tmp_path / "shipped" / "study.json").read_text("utf-8"))
    assert study["runs"] == 6 and study["samples_sha256"] == ma["samples_sha256"]
    assert study["manifest"]["spec"]["design"]["only"] == [0, 2, 4]
    shipped = pd.read_parquet(tmp_path / "shipped" / "results.parquet")
    assert np.array_equal(shipped["IAE"].to_numpy(), b["IAE"].to_numpy())
