"""Multiple shooting for the fits: a history cut into segments, each propagated from a start of
its own, side by side. One long shot's misfit is multi-modal in the inertia near a separatrix,
where the time spent by the unstable axis moves every later oscillation; short segments' is
not, and a growing penalty on the jumps between them (``CONTINUITY_WEIGHTS``) leads to the
long shot's answer.

The segments take the history's own RK4 blocks (``time_blocks``), each padded with empty
blocks to the longest segment's count, so that they differ only in their data: ``shoot``
propagates them all at once (``vmap``), at any spacing of the samples.

A segment's start moves only its own samples and the jumps on either side of it, so two
segments apart touch no common residual: the Jacobian takes one forward pass per shared
parameter and per start parameter of two segments (``Sparsity``), not one per parameter
(about 5x fewer at 16 segments).
"""

import typing

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics._state import from_rows
from ..solvers._integrate import on_grid

MAX_SEGMENTS = 16
CONTINUITY_WEIGHTS = (1.0, 10.0, 100.0)


def segment_length(first_window, n_t):
    """Samples per segment: half the first horizon ``first_window`` (an eighth of the rates'
    period: a quarter failed on the separatrix's side), at most ``MAX_SEGMENTS`` segments."""
    return max(-(-int(first_window) // 2), -(-n_t // MAX_SEGMENTS), 2)


def segment_blocks(blocks, length):
    """``(every, grid, positions)`` of segments of ``length`` samples on the blocks ``(every,
    starts, ends, index)`` of a history (``time_blocks``): ``grid = (starts, ends)`` ``(K,
    n_blocks)``, each segment's blocks padded with empty ones at its end, and ``positions``
    ``(K, length + 1)``, the block after which each of its samples falls (0: its start; clipped
    to its last beyond the history's end).

    >>> from attjax.solvers._integrate import time_blocks
    >>> every, (starts, ends), positions = segment_blocks(time_blocks(np.array([0.0, 1, 2, 4, 5]), 1.0), 2)
    >>> every, ends.tolist(), positions.tolist()
    (1, [[1.0, 2.0, 2.0], [3.0, 4.0, 5.0], [5.0, 5.0, 5.0]], [[0, 1, 2], [0, 2, 3], [0, 0, 0]])
    """
    every, starts, ends, index = blocks
    index = np.asarray(index)
    n_t = len(index)
    first = np.arange(0, n_t, length)
    samples = np.minimum(first[:, None] + np.arange(length + 1), n_t - 1)
    positions = index[samples] - index[first][:, None]
    count = positions[:, -1]  # each segment's own blocks
    n_blocks = max(int(count.max()), 1)
    block = np.minimum(index[first][:, None] + np.arange(n_blocks), len(starts) - 1)
    own = np.arange(n_blocks) < count[:, None]
    end = np.append(starts, ends[-1])[index[samples[:, -1]]][:, None]  # the time of the last sample
    return every, (np.where(own, starts[block], end), np.where(own, ends[block], end)), positions


def segmented(x, length, fill=0.0):
    """Samples ``(B, n_t, ...)`` laid out ``(B, K, length, ...)``, padded with ``fill``."""
    B, n_t = x.shape[:2]
    K = -(-n_t // length)
    padded = np.full((B, K * length, *x.shape[2:]), fill, dtype=np.result_type(x, float))
    padded[:, :n_t] = x
    return padded.reshape(B, K, length, *x.shape[2:])


def shoot(state0, dynamics, every, grid, positions, batch):
    """Each segment's states at its samples, propagated from its own start: ``state0``'s fields
    ``(B, K, ...)``, ``dynamics`` laid out for ``batch = (B,)`` (validated and cast), ``grid``
    and ``positions`` from ``segment_blocks``. Returns a state with fields ``(B, K, L + 1,
    ...)``: sample ``L`` is the segment's end, the next one's start."""
    starts, ends = grid
    every_block = np.arange(starts.shape[1] + 1)

    def one(start, block_starts, block_ends):
        ys, _ = on_grid(start, dynamics, (block_starts, block_ends), every, every_block, batch)
        return from_rows(ys, batch, time_axis=True)

    states = jax.vmap(one, (1, 0, 0), 1)(state0, starts, ends)
    at = jnp.asarray(positions)

    def gather(x):
        return jnp.take_along_axis(x, at.reshape(1, *at.shape, *(1,) * (x.ndim - 3)), axis=2)

    return jax.tree_util.tree_map(gather, states)


class Sparsity(typing.NamedTuple):
    """Which residuals each parameter can move, and the columns that share a forward pass (see
    ``_least_squares.jacobian``): parameter ``p`` of segment ``segment[p]`` (-1: shared by all,
    moving every residual) moves residual ``i`` only if ``first[i] <= segment[p] <= last[i]``,
    and columns of one ``colors`` value move disjoint residuals."""

    colors: np.ndarray  # (P,)
    segment: np.ndarray  # (P,)
    first: np.ndarray  # (m,)
    last: np.ndarray  # (m,)


def shooting_sparsity(n_shared, n_blocks, n_segments, length, n_groups):
    """The ``Sparsity`` of multiple shooting's residuals: ``n_shared`` parameters shared by all
    segments, then ``n_blocks`` blocks of each segment's 3-vector starts ``(K, 3)``; residuals
    laid out per group (``n_groups``: rates, attitudes) as every sample's misfit ``(K, L, 3)``,
    then the jumps from each segment's end to the next one's start ``(K - 1, 3)``.

    >>> sparsity = shooting_sparsity(2, 1, 3, 2, 1)
    >>> sparsity.colors.tolist()  # segments 0 and 2 share their passes
    [0, 1, 2, 3, 4, 5, 6, 7, 2, 3, 4]
    """
    K = n_segments
    per_segment = 3 * n_blocks
    # the start parameters' segments and places within their segment, block by block
    own = np.tile(np.repeat(np.arange(K), 3), n_blocks)
    within = np.tile(np.arange(per_segment), K).reshape(K, n_blocks, 3).transpose(1, 0, 2).ravel()
    segment = np.concatenate([np.full(n_shared, -1), own])
    colors = np.concatenate([np.arange(n_shared), n_shared + (own % 2) * per_segment + within])
    misfit, jump = np.repeat(np.arange(K), 3 * length), np.repeat(np.arange(K - 1), 3)
    first = np.tile(np.concatenate([misfit, jump]), n_groups)
    last = np.tile(np.concatenate([misfit, jump + 1]), n_groups)
    return Sparsity(colors, segment, first, last)
