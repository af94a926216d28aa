"""Frozen dataclasses that are JAX pytrees, and the batch axes of their fields.

User-facing construction runs ``__post_init__`` (eager validation); JAX's own
unflattening (under ``jit``, ``vmap``, ``grad``, ``tree_map``) bypasses it, so
tracers, ``None`` placeholders and intermediate values are never checked.

A class that declares ``event_ndim`` (``{field: number of trailing event axes}``) has
batched fields: a field of shape ``(*batch, *event)`` belongs to the ensemble's batch
``batch``. ``batch_shape_of`` reads it and ``flatten_batch`` lays it out for the
propagator, where every batched leaf becomes ``(n, *event)`` and unbatched leaves stay as
they are (scalars fold into the compiled loop). Fields holding another declared object
recurse; anything else (a user's own pytree) is treated as unbatched.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import broadcast_batch


def pytree_dataclass(cls):
    """Make ``cls`` a frozen dataclass registered as a pytree: the one way attjax makes pytrees.

    Every field is a pytree child, so arrays in it are traced, batched and differentiated; the
    plain functions held by a field marked ``static_functions()`` are static (part of the
    compiled program). Construction runs the class's ``__post_init__`` (its eager validation);
    JAX's unflattening does not, so validation never runs on tracers.

    Arguments:
        cls: a class whose annotated attributes are its fields.

    Returns:
        The class, a frozen dataclass and a registered pytree.

    >>> import jax, jax.numpy as jnp
    >>> @pytree_dataclass
    ... class Damping:
    ...     rate: float
    >>> float(jax.tree_util.tree_map(lambda x: 2 * x, Damping(jnp.array(0.5))).rate)
    1.0
    """
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = tuple(f.name for f in dataclasses.fields(cls))
    mixed = tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get(_STATIC_FUNCTIONS))

    def parts(obj):
        """``(children, static)``: the fields, with a mixed field's functions moved to ``static``."""
        if not mixed:
            return tuple(getattr(obj, n) for n in names), None
        split = {n: _split_functions(getattr(obj, n)) for n in mixed}
        children = tuple(split[n][0] if n in split else getattr(obj, n) for n in names)
        return children, tuple(split[n][1] for n in mixed)

    def flatten(obj):
        return parts(obj)

    def flatten_with_keys(obj):
        children, static = parts(obj)
        return tuple((jax.tree_util.GetAttrKey(n), c) for n, c in zip(names, children, strict=True)), static

    def unflatten(static, children):
        fields = dict(zip(names, children, strict=True))
        for name, functions in zip(mixed, static or (), strict=True):
            fields[name] = _merge_functions(fields[name], functions)
        return unchecked(cls, **fields)

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls


_STATIC_FUNCTIONS = "attjax.static_functions"


def static_functions(default=None):
    """A ``pytree_dataclass`` field holding arrays, pytrees or plain functions (callables that
    are not pytrees), or a tuple of them: its functions are static configuration of a compiled
    program (compared by identity), its other values its traced children."""
    return dataclasses.field(default=default, metadata={_STATIC_FUNCTIONS: True})


def _is_function(x):
    return callable(x) and not is_pytree(x)


def _split_functions(value):
    """``(dynamic, static)`` parts of a ``static_functions`` field: each function on the static
    side and ``None`` in its place on the other, item by item for a tuple."""
    if isinstance(value, tuple):
        return tuple(None if _is_function(v) else v for v in value), tuple(
            v if _is_function(v) else None for v in value
        )
    return (None, value) if _is_function(value) else (value, None)


def _merge_functions(dynamic, static):
    if isinstance(static, tuple):
        return tuple(d if s is None else s for d, s in zip(dynamic, static, strict=True))
    return dynamic if static is None else static


def unchecked(cls, **fields):
    """An instance of ``cls`` with the given fields, built without ``__post_init__``."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)  # frozen: not through __setattr__ (half the cost of object.__setattr__)
    return obj


def is_pytree(obj):
    """Whether ``obj`` is a pytree container (a model object) rather than a leaf (a function)."""
    return not jax.tree_util.treedef_is_leaf(jax.tree_util.tree_structure(obj))


def _declared(obj):
    return getattr(type(obj), "event_ndim", None) is not None


def _field_batch(value, event_ndim):
    shape = np.shape(value)
    return shape[: len(shape) - event_ndim]


def field_batch_shapes(obj, prefix=None):
    """``{name: batch shape}`` of every batched field of a declared object (nested ones included)."""
    prefix = prefix or type(obj).__name__
    out = {}
    for field, ndim in type(obj).event_ndim.items():
        value = getattr(obj, field)
        if value is None:
            continue
        if _declared(value):
            out.update(field_batch_shapes(value, f"{prefix}.{field}"))
        elif ndim is not None:
            out[f"{prefix}.{field}"] = _field_batch(value, ndim)
    return out


def batch_shape_of(obj):
    """The broadcast batch shape of a declared object's fields; ``()`` for anything else."""
    if obj is None or not _declared(obj):
        return ()

    return broadcast_batch(field_batch_shapes(obj))


def flatten_batch(obj, batch, n):
    """``(obj, axes)``: ``obj`` with each batched leaf broadcast to ``batch`` and flattened to
    ``(n, *event)``, and a matching tree of vmap axes (0 for those leaves, ``None`` else)."""
    if obj is None:
        return None, None
    if not _declared(obj):
        return obj, jax.tree_util.tree_map(lambda _: None, obj)
    fields, axes = {}, {}
    for field, ndim in type(obj).event_ndim.items():
        value = getattr(obj, field)
        if value is None or _declared(value) or ndim is None:
            fields[field], axes[field] = flatten_batch(value, batch, n)
            continue
        value = jnp.asarray(value)
        if _field_batch(value, ndim) == ():
            fields[field], axes[field] = value, None
        else:
            event = value.shape[value.ndim - ndim :]
            fields[field] = jnp.broadcast_to(value, (*batch, *event)).reshape(n, *event)
            axes[field] = 0
    others = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.name not in fields}
    return unchecked(type(obj), **fields, **others), unchecked(
        type(obj), **axes, **jax.tree_util.tree_map(lambda _: None, others)
    )
