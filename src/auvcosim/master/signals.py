"""SIGINT and SIGTERM during a run: the handler only records the signal; the master takes it between
FMU calls (:class:`StopFlag`), so no exception is ever raised inside an FMU's code.

The time limit (:mod:`.watchdog`) stops a run through the same flag. What a user sees:
docs/master.md, "Interruptions (SIGINT, SIGTERM)".
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "StopFlag", "Terminated", "TimeLimitReached", "TIME_LIMIT", "interruption", "taking_signals"]

TIME_LIMIT = -1
"""The stop request of the time limit (a signal's is its number)."""


class Interrupted(KeyboardInterrupt):
    """A run (or the program) interrupted by SIGINT or SIGTERM, taken between FMU calls.

    Attributes
    ----------
    signum : int
    """

    def __init__(self, signum: int):
        super().__init__(f"received {signal.Signals(signum).name}")
        self.signum = signum

    def __reduce__(self):  # pickled by the number (a campaign's worker process may send it back)
        return (type(self), (self.signum,))


class Terminated(Interrupted):
    """SIGTERM received during a run: handled like Ctrl-C (an interrupted run)."""


class TimeLimitReached(BaseException):
    """The loop took the time limit's stop request between FMU calls (internal)."""


def interruption(signum: int) -> Interrupted:
    """The exception that reports ``signum``."""
    return Terminated(signum) if signum == signal.SIGTERM else Interrupted(signum)


class StopFlag:
    """Why a run should stop, set by a signal handler or the watchdog thread, read by the loop.

    ``cell[0]`` is 0 while the run may go on, else the first request: a signal number or
    :data:`TIME_LIMIT`. The loop tests ``cell[0]`` once per macro step.
    ``forced`` is True when a second signal came before the first was taken (see
    :func:`taking_signals`).
    """

    __slots__ = ("cell", "forced")

    def __init__(self) -> None:
        self.cell = [0]
        self.forced = False

    def request(self, why: int) -> None:
        if not self.cell[0]:
            self.cell[0] = why

    @property
    def signum(self) -> int | None:
        """The signal that asked the run to stop, or None."""
        why = self.cell[0]
        return why if why > 0 else None

    def take(self) -> None:
        """Raise what the request says (nothing if there is none): :class:`Interrupted`,
        :class:`Terminated` or :class:`TimeLimitReached`."""
        global _pending
        why = self.cell[0]
        if not why:
            return
        if why == TIME_LIMIT:
            raise TimeLimitReached
        if _pending == why:
            _pending = 0  # taken
        raise interruption(why)


_pending = 0  # a signal received while taking_signals is active and not taken yet
_depth = 0
_installed: dict[signal.Signals, object] = {}
_flags: list[StopFlag] = []


def _on_signal(signum, frame) -> None:
    global _pending
    if _pending:
        # a second signal before the master took the first (a call that does not return, e.g. a
        # Python FMU looping for ever): interrupt at once, wherever the main thread is
        _pending = 0
        for flag in _flags:
            flag.forced = True
        raise interruption(signum)
    _pending = signum
    for flag in _flags:
        flag.request(signum)


@contextlib.contextmanager
def taking_signals(flag: StopFlag | None = None) -> Iterator[None]:
    """While the block runs, SIGINT and SIGTERM only request ``flag`` (and any enclosing run's) to stop.

    Installed in the main thread only, and only over Python's own SIGINT handler and the default
    SIGTERM action: a program's own handler (or an ignored signal) is left alone. Blocks nest:
    the outermost installs and restores the handlers, and a signal received before a flag is
    given to an inner block is passed on to it. A second signal arriving before the first was
    taken raises at once (see :class:`StopFlag` ``forced``). A signal received but not taken by
    the time the outermost block ends (the run had finished) is raised there.
    """
    global _depth, _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = _depth == 0
    if outer:
        _pending = 0
        for sig, default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
            try:
                if signal.getsignal(sig) == default:
                    signal.signal(sig, _on_signal)
                    _installed[sig] = default
            except (ValueError, OSError):
                pass
    _depth += 1
    if flag is not None:
        _flags.append(flag)
        if _pending:
            flag.request(_pending)
    completed = False
    try:
        yield
        completed = True
    finally:
        if flag is not None:
            _flags.remove(flag)
        _depth -= 1
        if outer:
            for sig, previous in _installed.items():
                signal.signal(sig, previous)  # type: ignore[arg-type]
            _installed.clear()
            pending, _pending = _pending, 0
            if completed and pending:
                raise interruption(pending)
