"""Fixed-step explicit integrators for any ``rhs(t, x, u, p) -> list``.

The classical fourth-order Runge-Kutta tableau (Butcher 1/2, 1/2, 1; weights 1/6, 1/3, 1/3, 1/6).
``u`` is held constant over the step (zero-order hold, as in FMI co-simulation).
"""


def rk4_step(rhs, t, x, u, p, h):
    """One classical RK4 step of size ``h`` (s) from state ``x`` at time ``t``; returns a new list."""
    n = len(x)
    k1 = rhs(t, x, u, p)
    x2 = [x[i] + 0.5 * h * k1[i] for i in range(n)]
    k2 = rhs(t + 0.5 * h, x2, u, p)
    x3 = [x[i] + 0.5 * h * k2[i] for i in range(n)]
    k3 = rhs(t + 0.5 * h, x3, u, p)
    x4 = [x[i] + h * k3[i] for i in range(n)]
    k4 = rhs(t + h, x4, u, p)
    return [x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]


def rk4_integrate(rhs, t, x, u, p, h, substeps):
    """Advance ``x`` over one communication step ``h`` with ``substeps`` equal RK4 steps.

    Sub-step times are computed as ``t + i*dt`` (no accumulated float time).
    """
    dt = h / substeps
    for i in range(substeps):
        x = rk4_step(rhs, t + i * dt, x, u, p, dt)
    return x
