"""The annotated shapes of attjax's signatures are checked at run time in the test suite
(jaxtyping's import hook with beartype, installed by the root conftest), so a shape mistake fails
loudly, naming the parameter, here as everywhere else in the suite."""

import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxtyping import TypeCheckError

import attjax as aj


def test_the_public_signatures_carry_shapes():
    hints = {
        aj.quaternion_to_matrix: ("q",),
        aj.zxz_to_quaternion: ("angles",),
        aj.propagate: ("dt", "t0", "times"),
        aj.exact: ("t",),
        aj.History: ("t", "omega", "q"),
        aj.jacobi_integral: ("t",),
    }
    for function, names in hints.items():
        parameters = inspect.signature(function).parameters
        for name in names:
            assert parameters[name].annotation is not inspect.Parameter.empty, (function.__name__, name)
    for cls, names in {aj.QuaternionState: ("omega", "q"), aj.Inertia: ("Ix", "Iy", "Iz")}.items():
        for name in names:
            assert cls.__dataclass_fields__[name].type is not object, (cls.__name__, name)


def test_a_shape_mistake_fails_loudly_naming_the_parameter():
    with pytest.raises(TypeCheckError, match="parameter 'q'"):
        aj.quaternion_to_matrix(jnp.ones((2, 3)))  # a 3-vector is not a quaternion
    with pytest.raises(TypeCheckError, match="parameter 'b'"):
        aj.quaternion_multiply(jnp.ones((2, 4)), jnp.ones((3, 4)))  # batches that do not broadcast
    t = np.linspace(0.0, 10.0, 11)
    with pytest.raises(TypeCheckError, match="parameter 'omega'"):
        aj.History(t, np.ones((10, 3)))  # one sample short of the times
    with pytest.raises(TypeCheckError, match="parameter 'dt'"):
        aj.propagate(
            aj.QuaternionState([0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]),
            aj.Inertia(1.0, 2.0, 2.5),
            dt=jnp.ones(2),
            n_steps=2,
        )


def test_broadcasting_batches_and_nested_lists_pass():
    state = aj.QuaternionState(omega=np.ones((5, 3)) * 0.1, q=[0.0, 0.0, 0.0, 1.0])  # batch (5,) and ()
    inertia = aj.Inertia(1.0, jnp.linspace(1.1, 1.5, 5), 2.0)
    assert aj.kinetic_energy(state, inertia).shape == (5,)


def test_traced_and_vmapped_calls_are_checked_per_trace():
    q = jnp.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]])
    assert jax.jit(aj.quaternion_to_matrix)(q).shape == (2, 3, 3)
    assert jax.vmap(aj.quaternion_to_matrix)(q).shape == (2, 3, 3)
    with pytest.raises(TypeCheckError):
        jax.jit(aj.quaternion_to_matrix)(q[:, :3])


@pytest.mark.bad_input
def test_bad_input_tests_run_without_the_check():
    with pytest.raises(ValueError, match="must be real"):
        aj.Inertia(1 + 1j, 1.0, 1.0)  # attjax's own message, not the annotation's
