"""Sample-and-hold skeleton shared by the digital components (controller, guidance).

Sample instants are ``t_n = t0 + n*T`` (integer counter, no accumulated time). At a sample
instant the outputs are computed from the inputs present at that instant (direct feedthrough);
``step(t, h, inputs)`` processes every sample instant in ``[t, t + h)`` with the inputs held and
leaves a sample instant that falls on ``t + h`` pending, to be computed from the inputs present
then. Between sample instants every output holds its value from the last sample.
"""

from .errors import ParameterError, require_all_finite, require_finite, require_range


class SampledSystem:
    """Base class: subclasses set INPUT_NAMES and OUTPUT_NAMES and implement
    ``_compute(ts, inputs) -> tuple`` (the outputs at the sample instant ``ts``, no state change)
    and ``_process(ts, inputs) -> tuple`` (one sample: the outputs, and the state advanced over
    one period). Output tuples are in OUTPUT_NAMES order.

    ``step`` checks its arguments; ``advance`` is the same without the checks, for a caller that
    has checked them already (the FMU glue checks every input once per communication step).
    """

    INPUT_NAMES: tuple[str, ...] = ()
    OUTPUT_NAMES: tuple[str, ...] = ()

    @staticmethod
    def clock_schema(n_outputs):
        """Schema of :meth:`clock_state` (see ``auvcosim.fmi.state.check``)."""
        return {"n": int, "t": float, "t0": float, "held": (None, [float, n_outputs])}

    def __init__(self, sample_period, t0=0.0, n_outputs=None):
        require_finite("start time", t0)
        self.period = sample_period
        self.t0 = float(t0)
        self.t = float(t0)
        self.n = 0  # index of the next sample instant t0 + n*T
        self.held = None  # outputs (tuple) of the last processed sample
        self._tol = 1e-6 * sample_period  # s: a time within this of a sample instant is on it
        self._n_outputs = len(self.OUTPUT_NAMES) if n_outputs is None else n_outputs

    def sample_time(self, n):
        return self.t0 + n * self.period

    def output_values(self, inputs):
        """Outputs (tuple in OUTPUT_NAMES order) at the current time for the current inputs."""
        ts = self.t0 + self.n * self.period
        if ts <= self.t + self._tol or self.held is None:
            return self._compute(ts, inputs)
        return self.held

    def outputs(self, inputs):
        """Outputs as a dict {name: value} at the current time (see :meth:`output_values`)."""
        return dict(zip(self.OUTPUT_NAMES, self.output_values(inputs)))

    def step(self, t, h, inputs):
        """Advance from ``t`` to ``t + h`` (inputs held); returns nothing."""
        if not h > 0.0:
            require_range("step size", h, low=0.0, low_open=True, unit="s")
        require_all_finite(self.INPUT_NAMES, inputs)
        self.advance(t, h, inputs)

    def advance(self, t, h, inputs):
        """:meth:`step` without checking ``h`` and ``inputs``."""
        end = t + h
        limit = end - self._tol
        t0, period = self.t0, self.period
        while True:
            ts = t0 + self.n * period
            if ts > limit:
                break
            self.held = self._process(ts, inputs)
            self.n += 1
        self.t = end

    def clock_state(self):
        return {"n": self.n, "t": self.t, "t0": self.t0, "held": None if self.held is None else list(self.held)}

    def set_clock_state(self, state):
        held = state["held"]
        if held is not None:
            held = tuple(float(v) for v in held)
            if len(held) != self._n_outputs:
                raise ParameterError(f"held outputs: {len(held)} values, expected {self._n_outputs}")
        self.n = int(state["n"])
        self.t = float(state["t"])
        self.t0 = float(state["t0"])
        self.held = held
