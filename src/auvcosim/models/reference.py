"""Setpoint shaping of the canonical Section 5 scenario (paper notes §5).

Second-order, critically damped reference filter (states start at 0)::

    psi_d_ddot = wn^2*(r - psi_d) - 2*wn*psi_d_dot

and the square-wave command: +-amplitude, given period, high for the first half period.
"""

import math


def filter_step_exact(x, r, wn, T, decay=None):
    """State after T with ``r`` held: the exact solution of the critically damped filter.

    With e = psi_d - r, B = psi_d_dot + wn*e0:  e(T) = (e0 + B*T)*exp(-wn*T),
    psi_d_dot(T) = (psi_d_dot0 - wn*B*T)*exp(-wn*T). ``decay`` = exp(-wn*T) when the caller
    has computed it once for a fixed T (the same number, so the same result).
    """
    e0 = x[0] - r
    b = x[1] + wn * e0
    if decay is None:
        decay = math.exp(-wn * T)
    return r + (e0 + b * T) * decay, (x[1] - wn * b * T) * decay


def filter_accel(x, r, wn):
    """psi_d_ddot for filter state ``x`` and command ``r``."""
    return wn * wn * (r - x[0]) - 2.0 * wn * x[1]


def square_wave(t, amplitude=0.5009, period=100.0, t0=0.0):
    """paper notes §5 square wave: +amplitude on [t0 + k*period, t0 + (k+1/2)*period), -amplitude otherwise.

    The phase is computed from an integer count of half periods, so it is exact at the edges.
    """
    half = int(math.floor(2.0 * (t - t0) / period + 1e-12))
    return amplitude if half % 2 == 0 else -amplitude
