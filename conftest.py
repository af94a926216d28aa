"""Root pytest configuration: float64 for tests and doctests (attjax itself never sets it), and
compiled programs released after each module."""

import gc

import jax
import pytest

jax.config.update("jax_enable_x64", True)


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Each compiled XLA:CPU program holds a few memory maps for as long as jax's caches keep it
    (6 per small program, measured); a worker that runs half the suite passed the kernel's
    vm.max_map_count (65530) and crashed in the compiler (the tensor fits add about 90 maps a
    second). Clearing the caches after each module keeps a worker's count bounded (measured:
    1,000 programs' 6,100 maps fall back to 150)."""
    yield
    jax.clear_caches()
    gc.collect()
