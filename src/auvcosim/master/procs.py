"""Recognise the files a dead process left behind: a process tag in their names.

A process that is killed (SIGKILL, an FMU that calls ``abort()``, a power cut) cannot remove
its temporary folders or finish the file it was writing. So every temporary folder and every
file being written carries the writer's *process tag* ``p<pid>s<start>`` in its name: the PID
and the process's start time (clock ticks since boot, field 22 of ``/proc/<pid>/stat``), which
together name one process even when PIDs are reused. A later process finds such names and
treats them as orphans when no process with that PID and start time exists.

Limits: processes in other PID namespaces (containers) sharing the same folder are not visible
here, so a folder shared by containers should not be used as ``temp_dir`` or output folder of
runs in several of them at once. Without ``/proc`` (not Linux) the start time is 0 and only the
PID is compared.
"""

from __future__ import annotations

import os
import re

__all__ = ["process_tag", "parse_tag", "is_alive", "TAG_PATTERN"]

TAG_PATTERN = r"p(\d+)s(\d+)"
_TAG = re.compile(TAG_PATTERN)


def _stat_fields(pid: int) -> list[str] | None:
    """Fields 3.. of ``/proc/<pid>/stat`` (state first); None if there is no such process, [] if unknown."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read().decode("ascii", "replace")
    except FileNotFoundError:
        return None
    except OSError:
        return []
    # the command name (field 2) is in parentheses and may contain spaces: split after the last ')'
    return stat[stat.rfind(")") + 2 :].split()


def _start_time(pid: int) -> int | None:
    """Start time of ``pid`` in clock ticks since boot; None if there is no such process; 0 if unknown."""
    fields = _stat_fields(pid)
    if fields is None:
        return None
    try:
        return int(fields[19])  # field 22 of the whole line
    except (IndexError, ValueError):
        return 0


def process_tag(pid: int | None = None) -> str:
    """``p<pid>s<start>`` of this process (or of ``pid``)."""
    pid = os.getpid() if pid is None else pid
    return f"p{pid}s{_start_time(pid) or 0}"


def parse_tag(text: str) -> tuple[int, int] | None:
    """``(pid, start)`` of the first process tag in ``text``, or None."""
    m = _TAG.search(text)
    return (int(m.group(1)), int(m.group(2))) if m else None


def is_alive(pid: int, start: int) -> bool:
    """True if the process that the tag names still runs (also when that cannot be known)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # exists, owned by someone else
    fields = _stat_fields(pid)
    if fields is None or fields[:1] in (["Z"], ["X"]):  # gone, or a zombie (dead, not yet reaped)
        return False
    now = _start_time(pid)
    if now is None:
        return False
    return start == 0 or now == 0 or now == start
