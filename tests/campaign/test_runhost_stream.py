"""The worker side of the run host protocol reads messages that arrive together.

The run host sends progress messages while a run goes and the row at its end. When the worker
process is slow to be scheduled (a loaded machine, niced workers), a progress message and the row
can sit in the pipe together; a buffered read of the first then takes both, and a ``select`` on
the pipe would not see the second: the row waited for the whole wall-time limit and the run was
recorded as a timeout. Seen in the boundary-layer grid campaign (2 of 50 runs stalled).
"""

import os
import pickle
import time

from auvcosim.campaign.runhost import _HEADER, RunHost


def _frame(obj):
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(data)) + data


class _Proc:  # the part of subprocess.Popen that RunHost._wait uses
    def __init__(self, stdout):
        self.stdout = stdout

    def wait(self):
        return 0


def test_a_row_that_arrives_with_a_progress_message_is_read_at_once():
    r, w = os.pipe()
    try:
        host = RunHost("unused:unused", {})
        host.proc = _Proc(os.fdopen(r, "rb"))  # buffered, as Popen's stdout is by default
        row = {"row": {"metrics": {"IAE": 1.5}, "status": "ok", "message": ""}}
        os.write(w, _frame({"progress": 12.5}) + _frame(row))  # both in the pipe before the first read
        seen = []
        t0 = time.monotonic()
        got = host._wait(5.0, on_progress=seen.append)
        assert got == row and seen == [12.5]
        assert time.monotonic() - t0 < 1.0  # not after the 5 s limit
    finally:
        os.close(w)
        host.proc.stdout.close()


def test_messages_split_across_reads_still_arrive_whole():
    r, w = os.pipe()
    try:
        host = RunHost("unused:unused", {})
        host.proc = _Proc(os.fdopen(r, "rb"))
        frames = _frame({"progress": 1.0}) + _frame({"progress": 2.0}) + _frame({"row": {"status": "ok"}})
        os.write(w, frames[:5])  # a part of the first header only
        seen = []
        os.write(w, frames[5:])
        assert host._wait(5.0, on_progress=seen.append) == {"row": {"status": "ok"}}
        assert seen == [1.0, 2.0]
        assert host._wait(0.2) is None  # nothing left: the limit passes
    finally:
        os.close(w)
        host.proc.stdout.close()
