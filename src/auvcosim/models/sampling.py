"""Sample-and-hold skeleton shared by the digital components (controller, guidance).

Sample instants are ``t_n = t0 + n*T`` (integer counter, no accumulated time). At a sample
instant the outputs are computed from the inputs present at that instant (direct feedthrough);
``step(t, h, inputs)`` processes every sample instant in ``[t, t + h)`` with the inputs held and
leaves a sample instant that falls on ``t + h`` pending, to be computed from the inputs present
then. Between sample instants every output holds its value from the last sample.
"""

from .errors import require_all_finite, require_finite, require_range


class SampledSystem:
    """Base class: subclasses set INPUT_NAMES and implement ``_compute(ts, inputs) -> outputs``
    (no state change) and ``_process(ts, inputs) -> outputs`` (one sample: outputs, and the state
    advanced over one period)."""

    INPUT_NAMES = ()

    def __init__(self, sample_period, t0=0.0):
        require_finite("start time", t0)
        self.period = sample_period
        self.t0 = float(t0)
        self.t = float(t0)
        self.n = 0  # index of the next sample instant t0 + n*T
        self.held = None  # outputs of the last processed sample

    def _tol(self):
        return 1e-6 * self.period

    def sample_time(self, n):
        return self.t0 + n * self.period

    def outputs(self, inputs):
        """Outputs at the current time for the current inputs (see module docstring)."""
        ts = self.sample_time(self.n)
        if ts <= self.t + self._tol() or self.held is None:
            return self._compute(ts, inputs)
        return self.held

    def step(self, t, h, inputs):
        """Advance from ``t`` to ``t + h`` (inputs held); returns nothing."""
        if not h > 0.0:
            require_range("step size", h, low=0.0, low_open=True, unit="s")
        require_all_finite(self.INPUT_NAMES, inputs)
        end = t + h
        tol = self._tol()
        while True:
            ts = self.sample_time(self.n)
            if ts > end - tol:
                break
            self.held = self._process(ts, inputs)
            self.n += 1
        self.t = end

    def clock_state(self):
        return {"n": self.n, "t": self.t, "t0": self.t0, "held": None if self.held is None else dict(self.held)}

    def set_clock_state(self, state):
        self.n = int(state["n"])
        self.t = float(state["t"])
        self.t0 = float(state["t0"])
        self.held = None if state["held"] is None else {k: float(v) for k, v in state["held"].items()}
