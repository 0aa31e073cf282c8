"""The results store: incremental, crash-safe, refuses a different campaign, readable by pandas and DuckDB."""

import math
import subprocess
import sys

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from auvcosim.build import ROOT
from auvcosim.campaign import ResultStore, StoreError, read_results

MANIFEST = {
    "spec": {"name": "s", "variants": {"a": {}, "b": {}}, "design": {"samples": 4}},
    "spec_sha256": "1" * 64,
    "system": "x.ssp",
    "system_sha256": "2" * 64,
    "parameters": {"plant.c3": "float64", "controller.law": "int64"},
    "metrics": ["IAE", "tv_per_s"],
    "variants": ["a", "b"],
    "n_samples": 4,
}

SAMPLES = pa.table({"sample": pa.array(range(4), pa.int64()), "u:plant.c3": [0.1, 0.3, 0.6, 0.9]})


def row(sample, variant, iae=1.5, status="ok"):
    return {
        "sample": sample,
        "variant": variant,
        "plant.c3": 100.0 + sample,
        "controller.law": 3,
        "IAE": iae,
        "tv_per_s": math.nan,
        "status": status,
        "message": "" if status == "ok" else "boom",
        "worker": "w1",
        "wall_s": 0.25,
        "attempts": 1,
    }


def test_rows_persist_across_reopen_and_read_back_in_order(tmp_path):
    with ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES, part_rows=3) as store:
        for s, v in [(1, "b"), (0, "b"), (1, "a"), (0, "a"), (2, "a")]:
            store.append(row(s, v, iae=10 * s + (v == "b")))
    parts = sorted((tmp_path / "c" / "results").glob("part-*.parquet"))
    assert len(parts) == 2  # 3 rows, then the 2 flushed at close
    assert not list((tmp_path / "c" / "results").glob("_journal-*"))
    store = ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES)
    assert store.done() == {(1, "b"), (0, "b"), (1, "a"), (0, "a"), (2, "a")}
    with pytest.raises(StoreError, match="already has a row"):
        store.append(row(0, "a"))
    df = read_results(tmp_path / "c")
    assert list(zip(df["sample"], df["variant"])) == [(0, "a"), (0, "b"), (1, "a"), (1, "b"), (2, "a")]
    assert df["IAE"].tolist() == [0.0, 1.0, 10.0, 11.0, 20.0]
    assert df["controller.law"].dtype == "int64" and math.isnan(df["tv_per_s"][0])
    direct = pd.read_parquet(tmp_path / "c" / "results")
    assert len(direct) == 5 and set(direct.columns) >= {"sample", "variant", "status", "wall_s", "attempts"}


def test_duckdb_reads_the_parts(tmp_path):
    duckdb = pytest.importorskip("duckdb")
    with ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES) as store:
        store.append(row(0, "a", iae=2.0))
        store.append(row(0, "b", iae=3.0, status="failed"))
    glob = str(tmp_path / "c" / "results" / "*.parquet")
    got = duckdb.sql(f"SELECT variant, status, \"IAE\" FROM read_parquet('{glob}') ORDER BY variant").fetchall()
    assert got == [("a", "ok", 2.0), ("b", "failed", 3.0)]


CRASH = """
import os, sys
sys.path[:0] = [{src!r}, {tests!r}]
from test_campaign_store import MANIFEST, SAMPLES, row
from auvcosim.campaign import ResultStore
store = ResultStore({folder!r}, MANIFEST, samples=SAMPLES, part_rows=100)
for s in range(3):
    store.append(row(s, "a"))
with open(store._journal_path(0), "a") as f:
    f.write('{{"sample": 9, "varia')   # a torn line: the process died while writing it
os._exit(1)                            # no close, no flush of a part: a crash
"""


def test_a_crashed_writer_loses_nothing_it_had_stored(tmp_path):
    folder = tmp_path / "c"
    code = CRASH.format(src=str(ROOT / "src"), tests=str(ROOT / "tests" / "campaign"), folder=str(folder))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    assert list((folder / "results").glob("_journal-*.jsonl"))
    assert len(read_results(folder)) == 3  # readable before recovery too
    store = ResultStore(folder, MANIFEST, samples=SAMPLES)  # recovery: the journal becomes a part
    assert store.done() == {(0, "a"), (1, "a"), (2, "a")}
    assert not list((folder / "results").glob("_journal-*.jsonl"))
    assert pq.read_table(next((folder / "results").glob("part-*.parquet"))).num_rows == 3


def test_another_spec_or_system_is_refused_naming_the_difference(tmp_path):
    ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES).close()
    other = dict(MANIFEST, spec_sha256="3" * 64, spec=dict(MANIFEST["spec"], design={"samples": 8}))
    with pytest.raises(StoreError, match=r"differs in: design.samples \(4 there, 8 here\)"):
        ResultStore(tmp_path / "c", other)
    with pytest.raises(StoreError, match="another system file"):
        ResultStore(tmp_path / "c", dict(MANIFEST, system_sha256="4" * 64))
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not empty but holds no campaign"):
        ResultStore(tmp_path / "d", MANIFEST, samples=SAMPLES)
    assert (tmp_path / "d" / "notes.txt").read_text() == "mine"


def test_bad_status_is_refused(tmp_path):
    store = ResultStore(tmp_path / "c", MANIFEST, samples=SAMPLES)
    with store, pytest.raises(ValueError, match="status 'great'"):
        store.append(row(0, "a", status="great"))
