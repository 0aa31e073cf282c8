"""Fixed-step explicit integrators for any ``rhs(t, x, u, p) -> list``.

The classical fourth-order Runge-Kutta tableau (Butcher 1/2, 1/2, 1; weights 1/6, 1/3, 1/3, 1/6).
``u`` is held constant over the step (zero-order hold, as in FMI co-simulation).
"""


def rk4_step(rhs, t, x, u, p, h):
    """One classical RK4 step of size ``h`` (s) from state ``x`` at time ``t``; returns a new list.

    Stage states ``x + (h/2)*k1``, ``x + (h/2)*k2``, ``x + h*k3`` and the update
    ``x + (h/6)*(k1 + 2*k2 + 2*k3 + k4)``, element by element in this order.
    """
    half = 0.5 * h
    k1 = rhs(t, x, u, p)
    k2 = rhs(t + half, [xi + half * ki for xi, ki in zip(x, k1)], u, p)
    k3 = rhs(t + half, [xi + half * ki for xi, ki in zip(x, k2)], u, p)
    k4 = rhs(t + h, [xi + h * ki for xi, ki in zip(x, k3)], u, p)
    sixth = h / 6.0
    return [xi + sixth * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]


def rk4_integrate(rhs, t, x, u, p, h, substeps):
    """Advance ``x`` over one communication step ``h`` with ``substeps`` equal RK4 steps.

    Sub-step times are computed as ``t + i*dt`` (no accumulated float time).
    """
    dt = h / substeps
    for i in range(substeps):
        x = rk4_step(rhs, t + i * dt, x, u, p, dt)
    return x
