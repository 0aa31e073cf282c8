"""Parameter and input checks shared by all models.

Every failure names the variable, its value and the allowed range, so that an FMU can pass
the message on unchanged to the importing tool's log.
"""

import math


class ParameterError(ValueError):
    """A parameter or input outside its allowed range (subclass of ValueError)."""


class DivergenceError(ParameterError):
    """A model output or state became NaN or infinite (the law or the integration diverged)."""


def require_finite(name, value):
    """Raise ParameterError unless ``value`` is a finite real number."""
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} is not allowed: it must be a finite real number")


def require_range(name, value, low=None, high=None, low_open=False, high_open=False, unit=""):
    """Raise ParameterError unless ``low <= value <= high`` (open ends with ``*_open``)."""
    require_finite(name, value)
    ok = True
    if low is not None:
        ok = ok and (value > low if low_open else value >= low)
    if high is not None:
        ok = ok and (value < high if high_open else value <= high)
    if not ok:
        lo = "-inf" if low is None else repr(low)
        hi = "+inf" if high is None else repr(high)
        lb = "(" if (low_open or low is None) else "["
        hb = ")" if (high_open or high is None) else "]"
        u = f" {unit}" if unit else ""
        raise ParameterError(f"{name} = {value!r}{u} is out of range: allowed {lb}{lo}, {hi}{hb}{u}")


def require_choice(name, value, choices):
    """Raise ParameterError unless ``value`` is one of ``choices`` (a dict value -> meaning)."""
    if value not in choices:
        allowed = ", ".join(f"{k} ({v})" for k, v in choices.items())
        raise ParameterError(f"{name} = {value!r} is not allowed: allowed values are {allowed}")


def require_all_finite(names, values):
    """Raise ParameterError naming the first non-finite value; one float sum on the fast path."""
    try:
        if math.isfinite(sum(values)):
            return
    except TypeError:
        pass
    for name, value in zip(names, values):
        require_finite(name, value)
