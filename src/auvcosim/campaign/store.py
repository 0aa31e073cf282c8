"""The results store of one campaign: a folder of verified Parquet parts beside its spec, samples and hashes.

Layout of the output folder ``DIR``::

    DIR/campaign.json        manifest: normalized spec, its SHA-256, the system's SHA-256, the sample
                             table's SHA-256, column units and types, library versions, the SHA-256
                             and row count of every results part and of samples.parquet, and a
                             SHA-256 of the manifest itself
    DIR/.lock                held by the one client working on the folder (:mod:`.lock`)
    DIR/spec.toml            the spec file as given (for people; the manifest is what counts)
    DIR/samples.parquet      the sample table: sample, every parameter (factor for relative ones),
                             and "u:<parameter>" (the design's coordinate in [0, 1])
    DIR/results/part-*.parquet   result rows, one per (sample, variant)
    DIR/results/_journal-*.jsonl rows not yet in a part (pyarrow and DuckDB globs skip them)
    DIR/quarantine/          damaged files moved aside by ``auvcosim campaign repair DIR``

Rows reach the store one by one as runs finish: each is appended to the journal
with a checksum of its line and flushed at once, so a crash of the client loses
only the runs in flight. Every ``part_rows`` rows (and when the store closes)
the journal's rows become a Parquet part: the part is written under a hidden
name, its SHA-256 is recorded in the manifest (written atomically: the commit
point), then the part takes its name and the journal is deleted. A crash
between any two of these steps is undone or completed when the folder is next
opened: a part is either listed with its hash or absent.

Verification
------------
Every open (:class:`ResultStore`, :func:`read_results`, :func:`read_samples`)
checks the manifest's own hash, each part's and ``samples.parquet``'s SHA-256,
each journal line's checksum, and that every row's (sample, variant) belongs
to the design and appears once. A damaged file raises :class:`DamagedStore`
naming it; ``auvcosim campaign repair DIR`` (:func:`repair`) moves damaged parts
and journals into ``DIR/quarantine/`` so their pairs run again on the next
``campaign run``.

Read a store with ``pandas.read_parquet(DIR / "results")`` or DuckDB's
``SELECT * FROM read_parquet('DIR/results/*.parquet')`` (unverified), or with
:func:`read_results` (verified).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute
import pyarrow.parquet as pq

from .lock import in_use

__all__ = [
    "ResultStore",
    "StoreError",
    "DamagedStore",
    "read_results",
    "read_samples",
    "read_manifest",
    "row_schema",
    "repair",
    "MANIFEST",
]

MANIFEST = "campaign.json"
SAMPLES = "samples.parquet"
QUARANTINE = "quarantine"
STORE_FORMAT = 2  # 1: parts without checksums (adopted, then verified, on the first open by a writer)
PART_ROWS = 500  # assumed: rows per Parquet part; ~1 part per minute of a 2-worker campaign of 200 s runs
STATUS = ("ok", "diverged", "failed")
_JOURNAL = re.compile(r"_journal-(?P<tag>[0-9A-Za-z-]+)\.jsonl")
_PART = re.compile(r"part-(?P<tag>[0-9A-Za-z-]+)\.parquet")
_LINE_SUM = 16  # hex digits of a journal line's SHA-256 kept as its checksum
# failed rows written by earlier versions for faults of the worker's environment, not of the run:
# they are not results, and the next run redoes their pairs
_ENVIRONMENT_ROW = re.compile(
    r"^(the run function raised (OSError|PermissionError|FileNotFoundError|IsADirectoryError|NotADirectoryError"
    r"|BlockingIOError|InterruptedError)\b|the run host could not load the system|the run host did not start"
    r"|RuntimeError: the system \w+ has not reached this worker)"
)


class StoreError(ValueError):
    """An output folder that cannot take this campaign (another spec, another system)."""


class DamagedStore(StoreError):
    """A campaign folder whose files fail verification."""


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _atomic_write(path: Path, write) -> None:
    """Write through ``write(tmp)`` to a temporary file beside ``path``, then rename it over ``path``.

    The rename replaces a symlink at ``path`` instead of writing through it.
    """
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


# --------------------------------------------------------------------------- the manifest


def _manifest_digest(manifest: dict) -> str:
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode("utf-8")).hexdigest()


def _write_manifest(folder: Path, manifest: dict) -> None:
    manifest["manifest_sha256"] = _manifest_digest(manifest)
    text = json.dumps(manifest, indent=1)  # keeps spec order
    _atomic_write(folder / MANIFEST, lambda p: Path(p).write_text(text, "utf-8"))


def read_manifest(folder: str | os.PathLike) -> dict:
    """The verified manifest of a campaign folder (:class:`StoreError` if there is none, :class:`DamagedStore`)."""
    path = Path(folder) / MANIFEST
    try:
        if path.stat().st_size > 64 << 20:  # assumed: a manifest of 10^4 parts is a few MB
            raise DamagedStore(f"{path}: is {path.stat().st_size} bytes, far too large for a manifest; damaged")
        manifest = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        raise StoreError(f"{folder}: not a campaign folder (no {MANIFEST})") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise DamagedStore(f"{path}: damaged, cannot be read ({type(exc).__name__}: {exc})") from None
    if not isinstance(manifest, dict):
        raise DamagedStore(f"{path}: damaged, not a JSON object")
    fmt = manifest.get("store_format", 1)
    if fmt != 1 or "manifest_sha256" in manifest:
        if manifest.get("manifest_sha256") != _manifest_digest(manifest):
            raise DamagedStore(
                f"{path}: damaged (its content does not match its SHA-256): the folder's results cannot be "
                "verified without it; restore campaign.json from a backup or run the campaign into a new folder"
            )
    for key in ("spec", "parameters", "metrics", "variants", "n_samples"):
        if key not in manifest and not (key == "n_samples" and fmt == 1):
            raise DamagedStore(f"{path}: damaged, has no {key!r}")
    return manifest


def _design(manifest: dict) -> tuple[int | None, list[str]]:
    n = manifest.get("n_samples")
    return (int(n) if n is not None else None), [str(v) for v in manifest["variants"]]


def _runs_mask(manifest: dict, n: int) -> np.ndarray:
    """Per sample of the table, whether the design runs it (``design.only``; every sample without it)."""
    only = manifest.get("spec", {}).get("design", {}).get("only")
    if only is None:
        return np.ones(n, dtype=bool)
    mask = np.zeros(n, dtype=bool)
    idx = np.asarray([int(s) for s in only], dtype=np.int64)
    mask[idx[(idx >= 0) & (idx < n)]] = True
    return mask


# --------------------------------------------------------------------------- journals


def _journal_line(row: dict) -> str:
    text = json.dumps(row)
    return f"{text}\t{hashlib.sha256(text.encode('utf-8')).hexdigest()[:_LINE_SUM]}\n"


def _journal_rows(path: Path, legacy: bool = False) -> tuple[list[dict], str | None]:
    """Rows of a journal and the problem of its first damaged line (None if none).

    ``legacy``: lines without a checksum (store format 1) are accepted.

    A last line without its newline is a write torn by a crash: dropped (that run is redone).
    """
    rows: list[dict] = []
    with open(path, "rb") as f:
        data = f.read()
    lines = data.split(b"\n")
    for i, raw in enumerate(lines[:-1]):
        try:
            line = raw.decode("utf-8")
            text, _, check = line.rpartition("\t")
            if not text:
                if not legacy:
                    return rows, f"line {i + 1} has no checksum"
                rows.append(json.loads(line))  # a line of store format 1
                continue
            if hashlib.sha256(text.encode("utf-8")).hexdigest()[:_LINE_SUM] != check:
                return rows, f"line {i + 1} does not match its checksum"
            row = json.loads(text)
            if not isinstance(row, dict):
                return rows, f"line {i + 1} is not a row"
            rows.append(row)
        except (UnicodeDecodeError, ValueError, RecursionError):
            return rows, f"line {i + 1} cannot be read"
    return rows, None


# --------------------------------------------------------------------------- verification


@dataclass
class _Source:
    path: Path
    kind: str  # "part", "pending" (a listed part still under its hidden name), "journal", "legacy"
    table: Any = None  # pyarrow.Table of its rows (key columns, or all)


@dataclass
class Inspection:
    """What a folder's results hold: the sources to believe, damaged files, and leftovers of a crash."""

    sources: list[_Source] = field(default_factory=list)
    damaged: list[tuple[Path, str]] = field(default_factory=list)
    leftovers: list[Path] = field(default_factory=list)  # safe to delete (their rows are elsewhere)
    renames: list[tuple[Path, Path]] = field(default_factory=list)  # pending part -> its name
    journals_to_parts: list[Path] = field(default_factory=list)
    unlisted: bool = False


def _pending(part: Path) -> Path:
    return part.with_name(f".{part.name}.pending")


def _read(path: Path, schema: pa.Schema, columns: list[str] | None) -> pa.Table:
    f = pq.ParquetFile(path)
    got = f.schema_arrow
    if not got.equals(schema):
        raise ValueError("its columns are not those of this campaign's rows")
    return f.read(columns=columns)


def inspect(folder: Path, manifest: dict, *, columns: list[str] | None = None) -> Inspection:
    """Verify the results of ``folder`` without changing anything.

    ``columns`` selects what is read of each believed source (default: every column).
    """
    schema = row_schema(manifest["parameters"], manifest["metrics"])
    results = folder / "results"
    entries: dict[str, dict] | None = manifest.get("parts")
    legacy = entries is None
    entries = entries or {}
    replaced = {r for e in entries.values() for r in e.get("replaces", ())}
    out = Inspection()
    on_disk = {p.name: p for p in results.glob("part-*.parquet")} if results.is_dir() else {}
    journals = {}
    for j in sorted(results.glob("_journal-*.jsonl")) if results.is_dir() else []:
        m = _JOURNAL.fullmatch(j.name)
        if m is None:
            out.damaged.append((j, "is not a journal of this store (unexpected name)"))
            continue
        journals[m.group("tag")] = j
    committed: set[str] = set()  # tags whose rows are in a verified part
    for name, entry in entries.items():
        part = results / name
        tag = _PART.fullmatch(name).group("tag") if _PART.fullmatch(name) else name  # type: ignore[union-attr]
        candidates = [(part, "part"), (_pending(part), "pending")]
        found = False
        for path, kind in candidates:
            if not path.exists():
                continue
            found = True
            try:
                digest = file_sha256(path)
            except FileNotFoundError:  # renamed from its hidden name just now
                out.damaged.append((path, "vanished while it was read (a client is writing the folder)"))
                break
            if digest != entry.get("sha256"):
                if tag in journals:  # written again from its journal below
                    out.leftovers.append(path)
                else:
                    out.damaged.append((path, "does not match its SHA-256 in campaign.json (damaged on disk)"))
                break
            try:
                table = _read(path, schema, columns)
            except Exception as exc:  # a verified file that is not a readable part: written damaged
                out.damaged.append((path, f"cannot be read as a results part ({type(exc).__name__})"))
                break
            out.sources.append(_Source(path, kind, table))
            committed.add(tag)
            if kind == "pending":
                out.renames.append((path, part))
            break
        if not found and tag not in journals:
            out.damaged.append((part, "is listed in campaign.json but missing"))
    for name, path in sorted(on_disk.items()):
        if name in entries:
            continue
        m = _PART.fullmatch(name)
        if name in replaced or (m is not None and m.group("tag") in journals):
            out.leftovers.append(path)  # superseded, or its journal is still there and is the truth
        elif legacy:
            try:
                out.sources.append(_Source(path, "legacy", _read(path, schema, columns)))
            except Exception as exc:
                out.damaged.append((path, f"cannot be read as a results part ({type(exc).__name__})"))
        else:
            out.damaged.append((path, "is not recorded in campaign.json (not written by this campaign's store)"))
    for tag, j in journals.items():
        if tag in committed or j.name in replaced:
            out.leftovers.append(j)
            continue
        try:
            rows, problem = _journal_rows(j, legacy=legacy)
        except FileNotFoundError:  # its rows just became a part, which the manifest read above did not list
            out.damaged.append((j, "vanished while it was read (a client is writing the folder)"))
            continue
        except OSError as exc:
            out.damaged.append((j, f"cannot be read ({exc.strerror})"))
            continue
        if problem:
            out.damaged.append((j, f"is damaged: {problem}"))
            continue
        try:
            table = pa.Table.from_pylist(rows, schema=schema)
        except (pa.ArrowException, TypeError, ValueError) as exc:
            out.damaged.append((j, f"holds a row that does not fit this campaign ({type(exc).__name__})"))
            continue
        out.sources.append(_Source(j, "journal", table.select(columns) if columns else table))
        out.journals_to_parts.append(j)
    listed_pending = {_pending(results / name).name for name in entries}
    for p in results.glob(".*") if results.is_dir() else []:
        if p.name not in listed_pending:
            out.leftovers.append(p)  # a part whose write never reached the manifest (its journal is still there)
    _check_rows(out, manifest)
    return out


def _check_rows(out: Inspection, manifest: dict) -> None:
    """Move sources with rows outside the design, repeated pairs or unknown statuses to ``damaged``."""
    n, variants = _design(manifest)
    index = {v: i for i, v in enumerate(variants)}
    if n is None:  # a manifest of store format 1 without n_samples: no upper bound to check
        n = 1 + max((int(pa.compute.max(s.table.column("sample")).as_py() or 0) for s in out.sources), default=0)
    owner = np.full((n, len(variants)), -1, dtype=np.int32)  # pair -> index of the source holding it
    runs = _runs_mask(manifest, n)
    keep = []
    for k, src in enumerate(out.sources):
        t = src.table
        samples = np.asarray(t.column("sample").fill_null(-1).to_numpy(zero_copy_only=False), dtype=np.int64)
        names = t.column("variant").to_pylist()
        vidx = np.array([index.get(v, -1) for v in names], dtype=np.int64)
        status = t.column("status").to_pylist() if "status" in t.column_names else ["ok"] * len(names)
        problem = None
        bad = np.flatnonzero((vidx < 0) | (samples < 0) | (samples >= n))
        if not bad.size:  # a sample of the table that design.only leaves out is outside the design too
            bad = np.flatnonzero(~runs[samples])
        if bad.size:
            i = int(bad[0])
            problem = f"holds a row outside the design (sample {int(samples[i])}, variant {names[i]!r})"
        else:
            wrong = [i for i, st in enumerate(status) if st not in STATUS]
            flat = samples * len(variants) + vidx
            uniq, first, counts = np.unique(flat, return_index=True, return_counts=True)
            taken = owner[samples, vidx]
            if wrong:
                i = wrong[0]
                problem = (
                    f"holds a row of unknown status {status[i]!r} (sample {int(samples[i])}, variant {names[i]!r})"  # noqa: E501
                )
            elif (counts > 1).any():
                i = int(first[np.flatnonzero(counts > 1)[0]])
                problem = f"repeats (sample {int(samples[i])}, variant {names[i]!r})"
            elif (taken >= 0).any():
                i = int(np.flatnonzero(taken >= 0)[0])
                other = out.sources[int(taken[i])].path.name
                problem = f"repeats (sample {int(samples[i])}, variant {names[i]!r}), already in {other}"
        if problem is None:
            owner[samples, vidx] = k
            keep.append(src)
        else:
            out.damaged.append((src.path, problem))
            out.journals_to_parts = [j for j in out.journals_to_parts if j != src.path]
    out.sources = keep


def damage_message(folder: Path, damaged: list[tuple[Path, str]]) -> str:
    path, reason = damaged[0]
    more = f" (and {len(damaged) - 1} more damaged files)" if len(damaged) > 1 else ""
    return (
        f"{path.relative_to(folder) if path.is_relative_to(folder) else path} {reason}{more}; nothing was "
        f"reported from it. Run `auvcosim campaign repair {folder}` to move damaged files into "
        f"{folder / QUARANTINE} (their runs are redone by the next `campaign run`)"
    )


# --------------------------------------------------------------------------- the writer


class ResultStore:
    """Open (create or resume) the results store in ``folder`` for one campaign.

    The caller holds the folder's lock (:class:`auvcosim.campaign.lock.FolderLock`).

    Parameters
    ----------
    folder : path-like
        Output folder; created if needed.
    manifest : dict
        What this campaign is (see :func:`auvcosim.campaign.engine.prepare`):
        must hold ``spec``, ``spec_sha256``, ``system_sha256``, ``parameters``
        (name -> dtype), ``metrics`` (column names), ``variants``, ``n_samples``.
    spec_text : str, optional
        The spec file's text, kept as ``spec.toml``.
    samples : pyarrow.Table, optional
        The sample table: written as ``samples.parquet`` when the folder is new,
        or to replace a damaged one when it is the same table (``samples_sha256``).
    part_rows : int
        Rows per Parquet part.
    log : callable, optional
        Receives notes on what the opening did (leftovers of a crash, adopted parts).

    Raises
    ------
    StoreError
        If the folder holds another campaign (a different spec or system):
        the message says which fields differ.
    DamagedStore
        If a file of the folder fails verification.
    """

    def __init__(
        self,
        folder,
        manifest: dict,
        *,
        spec_text: str | None = None,
        samples=None,
        part_rows=PART_ROWS,
        log=None,
    ):
        self.folder = Path(folder)
        self.results = self.folder / "results"
        self.part_rows = int(part_rows)
        self.schema = row_schema(manifest["parameters"], manifest["metrics"])
        self._names = list(self.schema.names)
        self._log = log or (lambda _msg: None)
        existing = self.folder / MANIFEST
        if existing.exists():
            old = read_manifest(self.folder)
            self._check_same(old, manifest)
            self.manifest = old
            # the design computed again gave the same table: it may replace a damaged samples.parquet
            self._same_table = old.get("samples_sha256") == manifest.get("samples_sha256")
            self._check_samples(samples)
        else:
            if self.folder.exists() and any(p.name not in (".DS_Store", ".lock") for p in self.folder.iterdir()):
                raise StoreError(
                    f"{self.folder}: exists and is not empty but holds no campaign ({MANIFEST}); "
                    "choose a new or empty folder"
                )
            self.folder.mkdir(parents=True, exist_ok=True)
            self.manifest = dict(manifest, store_format=STORE_FORMAT, created=_now(), parts={}, files={})
            if samples is not None:
                _atomic_write(self.folder / SAMPLES, lambda p: pq.write_table(samples, p))
                self.manifest["files"][SAMPLES] = file_sha256(self.folder / SAMPLES)
            if spec_text is not None:
                _atomic_write(self.folder / "spec.toml", lambda p: Path(p).write_text(spec_text, "utf-8"))
            _write_manifest(self.folder, self.manifest)
        self.results.mkdir(exist_ok=True)
        # unique per opening: two openings in one second by one process never share a part's name
        self._tag = f"{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{os.getpid()}-{os.urandom(3).hex()}"
        self._seq = 0
        self._buffer: list[dict] = []
        self._journal: Any = None
        n, self._variants = _design(self.manifest)
        self._vindex = {v: i for i, v in enumerate(self._variants)}
        self._n = n if n is not None else 0
        self._runs = _runs_mask(self.manifest, self._n)
        self._done = np.zeros((self._n, len(self._variants)), dtype=bool)
        self._open()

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

    def _check_samples(self, samples) -> None:
        path = self.folder / SAMPLES
        files = self.manifest.setdefault("files", {})
        want = files.get(SAMPLES)
        ok = path.is_file() and (want is None or file_sha256(path) == want)
        if ok and want is not None:
            return
        if not ok and samples is not None and self._same_table:
            _atomic_write(path, lambda p: pq.write_table(samples, p))
            self._log(f"{path}: was damaged or missing; written again from the design (the same sample table)")
        elif not ok:
            raise DamagedStore(f"{path}: {_samples_problem(path, want)}")
        files[SAMPLES] = file_sha256(path)  # adopted (store format 1) or rewritten
        _write_manifest(self.folder, self.manifest)

    # -- opening --------------------------------------------------------------------------
    def _open(self) -> None:
        found = inspect(self.folder, self.manifest, columns=["sample", "variant", "status", "message"])
        if found.damaged:
            raise DamagedStore(damage_message(self.folder, found.damaged))
        entries = self.manifest.setdefault("parts", {})
        moved = dict(found.renames)
        for hidden, named in found.renames:
            os.replace(hidden, named)
        for source in found.sources:
            source.path = moved.get(source.path, source.path)
        adopted = [s for s in found.sources if s.kind == "legacy"]
        for src in adopted:
            entries[src.path.name] = {"sha256": file_sha256(src.path), "rows": src.table.num_rows}
        if adopted:
            self.manifest["store_format"] = STORE_FORMAT
            _write_manifest(self.folder, self.manifest)
            self._log(f"{self.folder}: recorded the SHA-256 of {len(adopted)} parts written by an earlier version")
        for p in found.leftovers:
            p.unlink(missing_ok=True)
        # journals left by a crash become parts (through the normal flush: hidden, manifest, rename), and so
        # do the parts holding environment faults recorded as failed rows by earlier versions, without those rows
        replaces: list[str] = []
        for src in found.sources:
            t = src.table
            env = {
                i
                for i, (st, m) in enumerate(zip(t.column("status").to_pylist(), t.column("message").to_pylist()))
                if st == "failed" and _ENVIRONMENT_ROW.match(m or "")
            }
            samples = np.asarray(t.column("sample").to_numpy(zero_copy_only=False), dtype=np.int64)
            vidx = np.array([self._vindex[v] for v in t.column("variant").to_pylist()], dtype=np.int64)
            keep = np.ones(len(samples), dtype=bool)
            keep[list(env)] = False
            self._done[samples[keep], vidx[keep]] = True
            if src.kind == "journal":
                rows = _journal_rows(src.path, legacy=True)[0]
                self._buffer += [r for i, r in enumerate(rows) if i not in env]
                replaces.append(src.path.name)
            elif env:
                rows = pq.read_table(src.path).to_pylist()
                self._buffer += [r for i, r in enumerate(rows) if i not in env]
                replaces.append(src.path.name)
                self._log(
                    f"{src.path.name}: {len(env)} rows were faults of a worker's environment recorded as failed by "
                    "an earlier version; their runs are redone"
                )
        if self._buffer:
            self.flush(replaces=replaces)

    # -- writing --------------------------------------------------------------------------
    def done(self) -> set[tuple[int, str]]:
        """(sample, variant) pairs that have a row."""
        s, v = np.nonzero(self._done)
        return {(int(a), self._variants[b]) for a, b in zip(s, v)}

    def n_done(self) -> int:
        return int(self._done.sum())

    def n_runs(self) -> int:
        """Runs of the design: the samples it runs (``design.only``, else the table's) x the variants."""
        return int(self._runs.sum()) * len(self._variants)

    def missing(self) -> Iterator[tuple[int, str]]:
        """(sample, variant) pairs without a row, sample by sample in spec order of the variants (lazily)."""
        for s in np.flatnonzero(self._runs).tolist():
            row = self._done[s]
            if not row.all():
                for j in np.flatnonzero(~row):
                    yield s, self._variants[int(j)]

    def _journal_path(self, seq: int) -> Path:
        return self.results / f"_journal-{self._tag}-{seq:05d}.jsonl"

    def _part_path(self, tag: str) -> Path:
        return self.results / f"part-{tag}.parquet"

    def append(self, row: dict) -> None:
        """Add one result row (flushed to the journal before returning)."""
        s, v = int(row["sample"]), str(row["variant"])
        if v not in self._vindex or not 0 <= s < self._n or not self._runs[s]:
            raise StoreError(f"sample {s}, variant {v!r}: not a pair of this campaign's design")
        if self._done[s, self._vindex[v]]:
            raise StoreError(f"sample {s}, variant {v!r}: already has a row")
        if row.get("status") not in STATUS:
            raise ValueError(f"status {row.get('status')!r} is not one of {', '.join(STATUS)}")
        clean = {n: _plain(row.get(n)) for n in self._names}
        if self._journal is None:
            self._journal = open(self._journal_path(self._seq), "a", encoding="utf-8")  # noqa: SIM115
        self._journal.write(_journal_line(clean))
        self._journal.flush()
        self._buffer.append(clean)
        self._done[s, self._vindex[v]] = True
        if len(self._buffer) >= self.part_rows:
            self.flush()

    def flush(self, replaces: list[str] | None = None) -> None:
        """Turn the journal's rows into a verified Parquet part."""
        if not self._buffer:
            return
        tag = f"{self._tag}-{self._seq:05d}"
        part = self._part_path(tag)
        pending = _pending(part)
        table = pa.Table.from_pylist(self._buffer, schema=self.schema)
        _atomic_write(pending, lambda p: pq.write_table(table, p))
        entries = self.manifest.setdefault("parts", {})
        entries[part.name] = {"sha256": file_sha256(pending), "rows": table.num_rows}
        if replaces:
            entries[part.name]["replaces"] = list(replaces)
            for name in replaces:
                entries.pop(name, None)
        _write_manifest(self.folder, self.manifest)  # the commit point
        os.replace(pending, part)
        for name in replaces or ():
            (self.results / name).unlink(missing_ok=True)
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


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def _samples_problem(path: Path, want: str | None) -> str:
    what = "is missing" if not path.is_file() else "does not match its SHA-256 in campaign.json (damaged on disk)"
    return (
        f"{what}; `auvcosim campaign run` with the campaign's spec (DIR/spec.toml) and the same library versions "
        "writes it again from the design"
    )


# --------------------------------------------------------------------------- readers


def read_results(folder: str | os.PathLike):
    """Every verified result row of a campaign folder as a pandas DataFrame (parts and journal), ordered.

    Rows are sorted by sample, then by the variants' order in the spec.

    Raises
    ------
    DamagedStore
        If any file fails verification (nothing is returned from unverified data).
    """
    folder = Path(folder)
    for _attempt in range(20):
        manifest = read_manifest(folder)
        found = inspect(folder, manifest)
        if not found.damaged or not in_use(folder):
            break
        # a client writing the folder may have committed a part between reading the manifest and the folder
        time.sleep(0.05)
    if found.damaged:
        raise DamagedStore(damage_message(folder, found.damaged))
    schema = row_schema(manifest["parameters"], manifest["metrics"])
    tables = [s.table for s in found.sources]
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    df = table.to_pandas()
    order = {v: i for i, v in enumerate(manifest["variants"])}
    df = df.assign(_v=df["variant"].map(order)).sort_values(["sample", "_v"], kind="stable").drop(columns="_v")
    return df.reset_index(drop=True)


def read_samples(folder: str | os.PathLike):
    """The verified sample table of a campaign folder as a pandas DataFrame."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    path = folder / SAMPLES
    want = manifest.get("files", {}).get(SAMPLES)
    if not path.is_file() or (want is not None and file_sha256(path) != want):
        raise DamagedStore(f"{path}: {_samples_problem(path, want)}")
    try:
        df = pq.read_table(path).to_pandas()
    except Exception as exc:  # an unverified (earlier version's) file that is not Parquet
        raise DamagedStore(f"{path}: cannot be read ({type(exc).__name__}); {_samples_problem(path, want)}") from None
    n = manifest.get("n_samples")
    if n is not None and (len(df) != n or df["sample"].tolist() != list(range(n))):
        raise DamagedStore(f"{path}: does not hold samples 0 to {n - 1}; {_samples_problem(path, want)}")
    return df


def repair(folder: str | os.PathLike, log=print) -> list[Path]:
    """Move every damaged part and journal of ``folder`` into ``folder/quarantine`` (the caller holds the lock).

    Their (sample, variant) pairs have no row afterwards, so the next ``campaign run`` redoes them.
    A damaged manifest or ``samples.parquet`` is not moved: :class:`DamagedStore` says what to do.

    Returns
    -------
    list of Path
        Where the quarantined files now are.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    moved = []
    found = inspect(folder, manifest, columns=["sample", "variant", "status"])
    if found.damaged:
        q = folder / QUARANTINE
        q.mkdir(exist_ok=True)
        entries = manifest.get("parts")
        for path, reason in found.damaged:
            name = path.name[1:] if path.name.startswith(".") else path.name
            dest = q / f"{_now().replace(':', '')}-{name}"
            os.replace(path, dest)
            if entries is not None:
                entries.pop(path.name.removeprefix(".").removesuffix(".pending"), None)
            (q / f"{dest.name}.why.txt").write_text(f"{path.relative_to(folder)} {reason}\n", "utf-8")
            log(f"{path.relative_to(folder)}: {reason}; moved to {dest.relative_to(folder)}")
            moved.append(dest)
        _write_manifest(folder, manifest)
    if not moved:
        log(f"{folder}: every results file verified; nothing to repair")
    else:
        log(f"{folder}: {len(moved)} files quarantined; the next `auvcosim campaign run` redoes their runs")
    read_samples(folder)  # DamagedStore if the sample table is damaged too: not a file to quarantine
    return moved


def finite_or_nan(x) -> float:
    """``float(x)``, or NaN for None and values that are not numbers."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan
