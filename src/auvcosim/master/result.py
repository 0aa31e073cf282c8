"""Simulation results, their CSV files and the JSON sidecar beside each.

CSV format
----------
Comma-separated, UTF-8: one header line, then one row per recorded time, nothing else, so
``pandas.read_csv(path)``, ``numpy.genfromtxt(path, delimiter=",", names=True)`` and
``csv.DictReader`` read it with no options::

    time,plant.psi,rudder.delta,controller.mode
    0,0.0,0.0,1
    0.1,0.0012,0.01,1

- the header: ``time`` then one ``component.variable`` per column (quoted by the :mod:`csv`
  rules if a name contains a comma or a quote);
- data rows: Real values with :func:`repr` (shortest text that reads back to the same float,
  ``nan``/``inf`` included), Integer values as integers, Boolean values as ``0``/``1``.

Before pandas 3, pandas' default float parser (and its Python engine) is not correctly rounded
and may read a value 1 ulp off (e.g. ``0.30000000000000004`` as ``0.3``);
``pandas.read_csv(path, converters={name: float for name in names})`` gives every float back
bit for bit with any pandas, as numpy and :mod:`csv` do.

The CSV of a given run is byte-identical from one machine or Python version to another.

Sidecar (``<name>.json``)
-------------------------
Beside ``results.csv``, ``results.json`` holds what the CSV cannot (:data:`SIDECAR_FORMAT`):

``format``, ``csv``
    format tag and the CSV's file name;
``status``
    ``"complete"`` or ``"partial"``; ``outcome`` the run's ending (``complete``, ``failed``,
    ``interrupted``, ``timeout``, ``killed``), ``reason`` why it stopped early (else null),
    ``component`` the component to blame (or null), ``time`` the last communication point
    reached [s], ``rows`` the data rows in the CSV;
``columns``
    one ``{"name", "unit", "type"}`` per CSV column (``type``: Real, Integer, Boolean);
``run``
    system, parameter set, parameter overrides, algorithm, start/stop time, base step, output
    interval [s], steps planned and completed, decimation, communication order, warnings (what
    the master knows; absent for files written by a process that died);
``fmu_log``
    each component's log messages (bounded);
``timing``
    [s] start-up, stepping, total (varies from run to run, unlike the CSV);
``versions``
    auvcosim, Python, fmpy, numpy, platform.

Names: a partial result never has the final name
------------------------------------------------
Rows are written to a hidden temporary file in the destination folder
(``.<name>.<process tag>.<random>.partial``, see :mod:`.procs`). When the run ends:

- complete: renamed to ``results.csv``, sidecar ``results.json`` (status complete); a
  ``results.partial.csv``/``.json`` left by an earlier run of the same output is removed;
- not complete: renamed to ``results.partial.csv``, sidecar ``results.partial.json`` (status
  partial, with the reason); an earlier ``results.csv`` is left as it was (its sidecar
  describes its own run);
- the process died (SIGKILL, an FMU calling ``abort()``): the next run writing into that
  folder renames the hidden file to ``results.killed-p<pid>.partial.csv`` and writes its
  sidecar (outcome ``killed``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import re
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .procs import TAG_PATTERN, is_alive, process_tag

__all__ = [
    "Result",
    "CsvWriter",
    "SIDECAR_FORMAT",
    "sidecar_path",
    "partial_path",
    "read_sidecar",
    "versions",
]

SIDECAR_FORMAT = "auvcosim-result-sidecar/1"
_TYPE_OF_KIND = {"f": "Real", "i": "Integer", "u": "Integer", "b": "Boolean"}
_DTYPE_OF_TYPE = {"Real": "f8", "Integer": "i4", "Boolean": "?"}


def partial_path(final: Path) -> Path:
    """``results.csv`` -> ``results.partial.csv``: where a run that did not complete leaves its rows."""
    final = Path(final)
    return final.with_name(f"{final.stem}.partial{final.suffix}")


def sidecar_path(csv_path: Path) -> Path:
    """``results.csv`` -> ``results.json`` (``x.json`` -> ``x.json.meta.json``)."""
    csv_path = Path(csv_path)
    if csv_path.suffix.lower() == ".json":
        return csv_path.with_name(csv_path.name + ".meta.json")
    return csv_path.with_suffix(".json")


def versions() -> dict[str, str]:
    """Versions of what made a result (for the sidecar)."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for mod in ("auvcosim", "fmpy", "numpy"):
        try:
            out[mod] = str(__import__(mod).__version__)
        except Exception:  # noqa: BLE001 - a version is information, never a reason to fail
            out[mod] = "unknown"
    return out


def _json_safe(value):
    """Plain JSON: non-finite floats as strings, tuples as lists, unknown objects as text."""
    if isinstance(value, float):
        return value if value == value and value not in (float("inf"), float("-inf")) else repr(value)
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if value is None or isinstance(value, (str, int, bool)):
        return value
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return str(value)


def write_json_atomic(path: Path, document: dict) -> None:
    """Write ``document`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{process_tag()}.", suffix=".tmp", dir=path.parent)
    _plain_mode(fd)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(_json_safe(document), f, indent=1, sort_keys=False, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def read_sidecar(csv_path: str | os.PathLike) -> dict | None:
    """The sidecar of a results CSV, or None if there is none (or it is not readable JSON)."""
    try:
        with open(sidecar_path(Path(csv_path)), encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("format") == SIDECAR_FORMAT else None


def _csv_line(fields: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(fields))
    return buf.getvalue()


def _bool_text(value) -> str:
    return "1" if value else "0"


_FORMAT_BY_KIND: dict[str, Callable[[Any], str]] = {"f": repr, "i": str, "u": str, "b": _bool_text}
_COLUMN_FORMAT = {"f": float.__repr__, "i": int.__str__, "u": int.__str__, "b": _bool_text}


def _plain_mode(fd) -> None:
    """Give a mkstemp file (0600) the permissions of an ordinary new file (0666 less the umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)


TEMP_SUFFIX = ".partial"
_ORPHAN = re.compile(r"^\.(?P<name>.+)\." + TAG_PATTERN + r"\.[^.]+" + re.escape(TEMP_SUFFIX) + "$")


def orphan_name(final: Path, pid: int) -> Path:
    """Where a dead process's unfinished ``final`` goes: ``<stem>.killed-p<pid>.partial<suffix>``."""
    return final.with_name(f"{final.stem}.killed-p{pid}.partial{final.suffix}")


def recover_orphans(folder: Path) -> list[Path]:
    """Rename the files that dead processes were writing in ``folder`` so nobody mistakes them.

    A file being written is hidden (``.<name>.<process tag>.<random>.partial``); if its process
    died (killed, or an FMU that called ``abort()``), the file is renamed to
    :func:`orphan_name` (nothing is deleted: the rows it holds are still valid). Returns the new
    paths.
    """
    moved: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return moved
    for entry in entries:
        m = _ORPHAN.match(entry.name)
        if m is None or not entry.is_file(follow_symlinks=False):
            continue
        pid, start = int(m.group(2)), int(m.group(3))
        if is_alive(pid, start):
            continue
        target = orphan_name(Path(folder) / m.group("name"), pid)
        try:
            os.replace(entry.path, target)
        except OSError:
            continue
        rows = _count_rows(target)
        header = _header(target)
        try:
            write_json_atomic(
                sidecar_path(target),
                {
                    "format": SIDECAR_FORMAT,
                    "csv": target.name,
                    "status": "partial",
                    "outcome": "killed",
                    "reason": f"the process (PID {pid}) writing '{m.group('name')}' ended before finishing it "
                    "(killed, or an FMU crashed it); the rows it had written are kept",
                    "component": None,
                    "rows": rows,
                    "columns": [{"name": n, "unit": "", "type": ""} for n in header],
                    "recovered_by": process_tag(),
                    "versions": versions(),
                },
            )
        except OSError:
            pass
        moved.append(target)
    return moved


def _header(path: Path) -> list[str]:
    with open(path, encoding="utf-8", newline="") as f:
        return next(csv.reader([f.readline()]), [])


def _count_rows(path: Path) -> int:
    """Data rows of a file a dead process was writing; a last row cut by the kill is removed."""
    n = 0
    with open(path, "rb+") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            n += block.count(b"\n")
        size = f.seek(0, os.SEEK_END)
        tail = 0
        while tail < size:  # find the end of the last complete line
            step = min(1 << 16, size - tail)
            f.seek(size - tail - step)
            chunk = f.read(step)
            i = chunk.rfind(b"\n")
            if i >= 0:
                f.truncate(size - tail - step + i + 1)
                break
            tail += step
    return max(0, n - 1)


class CsvWriter:
    """Write a result CSV through a hidden temporary file; name it and its sidecar when finished.

    Parameters
    ----------
    path : path-like
        Final file name (a run that does not complete ends as :func:`partial_path`).
    names, units : sequence of str
        Column names (``time`` first) and units.
    kinds : sequence of str
        numpy dtype kind per column (``f``, ``i``, ``b``) for formatting.
    """

    def __init__(self, path: str | os.PathLike, names: Sequence[str], units: Sequence[str], kinds: Sequence[str]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        recover_orphans(self.path.parent)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.path.name}.{process_tag()}.", suffix=TEMP_SUFFIX, dir=self.path.parent
        )
        _plain_mode(fd)
        self._tmp = Path(tmp)
        self._file = os.fdopen(fd, "w", encoding="utf-8", newline="")
        self.names = list(names)
        self.units = list(units)
        self._fmt: list[Callable[[Any], str]] = [_FORMAT_BY_KIND[k] for k in kinds]
        self._kinds = list(kinds)
        self.rows = 0
        self.written: Path | None = None
        self._file.write(_csv_line(names))
        self._file.flush()

    def write_rows(self, rows: Iterable[Sequence]) -> None:
        """Append rows (each a sequence of values in column order)."""
        fmt = self._fmt
        lines = [",".join([f(v) for f, v in zip(fmt, row)]) + "\n" for row in rows]
        self._file.write("".join(lines))
        self.rows += len(lines)
        self._file.flush()

    def write_columns(self, columns: Sequence[Sequence]) -> None:
        """Append rows given column by column (equal lengths, in column order).

        Each column is formatted in one pass of C-level calls (``map``), which is several times
        faster per value than formatting row by row.
        """
        if not columns or not len(columns[0]):
            return
        texts = [list(map(_COLUMN_FORMAT[k], col)) for k, col in zip(self._kinds, columns)]
        self._file.write("\n".join(map(",".join, zip(*texts))) + "\n")
        self.rows += len(columns[0])
        self._file.flush()  # a process killed later still leaves every chunk handed over

    def columns_meta(self) -> list[dict]:
        return [
            {"name": n, "unit": u, "type": _TYPE_OF_KIND.get(k, "Real")}
            for n, u, k in zip(self.names, self.units, self._kinds)
        ]

    def finish(self, partial_reason: str | None = None, sidecar: dict | None = None) -> Path:
        """Close; rename to the final name (or :func:`partial_path` if a reason is given); write the sidecar.

        ``sidecar`` holds further entries of the sidecar (``outcome``, ``run``, ``fmu_log``, ...).
        Returns the CSV's path.
        """
        self._file.close()
        final = self.path if partial_reason is None else partial_path(self.path)
        doc: dict[str, Any] = {
            "format": SIDECAR_FORMAT,
            "csv": final.name,
            "status": "complete" if partial_reason is None else "partial",
            "outcome": "complete" if partial_reason is None else "failed",
            "reason": partial_reason,
            "component": None,
            "rows": self.rows,
            "columns": self.columns_meta(),
        }
        doc.update(sidecar or {})
        doc["versions"] = versions()
        try:
            # the sidecar first: a CSV under a final name always has its sidecar beside it
            write_json_atomic(sidecar_path(final), doc)
            os.replace(self._tmp, final)
        finally:
            if self._tmp.exists():
                self._tmp.unlink()
        if partial_reason is None:  # a partial result of an earlier run of this output is superseded
            stale = partial_path(self.path)
            for leftover in (stale, sidecar_path(stale)):
                if leftover.exists():
                    leftover.unlink()
        self.written = final
        return final

    def update_sidecar(self, entries: dict) -> None:
        """Add entries to the sidecar of the finished file (e.g. the run's metadata)."""
        if self.written is None:
            return
        path = sidecar_path(self.written)
        try:
            with open(path, encoding="utf-8") as f:
                doc = json.load(f)
        except (OSError, ValueError):
            return
        doc.update(entries)
        write_json_atomic(path, doc)


class Result:
    """Recorded values of one run.

    Attributes
    ----------
    data : numpy.ndarray
        Structured array, one row per recorded time; field ``time`` [s] then
        one field per ``component.variable`` (float64 for Real, int32 for
        Integer/Enumeration, bool for Boolean).
    units : dict of str to str
        Unit per field (``""`` if unknown).
    meta : dict
        ``algorithm``, ``parameter_set``, ``start_time``, ``stop_time``,
        ``base_step``, ``output_interval``, ``steps`` (macro steps
        completed), ``partial`` (bool), ``reason`` (why a partial run
        stopped, else None), ``decimation`` (component -> factor),
        ``order`` (communication order), ``warnings`` (list of str),
        ``timing`` ([s]: ``load_s`` opening the system, ``instantiate_s``,
        ``initialize_s``, ``steps_s`` and ``steps_cpu_s`` the stepping loop in
        wall and process CPU time, ``run_s`` and ``run_cpu_s`` the whole run).
    fmu_log : dict of str to list of str
        Log messages received from each component (bounded per component).

    Examples
    --------
    >>> r = simulate("system.ssp")                          # doctest: +SKIP
    >>> r["plant.psi"][-1], r.units["plant.psi"]            # doctest: +SKIP
    """

    def __init__(
        self, data: np.ndarray, units: dict[str, str], meta: dict, fmu_log: dict[str, list[str]] | None = None
    ):
        self.data = data
        self.units = units
        self.meta = meta
        self.fmu_log = fmu_log or {}

    @property
    def names(self) -> list[str]:
        """Field names, ``time`` first."""
        return list(self.data.dtype.names or ())

    @property
    def time(self) -> np.ndarray:
        """The ``time`` column [s]."""
        return self.data["time"]

    @property
    def partial(self) -> bool:
        """True if the run stopped before its stop time."""
        return bool(self.meta.get("partial", False))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def __len__(self) -> int:
        return len(self.data)

    def __repr__(self) -> str:
        state = "partial " if self.partial else ""
        return f"<{state}Result: {len(self)} rows x {len(self.names)} columns, algorithm={self.meta.get('algorithm')}>"

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the CSV and sidecar of the module docstring; returns the CSV's path.

        A partial result is written as :func:`partial_path` of ``path``.
        """
        names = self.names
        writer = CsvWriter(
            path, names, [self.units.get(n, "") for n in names], [self.data.dtype[n].kind for n in names]
        )
        try:
            writer.write_rows(self.data.tolist())
        except BaseException:
            writer.finish("writing the file failed")
            raise
        meta = dict(self.meta)
        sidecar = {
            "outcome": meta.get("status", "failed" if self.partial else "complete"),
            "component": meta.get("component"),
            "time": float(self.time[-1]) if len(self) else None,
            "run": {k: v for k, v in meta.items() if k not in ("timing", "partial", "reason", "status")},
            "fmu_log": self.fmu_log,
            "timing": meta.get("timing", {}),
        }
        return writer.finish(self.meta.get("reason") if self.partial else None, sidecar)

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> Result:
        """Read a results CSV (and its sidecar, if there is one).

        Column types and units come from the sidecar (Integer and Boolean columns as int32 and
        bool); without a sidecar every column is float64 with unknown unit. ``meta`` holds the
        sidecar's ``run`` entries, ``partial``, ``status`` and ``reason``.
        """
        path = Path(path)
        side = read_sidecar(path)
        with open(path, encoding="utf-8", newline="") as f:
            reader = csv.reader(f)
            names = next(reader, None)
            if not names:
                raise ValueError(f"file '{path}': no header line; not a results CSV")
            rows = [row for row in reader if row]
        types = {}
        units = {n: "" for n in names}
        if side is not None:
            for col in side.get("columns", []):
                if isinstance(col, dict) and col.get("name") in units:
                    units[col["name"]] = col.get("unit") or ""
                    types[col["name"]] = _DTYPE_OF_TYPE.get(str(col.get("type")), "f8")
        dtype = [(n, types.get(n, "f8")) for n in names]
        for i, row in enumerate(rows):
            if len(row) != len(names):
                raise ValueError(f"file '{path}': data row {i + 1} has {len(row)} values for {len(names)} columns")
        columns = list(zip(*rows)) if rows else [()] * len(names)
        data = np.zeros(len(rows), dtype=dtype)
        for (name, dt), col in zip(dtype, columns):
            values = np.array([float(x) for x in col], dtype="f8")
            data[name] = values.astype(bool) if dt == "?" else values.astype(dt)
        if side is not None:
            meta = dict(side.get("run") or {})
            meta.update(
                partial=side.get("status") != "complete",
                status=side.get("outcome"),
                reason=side.get("reason"),
                timing=side.get("timing", {}),
            )
            fmu_log = side.get("fmu_log") or {}
        else:
            partial = path.name.endswith(".partial" + path.suffix) or ".killed-p" in path.name
            meta = {"partial": partial, "reason": "no sidecar; judged by the file name" if partial else None}
            fmu_log = {}
        return cls(data, units, meta, fmu_log)
