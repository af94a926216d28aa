"""Matplotlib figures of attitude histories (imported on demand: ``import attjax.plotting``).

Each function draws on ``ax`` (a new figure when ``None``) and returns the axes. Pass a
closed-form solution as ``reference`` to overlay it, dashed, on the numerical one.
"""

import matplotlib.pyplot as plt
import numpy as np

from .dynamics._inertia import Inertia
from .dynamics._invariants import separatrix_margin
from .sweeps._sweep import rate_ratio_grid


def plot_components(
    t, values, labels, *, ylabel, reference=None, reference_label="closed form", title=None, ax=None
):
    """Each column of ``values`` against ``t``, in seconds, with an optional reference.

    Arguments:
        t: ``(n_t,)`` times, s.
        values: ``(n_t, k)``.
        labels: the ``k`` columns' names.
        ylabel: the axis label.
        reference: ``(n_t, k)`` values drawn dashed beside them, or None.
        reference_label: the reference's name in the legend.
        title: the axes' title.
        ax: the matplotlib axes to draw on; a new figure's when None.

    Returns:
        The matplotlib ``Axes``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import jax.numpy as jnp, attjax as aj, attjax.plotting as ap
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(0.39499, 0.37, 0.10307), dt=1.0, n_steps=100)
    >>> ap.plot_components(sol.ts, sol.ys.omega, ["p", "q", "r"], ylabel="rad/s").get_ylabel()
    'rad/s'
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    values = np.asarray(values)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, label in enumerate(labels):
        ax.plot(t, values[:, i], color=colors[i % len(colors)], lw=1.6, label=f"{label} (RK4)")
        if reference is not None:
            ax.plot(
                t,
                np.asarray(reference)[:, i],
                color="k",
                ls=(0, (3, 3)),
                lw=0.9,
                label=reference_label if i == 0 else None,
            )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    if title:
        ax.set_title(title)
    return ax


def plot_quaternion(t, states, *, reference=None, title=None, ax=None):
    """The quaternion components ``q1..q4`` (scalar last) of a trajectory against time.

    Arguments:
        t: ``(n_t,)`` times, s.
        states: a ``QuaternionState`` trajectory (``q`` of shape ``(n_t, 4)``).
        reference: another one, drawn dashed (a closed form), or None.
        title: the axes' title.
        ax: the matplotlib axes to draw on; a new figure's when None.

    Returns:
        The matplotlib ``Axes``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import jax.numpy as jnp, attjax as aj, attjax.plotting as ap
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(0.39499, 0.37, 0.10307), dt=1.0, n_steps=100)
    >>> len(ap.plot_quaternion(sol.ts, sol.ys).get_lines())
    4
    """
    return plot_components(
        t,
        states.q,
        ["q1", "q2", "q3", "q4"],
        ylabel="quaternion component [-]",
        reference=None if reference is None else reference.q,
        title=title,
        ax=ax,
    )


def plot_rates(t, states, *, reference=None, title=None, ax=None):
    """The body rates ``p, q, r`` of a trajectory against time, in rad/s.

    Arguments:
        t: ``(n_t,)`` times, s.
        states: any state trajectory with rates ``(n_t, 3)``.
        reference: another one, drawn dashed, or None.
        title: the axes' title.
        ax: the matplotlib axes to draw on; a new figure's when None.

    Returns:
        The matplotlib ``Axes``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import jax.numpy as jnp, attjax as aj, attjax.plotting as ap
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(0.39499, 0.37, 0.10307), dt=1.0, n_steps=100)
    >>> len(ap.plot_rates(sol.ts, sol.ys).get_lines())
    3
    """
    return plot_components(
        t,
        states.omega,
        ["p", "q", "r"],
        ylabel="spin velocity [rad/s]",
        reference=None if reference is None else reference.omega,
        title=title,
        ax=ax,
    )


def plot_precession(states, *, title=None, ax=None):
    """The spin axis in the body frame: ``(p, q)`` traces a circle as it precesses about z.

    Arguments:
        states: a trajectory with rates ``(n_t, 3)``.
        title: the axes' title.
        ax: the matplotlib axes to draw on; a new figure's when None.

    Returns:
        The matplotlib ``Axes``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import jax.numpy as jnp, attjax as aj, attjax.plotting as ap
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(0.39499, 0.37, 0.10307), dt=1.0, n_steps=100)
    >>> ap.plot_precession(sol.ys).get_aspect()
    1.0
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(4.6, 4.2), layout="constrained")
    omega = np.asarray(states.omega)
    ax.plot(omega[:, 0], omega[:, 1], lw=1.2)
    ax.plot(omega[0, 0], omega[0, 1], "o", label="t = 0")
    ax.set_xlabel("p [rad/s]")
    ax.set_ylabel("q [rad/s]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return ax


def plot_andoyer(t, states, *, reference=None, title=None):
    """The Andoyer variables of a trajectory: ``G, L, H`` above, the angles ``g, l, h`` below.

    Arguments:
        t: ``(n_t,)`` times, s.
        states: an ``AndoyerState`` trajectory.
        reference: another one, drawn dashed, or None.
        title: the figure's title.

    Returns:
        The matplotlib ``Figure``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import jax.numpy as jnp, attjax as aj, attjax.plotting as ap
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(0.39499, 0.37, 0.10307), dt=1.0, n_steps=100)
    >>> andoyer = aj.to_andoyer(sol.ys, aj.Inertia(0.39499, 0.37, 0.10307))
    >>> len(ap.plot_andoyer(sol.ts, andoyer).axes)
    2
    """
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True, layout="constrained")
    panels = (("GLH", "momentum [kg km^2 rad/s]", title), ("glh", "angle [rad]", None))
    for ax, (names, ylabel, heading) in zip(axes, panels, strict=True):
        pick = lambda s: None if s is None else np.stack([np.asarray(getattr(s, n)) for n in names], -1)  # noqa: B023, E731
        plot_components(
            t, pick(states), list(names), ylabel=ylabel, reference=pick(reference), title=heading, ax=ax
        )
    axes[0].set_xlabel("")
    return fig


# --- sweeps --------------------------------------------------------------------------
SEED_MARK = (0.95, 0.0)  # the seed's asymmetric case: Iy/Ix = 0.95, r0 = 0


def _sweep_plane(result, values, iz_index):
    """``(iy_ix, rate_ratio, values (n_iy, n_ic))`` of one ``Iz/Ix`` slice of a sweep."""
    values = np.asarray(getattr(result, values) if isinstance(values, str) else values, float)
    if values.shape == result.shape:
        values = values[:, iz_index, :]
    if values.shape != (len(result.iy_ix), len(result.omega0)):
        raise ValueError(f"values must have the sweep's shape {result.shape}, got {values.shape}")
    return np.asarray(result.iy_ix, float), np.asarray(result.rate_ratio, float), values


def _axes(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    return ax


def _finish_map(ax, result, iz_index, mark, title):
    if mark is not None:
        ax.plot(*mark, marker="*", ms=14, mfc="w", mec="k", ls="none", label="seed case")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel("Iy / Ix")
    ax.set_ylabel("rate ratio r0 / |(p0, q0)|")
    ax.set_title(title or f"Iz/Ix = {float(result.iz_ix[iz_index]):.4g}")
    return ax


def plot_sweep_map(result, field, *, iz_index=0, scale=1.0, label=None, mark=SEED_MARK, title=None,
                   cmap="viridis", ax=None):  # fmt: skip
    """A heatmap of one summary of a sweep against ``Iy/Ix`` and the rate ratio.

    Initial conditions that are not a sorted grid of rate ratios are drawn as points.

    Arguments:
        result: a ``SweepResult``.
        field: a summary's name (``"nutation_amplitude"``, ``"r_period"``, ...) or an array of
            the sweep's shape.
        iz_index: which ``Iz/Ix`` of the grid to draw.
        scale: the values are multiplied by it (units).
        label: the colour bar's label.
        mark: the ``(Iy/Ix, rate ratio)`` starred (default: the seed's case), or None.
        title: the axes' title.
        cmap: the matplotlib colour map.
        ax: the matplotlib axes to draw on; a new figure's when None.

    Returns:
        The matplotlib ``Axes``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import numpy as np, attjax as aj, attjax.plotting as ap
    >>> omega0 = aj.rate_ratio_grid(np.linspace(0, 1, 3))
    >>> res = aj.sweep(np.linspace(0.8, 1.2, 3), 0.26, omega0, dt=1.0, n_steps=500)
    >>> ap.plot_sweep_map(res, "nutation_max").get_xlabel()
    'Iy / Ix'
    """
    ax = _axes(ax)
    iy, rho, values = _sweep_plane(result, field, iz_index)
    values = values * scale
    if len(rho) > 1 and np.all(np.diff(rho) > 0) and len(iy) > 1:
        artist = ax.pcolormesh(iy, rho, values.T, shading="nearest", cmap=cmap)
    else:
        xx, yy = np.meshgrid(iy, rho, indexing="ij")
        artist = ax.scatter(xx.ravel(), yy.ravel(), c=values.ravel(), s=12, cmap=cmap)
    ax.figure.colorbar(artist, ax=ax, label=label or (field if isinstance(field, str) else None))
    return _finish_map(ax, result, iz_index, mark, title)


REGIME_CLASSES = (  # (regime, flips) -> label, color
    ((1, False), "major axis", "#1f77b4"),
    ((1, True), "major axis, flips", "#9ecae1"),
    ((-1, False), "minor axis", "#d62728"),
    ((-1, True), "minor axis, flips", "#fc9272"),
    ((0, None), "undetermined", "#bbbbbb"),
)


def plot_regime_map(result, *, iz_index=0, mark=SEED_MARK, title=None, ax=None):
    """The regime each body of a sweep showed (rotation about the major or the minor axis,
    flipping or not) against ``Iy/Ix`` and the rate ratio, with the analytic separatrix
    ``|G|^2 = 2 T I_mid`` over it when the initial rates share ``(p0, q0)`` (as from
    ``rate_ratio_grid``): it is then evaluated exactly on a fine grid.

    Arguments:
        result: a ``SweepResult``.
        iz_index: which ``Iz/Ix`` of the grid to draw.
        mark: the ``(Iy/Ix, rate ratio)`` starred (default: the seed's case), or None.
        title: the axes' title.
        ax: the matplotlib axes to draw on; a new figure's when None.

    Returns:
        The matplotlib ``Axes``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import numpy as np, attjax as aj, attjax.plotting as ap
    >>> omega0 = aj.rate_ratio_grid(np.linspace(0, 1, 3))
    >>> res = aj.sweep(np.linspace(0.8, 1.2, 3), 0.26, omega0, dt=1.0, n_steps=500)
    >>> ap.plot_regime_map(res).get_xlabel()
    'Iy / Ix'
    """

    ax = _axes(ax)
    iy, rho, regime = _sweep_plane(result, "regime", iz_index)
    _, _, flips = _sweep_plane(result, "flips", iz_index)
    xx, yy = np.meshgrid(iy, rho, indexing="ij")
    for (code, flip), label, color in REGIME_CLASSES:
        pick = (regime == code) & ((flips > 0.5) == flip if flip is not None else True)
        if pick.any():
            ax.scatter(xx[pick], yy[pick], s=16, marker="s", color=color, label=label)
    transverse = result.omega0[0, :2]
    if np.allclose(result.omega0[:, :2], transverse) and len(iy) > 1 and np.ptp(rho) > 0:
        fine_iy = np.linspace(iy.min(), iy.max(), 300)
        fine_rho = np.linspace(rho.min(), rho.max(), 300)
        iz = float(result.iz_ix[iz_index])
        omega = rate_ratio_grid(fine_rho, transverse)
        margin = np.asarray(separatrix_margin(Inertia(1.0, fine_iy[:, None], iz), omega[None]))
        if margin.min() < 0 < margin.max():
            ax.contour(fine_iy, fine_rho, margin.T, levels=[0], colors="k", linewidths=1.4)
            ax.plot([], [], "k-", label="analytic separatrix")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _finish_map(ax, result, iz_index, mark, title)
