"""Simulation results and their CSV files.

CSV format
----------
Comma-separated, UTF-8, one row per recorded time::

    # PARTIAL: stopped at t=0.5 s because component 'x': fmi2DoStep ...   <- only if the run failed
    time,plant.psi,rudder.delta,controller.mode
    # units: s,rad,rad,
    0,0.0,0.0,1
    0.1,0.0012,0.01,1

- line 1 (partial runs only): ``# PARTIAL: stopped at t=<t> s because <reason>``;
- the header: ``time`` then one ``component.variable`` per column (quoted
  by the :mod:`csv` rules if a name contains a comma or a quote);
- a comment line ``# units: `` followed by one unit per column, aligned
  with the header (empty if unknown);
- data rows: Real values with :func:`repr` (shortest text that reads back
  to the same float, ``nan``/``inf`` included), Integer values as integers,
  Boolean values as ``0``/``1``.

``pandas.read_csv(path, comment="#")`` and :meth:`Result.from_csv` read it
back. Files are written to a temporary file in the destination folder and
renamed when finished, so a file under the final name is never incomplete
unless it says ``# PARTIAL`` on its first line.
"""

from __future__ import annotations

import csv
import io
import os
import re
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from .procs import TAG_PATTERN, is_alive, process_tag

__all__ = ["Result", "CsvWriter", "PARTIAL_MARK", "UNITS_MARK"]

PARTIAL_MARK = "# PARTIAL:"
UNITS_MARK = "# units: "


def _csv_line(fields: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(fields))
    return buf.getvalue()


def _bool_text(value) -> str:
    return "1" if value else "0"


_FORMAT_BY_KIND = {"f": repr, "i": str, "u": str, "b": _bool_text}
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
        moved.append(target)
    return moved


class CsvWriter:
    """Write a result CSV through a temporary file that is renamed when finished.

    Parameters
    ----------
    path : path-like
        Final file name.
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
        self._fmt = [_FORMAT_BY_KIND[k] for k in kinds]
        self._kinds = list(kinds)
        self._file.write(_csv_line(names))
        self._file.write(UNITS_MARK + _csv_line(units))
        self._file.flush()

    def write_rows(self, rows: Iterable[Sequence]) -> None:
        """Append rows (each a sequence of values in column order)."""
        fmt = self._fmt
        self._file.write("".join(",".join([f(v) for f, v in zip(fmt, row)]) + "\n" for row in rows))

    def write_columns(self, columns: Sequence[Sequence]) -> None:
        """Append rows given column by column (equal lengths, in column order).

        Each column is formatted in one pass of C-level calls (``map``), which is several times
        faster per value than formatting row by row.
        """
        if not columns or not len(columns[0]):
            return
        texts = [list(map(_COLUMN_FORMAT[k], col)) for k, col in zip(self._kinds, columns)]
        self._file.write("\n".join(map(",".join, zip(*texts))) + "\n")
        self._file.flush()  # a process killed later still leaves every chunk handed over

    def finish(self, partial_reason: str | None = None) -> Path:
        """Close and rename to the final name; mark the file partial if a reason is given."""
        self._file.close()
        if partial_reason is None:
            os.replace(self._tmp, self.path)
            return self.path
        fd, marked = tempfile.mkstemp(
            prefix=f".{self.path.name}.{process_tag()}.", suffix=TEMP_SUFFIX, dir=self.path.parent
        )
        _plain_mode(fd)
        try:
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as out, open(self._tmp, encoding="utf-8") as src:
                out.write(f"{PARTIAL_MARK} {' '.join(partial_reason.splitlines())}\n")
                for chunk in iter(lambda: src.read(1 << 16), ""):
                    out.write(chunk)
            os.replace(marked, self.path)
        finally:
            for leftover in (self._tmp, Path(marked)):
                if leftover.exists():
                    leftover.unlink()
        return self.path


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
        return list(self.data.dtype.names)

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
        """Write the CSV format of the module docstring (atomically) and return the path."""
        names = self.names
        writer = CsvWriter(
            path, names, [self.units.get(n, "") for n in names], [self.data.dtype[n].kind for n in names]
        )
        try:
            writer.write_rows(self.data.tolist())
        except BaseException:
            writer.finish("writing the file failed")
            raise
        return writer.finish(self.meta.get("reason") if self.partial else None)

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> Result:
        """Read a CSV written by :meth:`to_csv` or by a run (all columns as float64)."""
        with open(path, encoding="utf-8", newline="") as f:
            lines = f.read().splitlines()
        reason = None
        if lines and lines[0].startswith(PARTIAL_MARK):
            reason = lines.pop(0)[len(PARTIAL_MARK) :].strip()
        names = next(csv.reader([lines[0]]))
        units = [""] * len(names)
        body = lines[1:]
        if body and body[0].startswith(UNITS_MARK):
            units = next(csv.reader([body.pop(0)[len(UNITS_MARK) :]]))
        rows = [tuple(float(x) for x in line.split(",")) for line in body if line and not line.startswith("#")]
        data = np.array(rows, dtype=[(n, "f8") for n in names])
        meta = {"partial": reason is not None, "reason": reason}
        return cls(data, dict(zip(names, units)), meta)
