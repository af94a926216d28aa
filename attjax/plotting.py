"""Matplotlib figures of attitude histories (imported on demand: ``import attjax.plotting``).

Each function draws on ``ax`` (a new figure when ``None``) and returns the axes. Pass a
closed-form solution as ``reference`` to overlay it, dashed, on the numerical one.
"""

import matplotlib.pyplot as plt
import numpy as np


def plot_components(
    t, values, labels, *, ylabel, reference=None, reference_label="closed form", title=None, ax=None
):
    """Each column of ``values`` (shape ``(n_t, k)``) against ``t`` in seconds."""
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
    """Quaternion components ``q1..q4`` (scalar last) of a trajectory."""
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
    """Body rates ``p, q, r`` of a trajectory, in rad/s."""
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
    """The spin axis in the body frame: ``(p, q)`` traces a circle as it precesses about z."""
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
    """Andoyer variables of a trajectory: metric ``G, L, H`` above, angles ``g, l, h`` below."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True, layout="constrained")
    panels = (("GLH", "momentum [kg km^2 rad/s]", title), ("glh", "angle [rad]", None))
    for ax, (names, ylabel, heading) in zip(axes, panels, strict=True):
        pick = lambda s: None if s is None else np.stack([np.asarray(getattr(s, n)) for n in names], -1)  # noqa: B023, E731
        plot_components(
            t, pick(states), list(names), ylabel=ylabel, reference=pick(reference), title=heading, ax=ax
        )
    axes[0].set_xlabel("")
    return fig
