"""Gradient-safe elementwise helpers (double ``where``: the unselected branch never sees
an argument whose derivative is infinite, so reverse mode stays finite)."""

import jax.numpy as jnp


def safe_sqrt(x):
    """``sqrt(x)`` for ``x > 0``, else 0, with a zero (not infinite) derivative at 0."""
    ok = x > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1)), 0)


def safe_div(num, den):
    """``num / den`` where ``den != 0``, else 0."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1), 0)
