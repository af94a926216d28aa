"""Surface torques on a body of flat facets: aerodynamic drag (and, next, radiation pressure).

A facet is a flat plate fixed in the body: its outward unit normal, its area, its centroid
(from the centre of mass) and its optical coefficients. Self-shadowing between facets is not
modelled: every facet facing the flow (or the Sun) feels it in full, as in Basilisk's facet
effectors.
"""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, concrete
from ..base._pytree import batch_shape_of, pytree_dataclass, static_functions
from ..environment._frames import EARTH_ROTATION_RATE
from ._rotations import components, cross_components, rotate_components
from ._torques import AbstractTorque, _unit

UNIT_NORMAL = 1e-9  # a normal's length may differ from 1 by this much (rounding of its components)


@pytree_dataclass
class Facets:
    """Flat plates fixed in the body, for the surface torques.

    Arguments:
        normals: ``(..., k, 3)`` outward unit normals, body axes.
        areas: ``(..., k)`` m^2, non-negative.
        centroids: ``(..., k, 3)`` m, each plate's centroid from the centre of mass, body axes.
        specular, diffuse: ``(..., k)``, radiation pressure's reflection coefficients, each in
            ``[0, 1]`` with ``specular + diffuse <= 1`` (the rest is absorbed); zero by default.

    Leading axes beyond the facets' carry the ensemble's batch (a body of its own per member).

    Raises:
        ValueError: for shapes that disagree, values that are not finite, a normal that is not a
            unit vector, a negative area or coefficients outside their range, each naming the
            facet.

    >>> import numpy as np
    >>> plate = Facets(np.array([[0.0, 0.0, 1.0]]), np.array([0.03]), np.array([[0.0, 0.0, 0.05]]))
    >>> plate.count, plate.specular.tolist()
    (1, [0.0])
    """

    normals: object
    areas: object
    centroids: object
    specular: object = None
    diffuse: object = None
    event_ndim: ClassVar = {"normals": 2, "areas": 1, "centroids": 2, "specular": 1, "diffuse": 1}

    def __post_init__(self):
        for name in ("specular", "diffuse"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, jnp.zeros_like(jnp.asarray(self.areas, float)))
        values = concrete(self.normals, self.areas, self.centroids, self.specular, self.diffuse)
        if values is None:
            return
        normals, areas, centroids, specular, diffuse = (np.asarray(x, float) for x in values)
        if normals.ndim < 2 or normals.shape[-1] != 3:
            raise ValueError(f"Facets.normals must have shape (..., k, 3), got {normals.shape}")
        k = normals.shape[-2]
        if centroids.shape[-2:] != (k, 3):
            raise ValueError(
                f"Facets.centroids must have shape (..., {k}, 3) as the normals, got {centroids.shape}"
            )
        for name, x in (("areas", areas), ("specular", specular), ("diffuse", diffuse)):
            if x.shape[-1:] != (k,):
                raise ValueError(f"Facets.{name} must have shape (..., {k}), one per facet, got {x.shape}")
        named = dict(normals=normals, areas=areas, centroids=centroids, specular=specular, diffuse=diffuse)
        for name, x in named.items():
            check_finite(f"Facets.{name}", x)
        length = np.linalg.norm(normals, axis=-1)
        checks = (
            (np.abs(length - 1) > UNIT_NORMAL, "normal is not a unit vector", length),
            (areas < 0, "area is negative", areas),
            ((specular < 0) | (specular > 1), "specular coefficient is outside [0, 1]", specular),
            ((diffuse < 0) | (diffuse > 1), "diffuse coefficient is outside [0, 1]", diffuse),
            (specular + diffuse > 1 + 1e-12, "specular + diffuse exceeds 1", specular + diffuse),
        )
        for bad, what, value in checks:
            if bad.any():
                at = np.unravel_index(int(np.argmax(bad)), bad.shape)
                raise ValueError(f"facet {at[-1]}'s {what}: {float(value[at]):.12g}")
        batch_shape_of(self)

    @property
    def count(self):
        """The number of facets ``k``."""
        return int(np.shape(self.normals)[-2])

    def facet(self, i):
        """``(normal, area, centroid)`` of facet ``i`` as component tuples (and an array)."""
        normals, centroids = jnp.asarray(self.normals), jnp.asarray(self.centroids)
        return (
            components(normals[..., i, :]),
            jnp.asarray(self.areas)[..., i],
            components(centroids[..., i, :]),
        )


def smooth_positive(x, width):
    """``max(0, x)``, or with a ``width`` the smooth ``(x + sqrt(x^2 + width^2)) / 2``: above it by
    ``width / 2`` at ``x = 0`` and by about ``width^2 / (4 |x|)`` for ``|x| >> width``."""
    if width is None:
        return jnp.maximum(x, 0.0)
    return 0.5 * (x + jnp.sqrt(x * x + width * width))


class _AerodynamicRows:
    """``AerodynamicTorque`` on component rows: the flow once per stage time, then per facet
    ``-q A_i g(n_i . v) r_i x v`` (``q = 1/2 rho |v|^2 C_D``, ``v`` the unit velocity relative
    to the air) summed as ``-q (sum_i A_i g(n_i . v) r_i) x v``."""

    def __init__(self, model):
        self.model = model
        self.facets = [model.facets.facet(i) for i in range(model.facets.count)]

    def __call__(self, t, omega, q):
        pressure, flow = self.model.flow(t)  # 1/2 rho |v|^2 C_D, and the inertial unit flow
        v = rotate_components(q, components(flow))
        lever = (0.0, 0.0, 0.0)
        for normal, area, centroid in self.facets:
            facing = smooth_positive(sum(n * x for n, x in zip(normal, v, strict=True)), self.model.smooth)
            lever = tuple(s + area * facing * c for s, c in zip(lever, centroid, strict=True))
        return tuple(-pressure * x for x in cross_components(lever, v))


@pytree_dataclass
class AerodynamicTorque(AbstractTorque):
    """The drag torque on a body of flat facets: each facet facing the flow feels
    ``F_i = -1/2 rho |v|^2 C_D A_i max(0, n_i . v_hat) v_hat``, and the torque is
    ``sum_i r_i x F_i`` (body axes, about the centre of mass).

    ``v`` is the spacecraft's velocity relative to the air, which co-rotates with the Earth:
    ``v = v_orbit - omega_E x r``. The body's own rotation is neglected in the flow (at 0.1 rad/s
    a 0.2 m lever moves at 0.02 m/s against 7.7 km/s), and so is the shadowing of one facet by
    another. The facet's ``max`` has a kink where the facet turns edge-on, where RK4 loses its
    order; ``smooth`` replaces it by ``smooth_positive`` of that width, for fits and gradients,
    at a modelling error of ``smooth / 2`` of a facet's projected area at the edge.

    Arguments:
        facets: the body's ``Facets``.
        orbit: the spacecraft's orbit (``position(t)``, ``velocity(t)``).
        atmosphere: ``atmosphere(t, r) -> rho`` kg/m^3 (``ExponentialAtmosphere``,
            ``SampledAtmosphere``, or a function of your own).
        cd: the drag coefficient (2.2, the usual free-molecular flat-plate value).
        smooth: ``None`` (the exact ``max``) or the width of the smooth variant (e.g. 0.01).
        rotation: inertial to Earth-fixed, a function of ``t`` (``EarthRotation(epoch)``): its
            pole is the air's rotation axis; by default the inertial z axis (the J2000 pole:
            precession moves the true pole about 20" a year from it, which tilts the air's
            velocity by 1e-4 of its size per 0.006 rad, negligible against the density's
            uncertainty).
        air_rate: the air's rotation rate about that pole, rad/s (the Earth's,
            ``EARTH_ROTATION_RATE``); 0 takes the air at rest in the inertial frame, as
            Basilisk's ``facetDragDynamicEffector`` does without a wind message.

    Raises:
        TypeError: for facets that are not ``Facets``, an orbit without ``velocity(t)`` or an
            atmosphere that is not callable.
        ValueError: for a ``cd`` or ``smooth`` that is not a positive number, or an ``air_rate``
            that is not finite.

    >>> import jax.numpy as jnp, numpy as np, attjax as aj
    >>> plate = aj.Facets(np.array([[1.0, 0.0, 0.0]]), np.array([0.03]), np.array([[0.0, 0.1, 0.0]]))
    >>> drag = AerodynamicTorque(plate, aj.CircularOrbit(aj.EARTH_RADIUS + 4e5), aj.ExponentialAtmosphere())
    >>> s = aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0.0, jnp.sin(jnp.pi / 4), jnp.cos(jnp.pi / 4)]))
    >>> tau = drag(0.0, s, aj.Dynamics(aj.Inertia(0.03, 0.03, 0.01)))
    >>> f"{float(tau[2]):.2e}"  # N m: the flow on the plate's face, 0.1 m off the centre of mass
    '6.33e-07'
    """

    facets: object = None
    orbit: object = None
    atmosphere: object = static_functions()
    cd: object = 2.2
    smooth: object = None
    rotation: object = static_functions(default=None)
    air_rate: object = EARTH_ROTATION_RATE
    event_ndim: ClassVar = {"facets": None, "orbit": None, "atmosphere": None, "cd": 0, "smooth": None,
                            "rotation": None, "air_rate": None}  # fmt: skip
    reads_rates: ClassVar[bool] = False

    def __post_init__(self):
        if not isinstance(self.facets, Facets):
            raise TypeError(f"AerodynamicTorque.facets must be Facets(...), got {type(self.facets).__name__}")
        if not callable(getattr(self.orbit, "velocity", None)):
            raise TypeError(f"AerodynamicTorque.orbit must have velocity(t), got {type(self.orbit).__name__}")
        if not callable(self.atmosphere):
            raise TypeError(
                f"AerodynamicTorque.atmosphere must be a density model atmosphere(t, r), got "
                f"{type(self.atmosphere).__name__}"
            )
        for name in ("cd", "smooth"):
            value = getattr(self, name)
            values = None if value is None else concrete(value)
            if values is not None:
                x = np.asarray(values[0], float)
                if not np.all(np.isfinite(x)) or np.any(x <= 0):
                    raise ValueError(f"AerodynamicTorque.{name} must be positive, got {x.tolist()}")
        values = concrete(self.air_rate)
        if values is not None:
            check_finite("AerodynamicTorque.air_rate", np.asarray(values[0], float))
        batch_shape_of(self)

    def flow(self, t):
        """``(pressure, v_hat)``: ``1/2 rho |v|^2 C_D`` and the unit velocity relative to the air,
        inertial components ``(..., 3)``, at ``t``."""
        r, v = jnp.asarray(self.orbit.position(t)), jnp.asarray(self.orbit.velocity(t))
        pole = (
            jnp.array([0.0, 0.0, 1.0], r.dtype)
            if self.rotation is None
            else jnp.asarray(self.rotation(t))[..., 2, :]
        )
        v = v - self.air_rate * jnp.cross(pole, r)
        speed2 = jnp.sum(v * v, axis=-1)
        pressure = 0.5 * self.atmosphere(t, r) * speed2 * self.cd
        return pressure, v / jnp.sqrt(speed2)[..., None]

    def rows(self, inertia):
        return _AerodynamicRows(self)

    def __call__(self, t, state, args):
        return jnp.stack(self.rows(None)(t, None, _unit(state.q)), -1)
