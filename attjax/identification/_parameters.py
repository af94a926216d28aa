"""``Layout``: a fit's parameters as named blocks, so that no offset is counted by hand.

A batch of fits keeps its parameters as one matrix ``theta`` ``(B, P)``, the form the
least-squares solver works on (``B`` bodies, ``P`` columns). A ``Layout`` names its blocks of
columns: ``split`` reads ``theta`` as the pytree ``{name: (B, size)}``, ``join`` flattens such
a pytree back, in the layout's order (the batched ``jax.flatten_util.ravel_pytree``), and
``columns`` gives the columns of some of the blocks.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np


@dataclasses.dataclass(frozen=True)
class Layout:
    """Named blocks of columns ``((name, size), ...)``, in order.

    >>> layout = Layout.of(u=2, omega0=3)
    >>> parts = layout.split(np.arange(10.0).reshape(2, 5))
    >>> parts["omega0"].tolist(), layout.size
    ([[2.0, 3.0, 4.0], [7.0, 8.0, 9.0]], 5)
    >>> layout.join(parts).tolist()
    [[0.0, 1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0, 9.0]]
    """

    blocks: tuple

    @classmethod
    def of(cls, **sizes):
        """A layout of the blocks ``name=size``, in the order given (sizes of 0 are left out)."""
        return cls(tuple((name, int(size)) for name, size in sizes.items() if size))

    @property
    def names(self):
        return tuple(name for name, _ in self.blocks)

    @property
    def size(self):
        return sum(size for _, size in self.blocks)

    def __contains__(self, name):
        return name in self.names

    def _start(self, name):
        start = 0
        for block, size in self.blocks:
            if block == name:
                return start, size
            start += size
        raise KeyError(f"no parameter block {name!r} in {self.names}")

    def columns(self, *names):
        """The columns of the blocks ``names``, in the order given (all blocks by default): a
        slice where they are contiguous, else an index array."""
        names = names or self.names
        index = np.concatenate([np.arange(s, s + n) for s, n in (self._start(name) for name in names)])
        if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
            return slice(int(index[0]), int(index[0]) + len(index))
        return index

    def split(self, theta):
        """``{name: theta[..., block]}``: the named parameters of ``theta`` ``(..., P)``."""
        return {name: theta[..., self.columns(name)] for name in self.names}

    def join(self, parts):
        """``theta`` ``(..., P)`` of the named parameters ``parts`` (numpy in, numpy out)."""
        blocks = [parts[name] for name in self.names]
        xp = np if all(isinstance(b, np.ndarray) for b in blocks) else jnp
        return xp.concatenate(blocks, -1)

    def labels(self, **names):
        """One label per column: ``names[block]`` (a tuple of the block's size), or the block's
        name and index."""
        out = []
        for block, size in self.blocks:
            out += list(names.get(block, [f"{block}_{k}" for k in range(size)]))
        return tuple(out)

    def without(self, *names):
        return Layout(tuple(block for block in self.blocks if block[0] not in names))


def principal_layout(attitude, natural=False):
    """The principal fit's parameters: ``u`` (or, ``natural``, the ratios), ``omega0`` and, with
    attitudes, the rotation ``delta`` of ``q0``."""
    return Layout.of(**{"ratios" if natural else "u": 2}, omega0=3, delta=3 * attitude)


def ratios_to_u(ratios):
    """The principal fit's coordinates ``u = (log(s_x / s_z), log(s_y / s_z))`` of the ratios
    ``(Iy/Ix, Iz/Ix)``, with ``s`` the mass's second moments (every ``u`` is a physical body)."""
    y, z = ratios[..., 0], ratios[..., 1]
    sx, sy, sz = (y + z - 1) / 2, (1 + z - y) / 2, (1 + y - z) / 2
    return jnp.stack([jnp.log(sx / sz), jnp.log(sy / sz)], -1)


def u_to_ratios(u):
    """The ratios ``(Iy/Ix, Iz/Ix)`` of the coordinates ``u`` (``ratios_to_u``'s inverse)."""
    sx, sy = jnp.exp(u[..., 0]), jnp.exp(u[..., 1])
    Ix = sy + 1
    return jnp.stack([(sx + 1) / Ix, (sx + sy) / Ix], -1)
