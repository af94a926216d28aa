"""How attjax's programs are compiled on a CPU: the one place with XLA options (``jit`` for
every program but the integration loop, ``LoopCompiler`` for the loop), and the layout in which
the loop carries the state (``carry_layout``).

Every program but the loop is compiled with XLA:CPU's elemental emitters
(``FAST_COMPILE_OPTIONS``): they compile in about half the time of its fusion emitters and run
as fast there. The loop keeps the fusion emitters, which run a loop that saves samples
faster; so does an ``exact`` of over 65,536 states (``Program.plain``, see ``_exact._padded``).
The design notes of the docs give the measurements.

Letting XLA use 512-bit vectors and unrolling the steps between two samples make RK4 much
faster on a CPU. Unrolling the scan that stacks samples, or differentiating unrolled loops,
multiplies compile time many times over, so neither is done. XLA accepts compiler
options only on a top-level jit: under the caller's ``jit``, ``grad`` or ``vmap`` (any
traced input) the plain program runs, without unrolling.
"""

import functools

import jax
import jax.numpy as jnp

from . import _program_store

_CPU_OPTIONS = {"xla_cpu_prefer_vector_width": 512}
FAST_COMPILE_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def _accepted(options):
    """``options`` where the backend is a CPU and this jaxlib accepts them, else ``{}``."""
    if jax.default_backend() == "cpu":
        try:
            jax.jit(lambda x: x + 1, compiler_options=options).lower(1.0).compile()
            return options
        except Exception:  # an XLA without the option: plain compilation is correct, only slower
            pass
    return {}


@functools.cache
def cpu_compiler_options():
    """The loop's ``_CPU_OPTIONS`` where the backend is a CPU that accepts them, else ``{}``."""
    return _accepted(_CPU_OPTIONS)


@functools.cache
def fast_compile_options():
    """``FAST_COMPILE_OPTIONS`` where the backend is a CPU that accepts them, else ``{}``."""
    return _accepted(FAST_COMPILE_OPTIONS)


class Program:
    """``jax.jit(fn, **jit_options)`` compiled with ``fast_compile_options()``, which are looked
    up at the first call (so that importing attjax starts no backend). Attributes of the
    top-level jitted function (``lower``, ``trace``, ``_cache_size``) pass through."""

    def __init__(self, fn, **jit_options):
        functools.update_wrapper(self, fn)
        self._fn, self._jit_options = fn, jit_options

    @functools.cached_property
    def plain(self):
        """The program with XLA's default options (as ``LoopCompiler.plain``)."""
        return jax.jit(self._fn, **self._jit_options)

    @functools.cached_property
    def _fast(self):
        options = fast_compile_options()
        return jax.jit(self._fn, **self._jit_options, compiler_options=options) if options else self.plain

    def __call__(self, *args, **kwargs):
        """The fast-compiling program at top level (from the program store when it is on, see
        ``_program_store``), the plain one inside a transformation (where XLA takes no options:
        the caller's program is compiled as a whole)."""
        if not at_top_level((args, kwargs)):
            return self.plain(*args, **kwargs)
        out = _program_store.call(self, args, kwargs, fast_compile_options())
        return self._fast(*args, **kwargs) if out is NotImplemented else out

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self._fast, name)


def jit(fn=None, **jit_options):
    """``jax.jit`` for attjax's programs (a ``Program``); as a decorator, with or without
    ``jax.jit``'s keyword arguments (``static_argnames``, ``static_argnums``)."""
    if fn is None:
        return functools.partial(jit, **jit_options)
    return Program(fn, **jit_options)


def bucket(n, per_octave=4):
    """The padded size of a count ``n`` (of bodies, times or samples): ``n`` up to
    ``2 per_octave``, then the next multiple of ``1 / per_octave`` of the largest power of two
    below it (by default 10, 12, 14, 16, 20, 24, 28, 32, 40, ...): ``per_octave`` sizes per
    octave (a power of two), so padding adds less than ``1 / per_octave``, and other counts in
    a bucket run its compiled program.

    >>> [bucket(n) for n in (1, 8, 9, 17, 100, 200, 1000)]
    [1, 8, 10, 20, 112, 224, 1024]
    >>> bucket(100_000), bucket(100_000, per_octave=16)
    (114688, 102400)
    """
    if n <= 2 * per_octave:
        return n
    step = (1 << ((n - 1).bit_length() - 1)) // per_octave
    return -(-n // step) * step


def unroll_for(every, most):
    """Steps unrolled between two samples: the largest divisor of ``every`` up to ``most``
    (an unroll that divides the loop is best: 5 beats 4 for 10 steps)."""
    return max(d for d in range(1, most + 1) if every % d == 0)


def is_traced(tree):
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def at_top_level(tree):
    """Whether a jitted call with the arguments ``tree`` is compiled on its own (no trace is
    active: not under a caller's ``jit``, ``grad`` or ``vmap``, even with constant arguments)."""
    try:
        from jax._src.core import trace_ctx
    except ImportError:  # a jax without it: traced arguments are the sign of a transformation
        return not is_traced(tree)
    return trace_ctx.is_top_level() and not is_traced(tree)


class LoopCompiler:
    """``fn`` jitted twice: plainly (``plain``) and with the CPU options (``tuned()``).

    ``untraced`` holds static arguments that matter only under a transformation (such as
    checkpointing, which only differentiation sees): the tuned program gets these values."""

    def __init__(self, fn, static_argnames, untraced=None):
        self.fn, self.static_argnames, self.untraced = fn, static_argnames, untraced or {}
        self.plain = jax.jit(fn, static_argnames=static_argnames)
        self._fn, self._jit_options = fn, {"static_argnames": static_argnames}  # for the store

    @functools.cached_property
    def _tuned(self):
        options = cpu_compiler_options()
        if not options:
            return self.plain
        return jax.jit(self.fn, static_argnames=self.static_argnames, compiler_options=options)

    def __call__(self, *args, every, most, **static):
        """Run ``fn(*args, unroll=..., **static)``: tuned and unrolled (``unroll_for(every,
        most)``) at top level, plain and not unrolled inside the caller's transformations."""
        if not at_top_level(args):
            return self.plain(*args, unroll=1, **static)
        static = {**static, **self.untraced, "unroll": unroll_for(every, most)}
        out = _program_store.call(self, args, static, cpu_compiler_options())
        return self._tuned(*args, **static) if out is NotImplemented else out


def carry_layout(y):
    """``(pack, unpack)``: how the loop carries the state ``y`` (component rows) between steps.

    XLA's CPU backend compiles each array the loop body returns into its own loop over the
    bodies, and each such loop recomputes, for its one output, every step unrolled before it.
    Carried two by two as the real and imaginary parts of complex numbers, each field's
    components make half as many loops: 4 instead of 7 for a ``QuaternionState``. Exact: only
    the storage changes. Pairs stay within a
    field, so that a torque-free body's rates, which need no attitude, stay cheap to update.
    Leaves that are not all real floats of one shape are carried as they are, and so is every
    state off a CPU."""
    fields, tree = jax.tree_util.tree_flatten(y, is_leaf=_is_field)
    kinds = {(jnp.shape(x), jnp.result_type(x)) for x in jax.tree_util.tree_leaves(fields)}
    if jax.default_backend() != "cpu" or len(kinds) != 1 or not jnp.issubdtype(kinds.pop()[1], jnp.floating):
        return (lambda y: y), (lambda y: y)

    def pack(y):
        return tuple(
            _pairs(f) if _is_field(f) else f for f in jax.tree_util.tree_leaves(y, is_leaf=_is_field)
        )

    def unpack(packed):
        return jax.tree_util.tree_unflatten(tree, [_unpair(f) if _is_field(f) else f for f in packed])

    return pack, unpack


def _is_field(x):
    """A state field's component tuple (a field that is one array has no components to pair)."""
    return isinstance(x, tuple)


def _pairs(x):
    """``(x0 + i x1, x2 + i x3, ...)``, an odd last component as it is."""
    pairs = tuple(jax.lax.complex(a, b) for a, b in zip(x[0::2], x[1::2], strict=False))
    return pairs + tuple(x[len(x) - len(x) % 2 :])


def _unpair(z):
    """Inverse of ``_pairs``: each complex number its two parts, a real as it is."""
    return tuple(part for c in z for part in ((jnp.real(c), jnp.imag(c)) if jnp.iscomplexobj(c) else (c,)))
