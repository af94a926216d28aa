"""Frozen dataclasses that are JAX pytrees.

User-facing construction runs ``__post_init__`` (eager validation); JAX's own
unflattening (under ``jit``, ``vmap``, ``grad``, ``tree_map``) bypasses it, so
tracers, ``None`` placeholders and intermediate values are never checked.
"""

import dataclasses

import jax


def pytree_dataclass(cls):
    """Make ``cls`` a frozen dataclass whose fields are pytree children."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = tuple(f.name for f in dataclasses.fields(cls))

    def flatten(obj):
        return tuple(getattr(obj, n) for n in names), None

    def flatten_with_keys(obj):
        return tuple((jax.tree_util.GetAttrKey(n), getattr(obj, n)) for n in names), None

    def unflatten(_, children):
        return unchecked(cls, **dict(zip(names, children, strict=True)))

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls


def unchecked(cls, **fields):
    """An instance of ``cls`` with the given fields, built without ``__post_init__``."""
    obj = object.__new__(cls)
    for name, value in fields.items():
        object.__setattr__(obj, name, value)
    return obj
