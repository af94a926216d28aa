"""Root pytest configuration: float64 for tests and doctests (attjax itself never sets it)."""

import jax

jax.config.update("jax_enable_x64", True)
