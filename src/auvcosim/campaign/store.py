"""The results store of one campaign: a folder of Parquet parts beside its spec, samples and hashes.

Layout of the output folder ``DIR``::

    DIR/campaign.json        manifest: normalized spec, its SHA-256, the system's SHA-256, the sample
                             table's SHA-256, column units and types, library versions
    DIR/spec.toml            the spec file as given (for people; the manifest is what counts)
    DIR/samples.parquet      the sample table: sample, every parameter (factor for relative ones),
                             and "unit:<parameter>" (the design's coordinate in [0, 1])
    DIR/results/part-*.parquet   result rows, one per (sample, variant)
    DIR/results/_journal-*.jsonl rows not yet in a part (pyarrow and DuckDB globs skip them)

Rows reach the store one by one as runs finish: each is appended to the journal
and flushed at once, so a crash of the client loses only the runs in flight.
Every ``part_rows`` rows (and when the store closes) the journal becomes a
Parquet part (written under a temporary name, then renamed: a part is
complete or absent) and is deleted; a journal left by a crash is turned into
its part when the folder is next opened. :func:`read_results` reads parts
and any journal, one row per (sample, variant).

Read a store with ``pandas.read_parquet(DIR / "results")`` or DuckDB's
``SELECT * FROM read_parquet('DIR/results/*.parquet')``.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["ResultStore", "StoreError", "read_results", "read_samples", "read_manifest", "row_schema", "MANIFEST"]

MANIFEST = "campaign.json"
STORE_FORMAT = 1
PART_ROWS = 500  # assumed: rows per Parquet part; ~1 part per minute of a 2-worker campaign of 200 s runs
STATUS = ("ok", "diverged", "failed")
_JOURNAL = re.compile(r"^_journal-(?P<tag>.+)\.jsonl$")


class StoreError(ValueError):
    """An output folder that cannot take this campaign (another spec, another system, damaged files)."""


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def row_schema(parameters: dict[str, str], metrics: list[str]) -> pa.Schema:
    """Arrow schema of a result row.

    Parameters
    ----------
    parameters : dict of str to str
        Parameter name -> ``"float64"``, ``"int64"`` or ``"bool"``.
    metrics : list of str
        Metric column names (all float64).
    """
    fields = [pa.field("sample", pa.int64()), pa.field("variant", pa.string())]
    fields += [pa.field(n, pa.from_numpy_dtype(np.dtype(t))) for n, t in parameters.items()]
    fields += [pa.field(m, pa.float64()) for m in metrics]
    fields += [
        pa.field("status", pa.string()),
        pa.field("message", pa.string()),
        pa.field("worker", pa.string()),
        pa.field("wall_s", pa.float64()),
        pa.field("attempts", pa.int32()),
    ]
    return pa.schema(fields)


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: d}


def read_manifest(folder: str | os.PathLike) -> dict:
    """The manifest of a campaign folder (:class:`StoreError` if there is none or it is damaged)."""
    path = Path(folder) / MANIFEST
    try:
        return json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        raise StoreError(f"{folder}: not a campaign folder (no {MANIFEST})") from None
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path}: cannot be read ({exc})") from None


class ResultStore:
    """Open (create or resume) the results store in ``folder`` for one campaign.

    Parameters
    ----------
    folder : path-like
        Output folder; created if needed.
    manifest : dict
        What this campaign is (see :func:`auvcosim.campaign.engine.make_manifest`):
        must hold ``spec``, ``spec_sha256``, ``system_sha256``, ``parameters``
        (name -> dtype), ``metrics`` (column names).
    spec_text : str, optional
        The spec file's text, kept as ``spec.toml``.
    samples : pyarrow.Table, optional
        The sample table, written as ``samples.parquet`` when the folder is new.
    part_rows : int
        Rows per Parquet part.

    Raises
    ------
    StoreError
        If the folder holds another campaign (a different spec or system):
        the message says which fields differ.
    """

    def __init__(self, folder, manifest: dict, *, spec_text: str | None = None, samples=None, part_rows=PART_ROWS):
        self.folder = Path(folder)
        self.results = self.folder / "results"
        self.part_rows = int(part_rows)
        self.schema = row_schema(manifest["parameters"], manifest["metrics"])
        self._names = list(self.schema.names)
        existing = self.folder / MANIFEST
        if existing.exists():
            old = read_manifest(self.folder)
            self._check_same(old, manifest)
            self.manifest = old
        else:
            if self.folder.exists() and any(p.name != ".DS_Store" for p in self.folder.iterdir()):
                raise StoreError(
                    f"{self.folder}: exists and is not empty but holds no campaign ({MANIFEST}); "
                    "choose a new or empty folder"
                )
            self.folder.mkdir(parents=True, exist_ok=True)
            self.manifest = dict(manifest, store_format=STORE_FORMAT, created=time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                                            time.gmtime()))  # fmt: skip
            if samples is not None:
                _atomic_write(self.folder / "samples.parquet", lambda p: pq.write_table(samples, p))
            if spec_text is not None:
                _atomic_write(self.folder / "spec.toml", lambda p: Path(p).write_text(spec_text, "utf-8"))
            _atomic_write(
                existing,
                lambda p: Path(p).write_text(json.dumps(self.manifest, indent=1), "utf-8"),  # keeps spec order
            )
        self.results.mkdir(exist_ok=True)
        self._recover()
        self._tag = f"{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{os.getpid()}"
        self._seq = 0
        self._buffer: list[dict] = []
        self._journal: Any = None
        self._done = {(int(s), str(v)) for s, v in _keys(self.results)}

    # -- identity -------------------------------------------------------------------------
    @staticmethod
    def _check_same(old: dict, new: dict) -> None:
        if old.get("spec_sha256") != new["spec_sha256"]:
            a, b = _flat(old.get("spec", {})), _flat(new["spec"])
            diff = sorted(k for k in set(a) | set(b) if a.get(k, "<absent>") != b.get(k, "<absent>"))
            shown = ", ".join(f"{k} ({a.get(k, '<absent>')!r} there, {b.get(k, '<absent>')!r} here)" for k in diff[:6])
            more = f" and {len(diff) - 6} more" if len(diff) > 6 else ""
            raise StoreError(
                f"the output folder holds another campaign ('{old.get('spec', {}).get('name')}', spec hash "
                f"{str(old.get('spec_sha256'))[:12]}); this spec (hash {new['spec_sha256'][:12]}) differs in: "
                f"{shown}{more}. Use another --out folder, or the same spec to resume"
            )
        if old.get("system_sha256") != new["system_sha256"]:
            raise StoreError(
                f"the output folder's campaign ran on another system file (SHA-256 "
                f"{str(old.get('system_sha256'))[:12]}, now {new['system_sha256'][:12]} for {new.get('system')}); "
                "results of two systems cannot be mixed: use another --out folder"
            )

    # -- writing --------------------------------------------------------------------------
    def done(self) -> set[tuple[int, str]]:
        """(sample, variant) pairs that have a row."""
        return set(self._done)

    def _journal_path(self, seq: int) -> Path:
        return self.results / f"_journal-{self._tag}-{seq:05d}.jsonl"

    def _part_path(self, tag: str) -> Path:
        return self.results / f"part-{tag}.parquet"

    def append(self, row: dict) -> None:
        """Add one result row (flushed to the journal before returning)."""
        key = (int(row["sample"]), str(row["variant"]))
        if key in self._done:
            raise StoreError(f"sample {key[0]}, variant {key[1]!r}: already has a row")
        if row.get("status") not in STATUS:
            raise ValueError(f"status {row.get('status')!r} is not one of {', '.join(STATUS)}")
        clean = {n: _plain(row.get(n)) for n in self._names}
        if self._journal is None:
            self._journal = open(self._journal_path(self._seq), "a", encoding="utf-8")  # noqa: SIM115
        self._journal.write(json.dumps(clean) + "\n")
        self._journal.flush()
        self._buffer.append(clean)
        self._done.add(key)
        if len(self._buffer) >= self.part_rows:
            self.flush()

    def flush(self) -> None:
        """Turn the journal's rows into a Parquet part."""
        if not self._buffer:
            return
        tag = f"{self._tag}-{self._seq:05d}"
        table = pa.Table.from_pylist(self._buffer, schema=self.schema)
        _atomic_write(self._part_path(tag), lambda p: pq.write_table(table, p))
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        self._journal_path(self._seq).unlink(missing_ok=True)
        self._buffer = []
        self._seq += 1

    def close(self) -> None:
        self.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- recovery -------------------------------------------------------------------------
    def _recover(self) -> None:
        for j in sorted(self.results.glob("_journal-*.jsonl")):
            tag = _JOURNAL.match(j.name).group("tag")  # type: ignore[union-attr]
            part = self._part_path(tag)
            if not part.exists():
                rows = _journal_rows(j)
                have = {(int(s), str(v)) for s, v in _keys(self.results, journals=False)}
                rows = [r for r in rows if (int(r["sample"]), str(r["variant"])) not in have]
                if rows:
                    table = pa.Table.from_pylist(rows, schema=self.schema)
                    _atomic_write(part, lambda p, t=table: pq.write_table(t, p))
            j.unlink()


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def _journal_rows(path: Path) -> list[dict]:
    rows = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if not line.endswith("\n"):
                break  # torn last line of a crash: that run is redone
            try:
                rows.append(json.loads(line))
            except ValueError:
                break
    return rows


def _keys(results: Path, journals: bool = True) -> list[tuple[int, str]]:
    keys: list[tuple[int, str]] = []
    for part in sorted(results.glob("part-*.parquet")):
        t = pq.read_table(part, columns=["sample", "variant"])
        keys += zip(t.column("sample").to_pylist(), t.column("variant").to_pylist())
    for j in sorted(results.glob("_journal-*.jsonl")) if journals else []:
        keys += [(r["sample"], r["variant"]) for r in _journal_rows(j)]
    return keys


def read_results(folder: str | os.PathLike):
    """Every result row of a campaign folder as a pandas DataFrame (parts and journal), ordered.

    Rows are sorted by sample, then by the variants' order in the spec. If a
    (sample, variant) appears twice (only possible after a crash between a
    part's rename and its journal's removal) the first is kept.
    """

    folder = Path(folder)
    manifest = read_manifest(folder)
    schema = row_schema(manifest["parameters"], manifest["metrics"])
    tables = [pq.read_table(p, schema=schema) for p in sorted((folder / "results").glob("part-*.parquet"))]
    for j in sorted((folder / "results").glob("_journal-*.jsonl")):
        rows = _journal_rows(j)
        if rows:
            tables.append(pa.Table.from_pylist(rows, schema=schema))
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    df = table.to_pandas()
    df = df.drop_duplicates(["sample", "variant"], keep="first")
    order = {v: i for i, v in enumerate(manifest.get("variants") or manifest["spec"]["variants"])}
    df = df.assign(_v=df["variant"].map(order)).sort_values(["sample", "_v"], kind="stable").drop(columns="_v")
    return df.reset_index(drop=True)


def read_samples(folder: str | os.PathLike):
    """The sample table of a campaign folder as a pandas DataFrame."""
    return pq.read_table(Path(folder) / "samples.parquet").to_pandas()


def finite_or_nan(x) -> float:
    """``float(x)``, or NaN for None and values that are not numbers."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan
