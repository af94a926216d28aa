"""The classical fourth-order Runge-Kutta step, on any pytree."""

import jax


def rk4_step(field, t, y, dt, args=None):
    """One classical RK4 step of ``y' = field(t, y, args)`` on any pytree ``y``.

    Arguments:
        field: the right-hand side ``field(t, y, args)``, for example
            ``attjax.vector_field(QuaternionState)``.
        t: the step's start time.
        y: the state at ``t``, any pytree.
        dt: the step.
        args: passed to ``field`` (a ``Dynamics``, for attjax's fields).

    Returns:
        The state at ``t + dt``, of ``y``'s structure.

    >>> import jax.numpy as jnp
    >>> float(rk4_step(lambda t, y, a: a * y, 0.0, jnp.array(1.0), 0.1, -1.0))  # exp(-0.1)
    0.9048375
    """
    axpy = lambda a, x, y: jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)  # noqa: E731
    half = t + dt / 2
    k1 = field(t, y, args)
    k2 = field(half, axpy(dt / 2, k1, y), args)
    k3 = field(half, axpy(dt / 2, k2, y), args)
    k4 = field(t + dt, axpy(dt, k3, y), args)
    return jax.tree_util.tree_map(
        lambda yi, a, b, c, d: yi + (dt / 6) * (a + 2 * (b + c) + d), y, k1, k2, k3, k4
    )
