"""The program store: with ``enable_compile_cache`` on, a later process loads attjax's traced
programs instead of tracing them, gets the same numbers, and keeps only what its key describes
in full."""

import dataclasses
import functools
import os
import pickle
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax.base import _program_store
from attjax.identification._least_squares import _mask
from attjax.identification._telemetry import TensorProblem, theta_to_tensor

THETA = np.array([[0.1, -0.2, 0.05, 0.3, -0.1]])


@pytest.fixture
def store(tmp_path):
    """The store on in a fresh folder for one test, off again after it."""
    _program_store.use_folder(tmp_path / "programs")
    _program_store.counts.clear()
    yield tmp_path / "programs"
    _program_store.use_folder(None)


def records(folder):
    return {path.name: pickle.loads(path.read_bytes()) for path in folder.glob(f"*{_program_store.SUFFIX}")}


def same_as_traced(program, *args):
    """Call ``program`` (through the store) and check it computes the plain program's bits."""
    out = program(*args)
    np.testing.assert_array_equal(np.asarray(out), np.asarray(program.plain(*args)))
    return out


def forget():
    """What a new process would have: nothing in memory, everything on disk."""
    _program_store._memory.clear()


def test_a_stored_program_is_loaded_untraced_and_computes_the_same_bits(store):
    plain = np.asarray(theta_to_tensor.plain(THETA))
    first = np.asarray(theta_to_tensor(THETA))
    assert _program_store.counts == {"exported": 1}
    forget()
    traced = []
    original = theta_to_tensor._fn
    theta_to_tensor._fn = functools.wraps(original)(lambda theta: traced.append(theta) or original(theta))
    try:
        again = np.asarray(theta_to_tensor(THETA))
    finally:
        theta_to_tensor._fn = original
    assert traced == [] and _program_store.counts == {"exported": 1, "loaded": 1}
    np.testing.assert_array_equal(first, plain)
    np.testing.assert_array_equal(again, plain)
    # a batch of other values at the same shapes runs the same record, in memory
    other = THETA + 0.01
    same_as_traced(theta_to_tensor, other)
    assert len(records(store)) == 1


def test_the_key_tells_shapes_dtypes_static_arguments_and_precision_apart(store):
    theta_to_tensor(THETA)
    theta_to_tensor(np.vstack([THETA, THETA]))  # another shape
    theta_to_tensor(THETA.astype(np.float32))  # another dtype
    theta_to_tensor(np.concatenate([[[0.5]], THETA], 1))  # (B, 6): the scale too
    layout = dict(n_t=4, n_tensor=5, bias=False, every=1)
    n_window = np.array([2])
    for model in (TensorProblem(**layout), TensorProblem(**layout, attitude=True), TensorProblem(**layout)):
        same_as_traced(_mask, model, n_window)
    with jax.enable_x64(False):
        same_as_traced(theta_to_tensor, THETA)
    assert _program_store.counts == {"exported": 7}  # the third model is the first's record
    assert len(records(store)) == 7
    texts = [record["key"] for record in records(store).values()]
    assert sum("attitude=True" in text for text in texts) == 1
    assert sum("'<f4[1, 5]'" in text for text in texts) == 2  # float32 given, and float64 under x64 off


@dataclasses.dataclass(frozen=True)
class UsersModel:
    """A user's model: its code is not attjax's, so its programs are never kept."""

    n_t: int

    def mask(self, n_window):
        return (jnp.arange(self.n_t)[None, :] < n_window[:, None]).astype(float)


def test_a_call_whose_key_cannot_say_everything_is_traced_as_usual(store):
    expected = np.array([[1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(np.asarray(_mask(UsersModel(3), np.array([2]))), expected)
    assert _program_store.counts == {} and records(store) == {}


def test_a_loop_with_a_users_torque_is_traced_and_one_of_attjaxs_own_is_kept(store):
    """A torque of one's own is code the key cannot see (it may change between processes), so
    its loop is traced as usual; the same run with attjax's own torque is kept, and loaded it
    computes the same bits."""
    s0 = aj.QuaternionState(np.array([0.002, -0.003, 0.0025]), np.array([0.5, 0.5, -0.5, 0.5]))
    inertia = aj.Inertia(0.030, 0.025, 0.012)
    gg = aj.GravityGradient(aj.CircularOrbit(7.0e6, 0.9, 0.4, 0.2))
    kw = dict(dt=10.0, n_steps=40, saveat=aj.SaveAt(every=10))
    aj.propagate(s0, inertia, torque=lambda t, s, args: gg(t, s, args), **kw)
    assert not any(name.startswith("_loop-") for name in records(store))
    kept = aj.propagate(s0, inertia, torque=gg, **kw).ys
    forget()
    loaded = aj.propagate(s0, inertia, torque=gg, **kw).ys
    assert sum(name.startswith("_loop-") for name in records(store)) == 1
    assert _program_store.counts["loaded"] >= 1
    for field in ("omega", "q"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(kept, field))


def test_an_unexportable_program_is_marked_and_traced_as_usual(store, monkeypatch):
    def refuse(*args, **kwargs):
        raise ValueError("cannot export this")

    monkeypatch.setattr(jax.export, "export", refuse)
    same_as_traced(theta_to_tensor, THETA)
    (record,) = records(store).values()
    assert record["unstorable"] == "ValueError: cannot export this"
    forget()
    theta_to_tensor(THETA)  # the mark is read, and no export is tried again
    assert _program_store.counts == {"unstorable": 2}


def test_a_damaged_record_is_replaced_and_a_user_error_is_raised_as_usual(store):
    theta_to_tensor(THETA)
    (path,) = store.iterdir()
    path.write_bytes(path.read_bytes()[:100])  # cut short, as by a crash mid-write elsewhere
    forget()
    same_as_traced(theta_to_tensor, THETA)
    assert _program_store.counts == {"exported": 2} and "exported" in records(store)[path.name]
    with pytest.raises(TypeError):
        theta_to_tensor(np.zeros((1, 5)), np.zeros(3))  # an argument too many


def test_no_store_under_a_transformation_or_a_debugging_flag(store):
    jax.jit(theta_to_tensor)(THETA)
    jax.grad(lambda th: theta_to_tensor(th).sum())(THETA)
    with jax.debug_nans(True):
        theta_to_tensor(THETA)
    assert _program_store.counts == {} and records(store) == {}


LATER_PROCESS = """
import sys, jax
jax.config.update("jax_enable_x64", True)
import numpy as np, attjax as aj
from attjax.base import _program_store
if sys.argv[3] == "attjax":
    aj.enable_compile_cache(sys.argv[1])
else:  # JAX's cache alone, turned on by hand: attjax keeps no traced programs
    jax.config.update("jax_compilation_cache_dir", sys.argv[1])
s0 = aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0.0, 0.0, 1.0]))
state = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), np.linspace(0.0, 1e3, 7))
np.save(sys.argv[2], np.concatenate([state.omega, state.q], -1))
print("store", _program_store.counts["exported"], _program_store.counts["loaded"])
"""


def test_a_later_process_loads_exact_without_tracing_it(tmp_path):
    """``exact``'s programs are all kept by the first process and loaded by the second, whose
    states are the first's, bit for bit. JAX's cache turned on by hand keeps no traced programs."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    outputs = []
    for k, how in enumerate(("attjax", "attjax", "jax")):
        folder = tmp_path / ("cache" if how == "attjax" else "jax-only")
        run = [sys.executable, "-c", LATER_PROCESS, str(folder), str(tmp_path / f"{k}.npy"), how]
        done = subprocess.run(run, env=env, capture_output=True, text=True, check=True)
        outputs.append(done.stdout.split()[-2:])
    exported = int(outputs[0][0])
    assert exported >= 2 and outputs == [[str(exported), "0"], ["0", str(exported)], ["0", "0"]]
    for k in (1, 2):
        np.testing.assert_array_equal(np.load(tmp_path / "0.npy"), np.load(tmp_path / f"{k}.npy"))
    assert not any(record.get("unstorable") for record in records(tmp_path / "cache" / "programs").values())
    assert any((tmp_path / "jax-only").iterdir()) and not (tmp_path / "jax-only" / "programs").exists()


def test_enable_compile_cache_turns_the_store_on_in_its_folder_unless_told_not_to(tmp_path):
    before = jax.config.jax_compilation_cache_dir
    try:
        assert aj.enable_compile_cache(tmp_path / "a") == tmp_path / "a"
        assert _program_store.folder() == tmp_path / "a" / "programs" and _program_store.folder().is_dir()
        aj.enable_compile_cache(tmp_path / "b", programs=False)
        assert _program_store.folder() is None and not (tmp_path / "b" / "programs").exists()
    finally:
        aj.enable_compile_cache(before, programs=False)
