"""A store is believed only once verified: checksums, the design's pairs, one client, crash steps, repair."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_campaign_store import MANIFEST, SAMPLES, row

from auvcosim.build import ROOT
from auvcosim.campaign import ResultStore, StoreError, read_results, read_samples
from auvcosim.campaign import store as store_mod
from auvcosim.campaign.lock import FolderLock, FolderLocked
from auvcosim.campaign.store import DamagedStore, repair


def filled(folder, rows=((0, "a"), (0, "b"), (1, "a"), (1, "b"), (2, "a"), (3, "b"), (2, "b")), part_rows=3):
    with ResultStore(folder, MANIFEST, samples=SAMPLES, part_rows=part_rows) as store:
        for s, v in rows:
            store.append(row(s, v, iae=0.7578 + s + (v == "b") / 8))
    return folder


def parts(folder):
    return sorted((folder / "results").glob("part-*.parquet"))


def test_every_random_byte_change_is_detected_or_changes_nothing(tmp_path):
    good = filled(tmp_path / "good")
    want_rows, want_samples = read_results(good), read_samples(good)
    files = [*parts(good), good / "samples.parquet", good / "campaign.json"]
    rng = np.random.default_rng(20240607)
    detected = unchanged = 0
    for trial in range(240):
        case = tmp_path / f"case{trial}"
        shutil.copytree(good, case)
        victim = case / files[trial % len(files)].relative_to(good)
        data = bytearray(victim.read_bytes())
        at = int(rng.integers(len(data)))
        data[at] ^= int(rng.integers(1, 256))  # one byte changed, any of its bits
        victim.write_bytes(bytes(data))
        try:
            got_rows, got_samples = read_results(case), read_samples(case)
        except StoreError:
            detected += 1
        else:  # only a change that alters nothing read may pass (e.g. JSON whitespace)
            pd.testing.assert_frame_equal(got_rows, want_rows)
            pd.testing.assert_frame_equal(got_samples, want_samples)
            unchanged += 1
        with pytest.raises(StoreError) if victim.suffix == ".parquet" else _maybe():
            ResultStore(case, MANIFEST, part_rows=3).close()
        shutil.rmtree(case)
    assert detected >= 200 and detected + unchanged == 240


class _maybe:
    """A context that accepts a StoreError or nothing (a manifest change that alters nothing)."""

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        return kind is not None and issubclass(kind, StoreError)


def test_a_damaged_part_is_named_by_every_open_and_repair_quarantines_it(tmp_path):
    folder = filled(tmp_path / "c")
    victim = parts(folder)[0]
    t = pq.read_table(victim)
    lost = set(zip(t.column("sample").to_pylist(), t.column("variant").to_pylist()))
    data = bytearray(victim.read_bytes())
    data[len(data) // 3] ^= 0x01
    victim.write_bytes(bytes(data))
    for open_ in (lambda: read_results(folder), lambda: ResultStore(folder, MANIFEST, samples=SAMPLES)):
        with pytest.raises(DamagedStore, match=rf"results/{victim.name} does not match its SHA-256.*campaign repair"):
            open_()
    notes = []
    moved = repair(folder, log=notes.append)
    assert len(moved) == 1 and moved[0].parent == folder / "quarantine" and not victim.exists()
    assert any("moved to quarantine" in n for n in notes)
    store = ResultStore(folder, MANIFEST, samples=SAMPLES)
    assert store.done() == {(0, "a"), (0, "b"), (1, "a"), (1, "b"), (2, "a"), (3, "b"), (2, "b")} - lost
    assert len(read_results(folder)) == 4 and len(pd.read_parquet(folder / "results")) == 4


def _plant(folder, table, name="part-planted.parquet", listed=True):
    """Write a part as a second writer would, optionally listing it (with its true hash) in the manifest."""
    path = folder / "results" / name
    pq.write_table(table, path)
    if listed:
        manifest = json.loads((folder / "campaign.json").read_text())
        manifest["parts"][name] = {"sha256": store_mod.file_sha256(path), "rows": table.num_rows}
        store_mod._write_manifest(folder, manifest)


def _rows(*keys):
    schema = store_mod.row_schema(MANIFEST["parameters"], MANIFEST["metrics"])
    return pa.Table.from_pylist([row(s, v) for s, v in keys], schema=schema)


@pytest.mark.parametrize(
    "keys,listed,message",
    [
        ([(1160000000000000000, "a")], True, r"outside the design \(sample 1160000000000000000, variant 'a'\)"),
        ([(0, "c")], True, r"outside the design \(sample 0, variant 'c'\)"),
        ([(-1, "a")], True, "outside the design"),
        ([(3, "a"), (3, "a")], True, r"repeats \(sample 3, variant 'a'\)"),
        ([(0, "a")], True, r"repeats \(sample 0, variant 'a'\), already in part-"),
        ([(3, "a")], False, "is not recorded in campaign.json"),
    ],
)
def test_rows_outside_the_design_repeats_and_unlisted_parts_are_refused(tmp_path, keys, listed, message):
    folder = filled(tmp_path / "c", rows=((0, "a"), (1, "b")))
    _plant(folder, _rows(*keys), listed=listed)
    with pytest.raises(DamagedStore, match=message):
        read_results(folder)
    with pytest.raises(DamagedStore, match=message):
        ResultStore(folder, MANIFEST, samples=SAMPLES)
    repair(folder, log=lambda s: None)
    assert len(read_results(folder)) == 2  # the planted part is quarantined, the rest believed


def test_a_damaged_journal_line_is_refused_and_a_torn_last_line_is_not(tmp_path):
    folder = tmp_path / "c"
    store = ResultStore(folder, MANIFEST, samples=SAMPLES, part_rows=100)
    for s in range(3):
        store.append(row(s, "a"))
    journal = store._journal_path(0)
    text = journal.read_text()
    journal.write_text(text + '{"sample": 3, "vari')  # torn by a crash: that run is redone
    assert len(read_results(folder)) == 3
    journal.write_text(text.replace("1.5", "9.5", 1))
    with pytest.raises(DamagedStore, match=r"_journal-.* line 1 does not match its checksum"):
        read_results(folder)


def test_a_crash_at_any_step_of_a_flush_leaves_each_pair_once(tmp_path, monkeypatch):
    real_replace = os.replace
    for step in ("pending", "manifest", "journal"):
        folder = tmp_path / step
        store = ResultStore(folder, MANIFEST, samples=SAMPLES, part_rows=100)
        for s in range(3):
            store.append(row(s, "a"))

        def crash(src, dst, step=step):
            name = os.path.basename(str(dst))
            if (step == "pending" and name.endswith(".pending")) or (step == "manifest" and name == "campaign.json"):
                raise KeyboardInterrupt  # the client dies here
            real_replace(src, dst)
            if step == "journal" and name.startswith("part-"):
                raise KeyboardInterrupt  # the part has its name; the journal is still there

        monkeypatch.setattr(store_mod.os, "replace", crash)
        with pytest.raises(KeyboardInterrupt):
            store.flush()
        monkeypatch.setattr(store_mod.os, "replace", real_replace)
        assert len(read_results(folder)) == 3  # readable as it is
        reopened = ResultStore(folder, MANIFEST, samples=SAMPLES)
        assert reopened.done() == {(0, "a"), (1, "a"), (2, "a")}
        reopened.close()
        assert not list((folder / "results").glob("_journal-*")) and not list((folder / "results").glob(".*"))
        assert len(pd.read_parquet(folder / "results")) == 3


def test_environment_failures_of_earlier_versions_are_redone(tmp_path):
    folder = tmp_path / "c"
    with ResultStore(folder, MANIFEST, samples=SAMPLES) as store:
        store.append(row(0, "a"))
        bad = row(1, "a", status="failed")
        bad["message"] = "the run function raised OSError: [Errno 28] No space left on device: '/w/runs/a/1.csv'"
        store.append(bad)
        real = row(2, "a", status="failed")  # a failure of the run itself stays
        store.append(real)
    notes = []
    store = ResultStore(folder, MANIFEST, samples=SAMPLES, log=notes.append)
    assert store.done() == {(0, "a"), (2, "a")}
    assert any("environment" in n for n in notes)
    store.close()
    direct = pd.read_parquet(folder / "results")  # what pandas and DuckDB see holds no stale row
    assert sorted(direct["sample"]) == [0, 2]


def test_a_damaged_samples_table_is_refused(tmp_path):
    folder = filled(tmp_path / "c")
    path = folder / "samples.parquet"
    path.write_bytes(path.read_bytes()[:-9])  # truncated
    with pytest.raises(DamagedStore, match="samples.parquet: does not match its SHA-256"):
        read_samples(folder)
    with pytest.raises(DamagedStore, match="samples.parquet"):
        ResultStore(folder, MANIFEST)
    other = dict(MANIFEST, samples_sha256="same")
    with pytest.raises(DamagedStore):
        ResultStore(folder, other)


HOLDER = """
import sys, time
sys.path[:0] = [{src!r}]
from auvcosim.campaign.lock import FolderLock
lock = FolderLock({folder!r}, "test")
print("locked", flush=True)
time.sleep(600)
"""


def test_one_client_per_folder_and_a_dead_clients_lock_is_taken_over(tmp_path):
    folder = tmp_path / "c"
    folder.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER.format(src=str(ROOT / "src"), folder=str(folder))],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(FolderLocked, match=rf"host {socket.gethostname()}, PID {proc.pid} \(since"):
            FolderLock(folder)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert json.loads((folder / ".lock").read_text())["pid"] == proc.pid  # what the dead client left
    with FolderLock(folder, "campaign run"):
        assert json.loads((folder / ".lock").read_text())["pid"] == os.getpid()
        with pytest.raises(FolderLocked, match=f"PID {os.getpid()}"):
            FolderLock(folder)
    with FolderLock(folder):
        pass


def test_a_zombie_clients_lock_is_free(tmp_path):
    import time

    folder = tmp_path / "c"
    folder.mkdir()
    code = HOLDER.format(src=str(ROOT / "src"), folder=str(folder)).replace("time.sleep(600)", "os._exit(0)")
    code = code.replace("import sys, time", "import os, sys, time")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        stat = f"/proc/{proc.pid}/stat"
        deadline = time.monotonic() + 30
        while open(stat).read().rsplit(")", 1)[1].split()[0] != "Z" and time.monotonic() < deadline:
            time.sleep(0.05)  # not reaped: a zombie, its PID still taken
        assert open(stat).read().rsplit(")", 1)[1].split()[0] == "Z"
        with FolderLock(folder):
            assert json.loads((folder / ".lock").read_text())["pid"] == os.getpid()
    finally:
        proc.wait()


def test_a_reader_during_a_run_never_sees_damage_nor_loses_rows(tmp_path):
    import threading
    import time

    many = dict(MANIFEST, n_samples=400)  # rows are written until the reader has read 10 times (at most 400)
    folder = tmp_path / "c"
    folder.mkdir()
    seen, errors = [], []
    with FolderLock(folder, "campaign run"):
        store = ResultStore(folder, many, samples=SAMPLES, part_rows=7)
        done = threading.Event()

        def read():
            while not done.is_set():
                try:
                    seen.append(len(read_results(folder)))
                except StoreError as exc:
                    errors.append(str(exc))

        reader = threading.Thread(target=read)
        reader.start()
        written = 0
        while written < 400 and (written < 200 or len(seen) < 10):  # until the reader has looked often enough
            store.append(row(written, "a"))
            written += 1
            time.sleep(0.002)  # a run's time: lets the reader in
        store.close()
        done.set()
        reader.join()
    assert not errors, errors[:3]
    assert len(seen) >= 3 and seen == sorted(seen) and len(read_results(folder)) == written


def test_a_folder_of_an_earlier_version_is_read_and_its_parts_get_checksums(tmp_path):
    folder = tmp_path / "old"
    (folder / "results").mkdir(parents=True)
    old = {k: v for k, v in MANIFEST.items()}
    (folder / "campaign.json").write_text(json.dumps(dict(old, store_format=1)))  # no checksums at all
    pq.write_table(SAMPLES, folder / "samples.parquet")
    pq.write_table(_rows((0, "a"), (1, "b")), folder / "results" / "part-20240101T000000-1-00000.parquet")
    (folder / "results" / "_journal-20240101T000000-1-00001.jsonl").write_text(json.dumps(row(2, "a")) + "\n")
    assert len(read_results(folder)) == 3 and len(read_samples(folder)) == 4
    notes = []
    ResultStore(folder, MANIFEST, samples=SAMPLES, log=notes.append).close()
    assert any("earlier version" in n for n in notes)
    manifest = json.loads((folder / "campaign.json").read_text())
    assert manifest["store_format"] == 2 and len(manifest["parts"]) == 2 and "samples.parquet" in manifest["files"]
    assert len(read_results(folder)) == 3
    part = parts(folder)[0]
    data = bytearray(part.read_bytes())
    data[50] ^= 0x04
    part.write_bytes(bytes(data))
    with pytest.raises(DamagedStore, match="does not match its SHA-256"):
        read_results(folder)


def test_repair_says_what_to_do_with_a_damaged_samples_table(tmp_path):
    folder = filled(tmp_path / "c")
    (folder / "samples.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(DamagedStore, match="samples.parquet: does not match .*writes it again from the design"):
        repair(folder, log=lambda s: None)
    assert (folder / "samples.parquet").exists() and len(read_results(folder)) == 7  # the rows are untouched
