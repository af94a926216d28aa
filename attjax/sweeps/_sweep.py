"""Monte Carlo sweeps over inertia ratios and initial conditions: chunked, sharded, resumable."""

import dataclasses
import functools
import json
import math
import operator
import os
import pathlib
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .._version import __version__
from ..base._checkpoint import Checkpoint, atomic_savez, fingerprint
from ..base._checks import broadcast_batch, check_finite, first_bad, where_text
from ..base._compile import bucket
from ..base._progress import ProgressBar
from ..base._pytree import unchecked
from ..dynamics._inertia import Inertia
from ..dynamics._quaternion import QuaternionState, check_unit_quaternions
from ..dynamics._state import representation_of
from ..dynamics._vector_field import Dynamics, unchecked_dynamics
from ..solvers._integrate import LOOP, check_step, float_dtype, positive_int, propagate, run
from ..solvers._solution import SaveAt
from ..solvers._solvers import RK4
from ._summaries import SUMMARY_FIELDS, SweepSummaries, finish_on_host

SWEEP_FORMAT = "attjax.sweep"
RESULT_FILE = "sweep.npz"
LARGE_SWEEP = 2**15  # bodies per device from which a one-chunk sweep pads to 16 sizes per octave


@dataclasses.dataclass(frozen=True, eq=False)
class SweepResult:
    """The per-body summaries of a sweep, on the grid ``(n_iy, n_iz, n_ic)``.

    ``result.nutation_max`` (and every name in ``attjax.SUMMARY_FIELDS``) is an array of shape
    ``(len(iy_ix), len(iz_ix), len(omega0))``. ``save(path)`` writes one ``.npz`` with a JSON
    description; ``SweepResult.load`` reads it back (without the ``torque`` and
    ``rotor_momentum`` the sweep ran with, which are not saved); ``to_xarray()`` gives an
    ``xarray.Dataset`` with labelled coordinates and units.

    Attributes:
        iy_ix, iz_ix: the grid's ratios ``(n_iy,)``, ``(n_iz,)``.
        omega0, q0: the initial conditions ``(n_ic, 3)``, ``(n_ic, 4)``.
        dt, n_steps, summary_every: the run's step, steps and summary spacing.
        summaries: ``{name: (n_iy, n_iz, n_ic) array}``.
        trajectories: a recorded body's index ``(i, j, k)`` -> ``(t, QuaternionState)``.
        torque, rotor_momentum: those of the run.

    >>> import numpy as np, attjax as aj
    >>> res = aj.sweep([0.9, 1.1], 0.26, [[0.0246, 0.01, 0.0]], dt=1.0, n_steps=200)
    >>> res.nutation_max.shape, res.rate_ratio.shape
    ((2, 1, 1), (1,))
    """

    iy_ix: np.ndarray
    iz_ix: np.ndarray
    omega0: np.ndarray
    q0: np.ndarray
    dt: float
    n_steps: int
    summary_every: int
    summaries: dict
    trajectories: dict = dataclasses.field(default_factory=dict)
    torque: object = None
    rotor_momentum: object = None

    def __getattr__(self, name):
        summaries = self.__dict__.get("summaries", {})
        if name in summaries:
            return summaries[name]
        raise AttributeError(f"SweepResult has no field {name!r}; summaries: {', '.join(summaries)}")

    @property
    def shape(self):
        return (len(self.iy_ix), len(self.iz_ix), len(self.omega0))

    @property
    def horizon(self):
        return self.n_steps * self.dt

    @property
    def rate_ratio(self):
        """``r0 / sqrt(p0^2 + q0^2)`` of each initial condition, ``(n_ic,)`` (inf for a spin about z)."""
        with np.errstate(divide="ignore"):
            return self.omega0[:, 2] / np.hypot(self.omega0[:, 0], self.omega0[:, 1])

    @property
    def nutation_amplitude(self):
        """Half the range of the nutation angle, rad."""
        return 0.5 * (self.nutation_max - self.nutation_min)

    def to_xarray(self):
        """The summaries as an ``xarray.Dataset`` with labelled coordinates and units.

        Each summary of ``SUMMARY_FIELDS`` is a variable on the dimensions ``(iy_ix, iz_ix,
        initial_condition)``, with its unit (``units``) and meaning (``description``) as
        attributes. The coordinates are the grid's ratios ``iy_ix`` and ``iz_ix``, the
        initial conditions' index, and on it their rates ``omega0`` ``(initial_condition,
        axis)``, quaternions ``q0`` ``(initial_condition, component)`` (scalar last) and
        ``rate_ratio``; the step, the horizon and the conventions are the dataset's attributes.
        The recorded trajectories, the torque and the rotor momentum are not included. Needs
        ``xarray`` (``pip install attjax[xarray]``, which also brings ``h5netcdf`` and ``h5py``
        for ``Dataset.to_netcdf(path, engine="h5netcdf")``).

        Returns:
            An ``xarray.Dataset``.

        >>> import attjax as aj
        >>> result = aj.SweepResult(np.array([0.9, 1.0]), np.array([0.3]), np.array([[0.0, 0.01, 0.1]]),
        ...     np.array([[0.0, 0.0, 0.0, 1.0]]), 1.0, 10, 1,
        ...     {k: np.zeros((2, 1, 1)) for k in aj.SUMMARY_FIELDS})
        >>> ds = result.to_xarray()
        >>> ds.nutation_max.dims, ds.nutation_max.attrs["units"], ds.iy_ix.values.tolist()
        (('iy_ix', 'iz_ix', 'initial_condition'), 'rad', [0.9, 1.0])
        """
        try:
            import xarray as xr
        except ImportError:
            raise ImportError("SweepResult.to_xarray needs xarray: pip install attjax[xarray]") from None

        grid = ("iy_ix", "iz_ix", "initial_condition")
        data = {name: (grid, np.asarray(self.summaries[name]), {"units": unit, "description": text})
                for name, (unit, text) in SUMMARY_FIELDS.items() if name in self.summaries}  # fmt: skip
        coords = {
            "iy_ix": ("iy_ix", np.asarray(self.iy_ix), {"units": "1", "long_name": "Iy / Ix"}),
            "iz_ix": ("iz_ix", np.asarray(self.iz_ix), {"units": "1", "long_name": "Iz / Ix"}),
            "initial_condition": ("initial_condition", np.arange(len(self.omega0))),
            "axis": ("axis", ["x", "y", "z"]),
            "component": ("component", ["q1", "q2", "q3", "q4"]),
            "omega0": (("initial_condition", "axis"), np.asarray(self.omega0),
                       {"units": "rad/s", "long_name": "initial body rates (p, q, r)"}),
            "q0": (("initial_condition", "component"), np.asarray(self.q0),
                   {"units": "1", "long_name": "initial quaternion, scalar last (inertial to body)"}),
            "rate_ratio": ("initial_condition", self.rate_ratio,
                           {"units": "1", "long_name": "r0 / sqrt(p0^2 + q0^2)"}),
        }  # fmt: skip
        attrs = {
            "dt": float(self.dt), "dt_units": "s", "n_steps": int(self.n_steps),
            "summary_every": int(self.summary_every), "horizon": float(self.horizon), "horizon_units": "s",
            "conventions": "scalar-last quaternions; the attitude matrix maps inertial to body",
            "source": f"attjax {__version__} sweep",
        }  # fmt: skip
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def save(self, path):
        """Write the result to one ``.npz`` (atomically): arrays plus a JSON ``metadata`` entry."""
        atomic_savez(path, **_result_arrays(self))

    @classmethod
    def load(cls, path):
        """Read a result written by ``save`` (or the ``sweep.npz`` of a checkpoint directory)."""
        path = pathlib.Path(path)
        if path.is_dir():
            path = path / RESULT_FILE
        with np.load(path) as data:
            meta = json.loads(str(data["metadata"]))
            if meta.get("format") != SWEEP_FORMAT:
                raise ValueError(f"{path} is not an attjax sweep result")
            return cls(
                **{k: data[k] for k in ("iy_ix", "iz_ix", "omega0", "q0")},
                **{k: meta[k] for k in ("dt", "n_steps", "summary_every")},
                summaries={k: data[k] for k in SUMMARY_FIELDS},
            )


def _result_arrays(result):
    metadata = {
        "format": SWEEP_FORMAT,
        "dt": result.dt,
        "n_steps": result.n_steps,
        "summary_every": result.summary_every,
        "axes": ["iy_ix", "iz_ix", "initial condition (omega0, q0)"],
        "fields": {k: {"unit": u, "description": d} for k, (u, d) in SUMMARY_FIELDS.items()},
        "inputs": {
            "iy_ix": "Iy/Ix grid", "iz_ix": "Iz/Ix grid",
            "omega0": "initial body rates (p, q, r), rad/s", "q0": "initial quaternion, scalar last",
        },
    }  # fmt: skip
    return {
        "iy_ix": result.iy_ix,
        "iz_ix": result.iz_ix,
        "omega0": result.omega0,
        "q0": result.q0,
        **result.summaries,
        "metadata": np.array(json.dumps(metadata)),
    }


def sweep(
    iy_ix,
    iz_ix,
    omega0,
    q0=None,
    *,
    dt,
    n_steps,
    summary_every=10,
    record=(),
    record_every=1,
    chunk_size=None,
    memory_fraction=0.5,
    devices=None,
    checkpoint=None,
    progress=None,
    torque=None,
    rotor_momentum=None,
):
    """The summaries of every body of the grid ``iy_ix x iz_ix x initial conditions``.

    Each body (``Ix = 1``, ``Iy = iy_ix[i]``, ``Iz = iz_ix[j]``, rates ``omega0[k]``, attitude
    ``q0[k]``) is propagated by RK4 while its summaries (``attjax.SUMMARY_FIELDS``: nutation
    range and mean, amplitude and period of ``r``, regime and flips, energy and momentum drift)
    are accumulated every ``summary_every`` steps; no trajectory is stored, so memory grows
    with the bodies, not the horizon. Work is split into chunks, each sharded over the
    devices. The float dtype is that of the inputs; every input is validated before any work.

    Arguments:
        iy_ix: ``(n_iy,)`` ratios ``Iy/Ix``.
        iz_ix: ``(n_iz,)`` ratios ``Iz/Ix``.
        omega0: ``(n_ic, 3)`` initial rates, rad/s (``rate_ratio_grid``, ``random_initial_conditions``).
        q0: ``(n_ic, 4)`` initial attitudes; the identity by default.
        dt: the RK4 step, s.
        n_steps: the steps.
        summary_every: the steps between two summary samples.
        record: body indices ``(i, j, k)`` whose trajectories are kept, every ``record_every``
            steps.
        record_every: their spacing, in steps.
        chunk_size: bodies per chunk; by default what fits in ``memory_fraction`` of the free
            memory (``chunk_size_for_memory``).
        memory_fraction: see ``chunk_size``.
        devices: the devices a chunk is sharded over; all of ``jax.devices()`` by default.
        checkpoint: a directory: every finished chunk is written atomically there, and a rerun
            resumes; a directory made with other parameters is refused.
        progress: ``progress(done, total)`` called with body counts, or ``True`` for a
            ``ProgressBar``.
        torque, rotor_momentum: those of ``propagate``, their array fields batched like the
            bodies (broadcasting against ``(n_iy, n_iz, n_ic)``). With either, the nutation
            comes from the total momentum ``J omega + h``.

    Returns:
        A ``SweepResult``.

    Raises:
        ValueError: for a grid that is not a real body's (the triangle inequality), inputs
            that are not finite or of the wrong shape, a bad step or count, or a checkpoint
            directory made with other parameters (listing the differences).

    >>> import numpy as np
    >>> res = sweep([0.9, 1.1], 0.26, [[0.0246, 0.01, 0.0]], dt=1.0, n_steps=2000)
    >>> res.regime[:, 0, 0].tolist(), res.flips[:, 0, 0].tolist()
    ([1, 1], [False, True])
    >>> round(float(res.r_period[0, 0, 0]), 1)  # s
    440.6
    """
    spec, record = _validate(
        iy_ix, iz_ix, omega0, q0, dt, n_steps, summary_every, record, record_every, torque, rotor_momentum
    )
    devices = _devices(devices)
    if progress is True:
        progress = ProgressBar()
    elif progress is not None and progress is not False and not callable(progress):
        raise TypeError(f"progress must be a function progress(done, total), True or None, got {progress!r}")
    if not 0 < memory_fraction <= 1:
        raise ValueError(f"memory_fraction must be in (0, 1], got {memory_fraction}")
    n_bodies = math.prod(spec.shape)
    if chunk_size is not None:
        chunk_size = positive_int("chunk_size", chunk_size)
    store = None
    if checkpoint is not None:
        store = Checkpoint(
            checkpoint,
            kind=SWEEP_FORMAT,
            scalars={"dt": spec.dt, "n_steps": spec.n_steps, "summary_every": spec.summary_every,
                     "dtype": spec.iy_ix.dtype.name, **_dynamics_description(spec)},
            arrays={k: getattr(spec, k) for k in ("iy_ix", "iz_ix", "omega0", "q0")},
            chunk_size=chunk_size,
            default_chunk_size=lambda: _auto_chunk(n_bodies, spec, devices, memory_fraction),
            n_items=n_bodies,
            fields=SUMMARY_FIELDS,
            writer=jax.process_index() == 0,
        )  # fmt: skip
        chunk_size = store.chunk_size
    elif chunk_size is None:
        chunk_size = _auto_chunk(n_bodies, spec, devices, memory_fraction)

    # Every device gets at least two bodies: XLA compiles one-element arrays as scalars, whose
    # rounding differs (measured 1e-15 in momentum_drift), so a one-body sweep would not
    # reproduce the same body in a batch bit for bit.
    # A sweep of one chunk is padded to a bucket of bodies per device, so that sweeps of other
    # sizes in the bucket run the same compiled program: under 25% more bodies, and under 1/16
    # more from LARGE_SWEEP bodies per device on, where the run costs more than its compilation.
    per_device = max(2, -(-min(chunk_size, n_bodies) // len(devices)))
    per_octave = 16 if per_device >= LARGE_SWEEP else 4
    padded = (bucket(per_device, per_octave) if n_bodies <= chunk_size else per_device) * len(devices)
    n_chunks = -(-n_bodies // chunk_size)
    run_chunk = _chunk_runner(spec, devices, padded)
    out = {}
    done = 0
    pending = []
    for c in range(n_chunks):
        start, stop = c * chunk_size, min(n_bodies, (c + 1) * chunk_size)
        values = store.load(c, SUMMARY_FIELDS, stop - start) if store else None
        if values is None:
            pending.append((c, start, stop))
            continue
        _place(out, values, start, n_bodies)
        done += stop - start
    if progress:
        progress(done, n_bodies)
    for c, start, stop in pending:
        values = run_chunk(start, stop)
        if store:
            store.save(c, values)
        _place(out, values, start, n_bodies)
        done += stop - start
        if progress:
            progress(done, n_bodies)

    result = dataclasses.replace(
        spec,
        summaries={k: out[k].reshape(spec.shape) for k in SUMMARY_FIELDS},
        trajectories=_record(spec, record, record_every),
    )
    if store and store.writer:
        result.save(store.directory / RESULT_FILE)
    return result


def _place(out, values, start, n_bodies):
    for name, v in values.items():
        if name not in out:
            out[name] = np.empty(n_bodies, v.dtype)
        out[name][start : start + len(v)] = v


def _grid(name, value, dtype=None):
    value = np.asarray(value, dtype)
    if value.ndim > 1:
        raise ValueError(f"{name} must be a number or a 1-D grid, got shape {value.shape}")
    value = np.atleast_1d(value)
    if value.size == 0:
        raise ValueError(f"{name} is empty: give at least one value")
    check_finite(name, value)
    return value


def _validate(iy_ix, iz_ix, omega0, q0, dt, n_steps, summary_every, record, record_every, torque, rotor):
    dtype = np.dtype(
        float_dtype(*(jnp.asarray(x) for x in (iy_ix, iz_ix, omega0) + ((q0,) if q0 is not None else ())))
    )
    iy, iz = _grid("iy_ix", iy_ix, dtype), _grid("iz_ix", iz_ix, dtype)
    for name, grid in (("iy_ix", iy), ("iz_ix", iz)):
        if (grid <= 0).any():
            i = first_bad(grid <= 0)
            raise ValueError(f"{name} must be positive, got {grid[i]} at {name}{list(i)}")
    eps = 8 * np.finfo(dtype).eps
    for i, y in enumerate(iy):
        bad = (y > (1 + iz) * (1 + eps)) | (iz > (1 + y) * (1 + eps)) | (1 > (y + iz) * (1 + eps))
        if bad.any():
            (j,) = first_bad(bad)
            raise ValueError(
                f"iy_ix[{i}] = {y} with iz_ix[{j}] = {iz[j]} is not a physical body: the triangle "
                f"inequality needs |1 - Iz/Ix| <= Iy/Ix <= 1 + Iz/Ix, here "
                f"{abs(1 - iz[j]):.6g} <= Iy/Ix <= {1 + iz[j]:.6g}"
            )
    omega = np.asarray(omega0, dtype)
    omega = omega[None] if omega.ndim == 1 else omega
    if omega.ndim != 2 or omega.shape[-1] != 3:
        raise ValueError(f"omega0 must have shape (3,) or (n, 3), got shape {np.shape(omega0)}")
    if len(omega) == 0:
        raise ValueError("omega0 is empty: give at least one initial condition")
    check_finite("omega0", omega)
    at_rest = ~(omega != 0).any(axis=-1)
    if at_rest.any():
        i = first_bad(at_rest)
        raise ValueError(f"omega0 must be nonzero (a body at rest has no nutation or period){where_text(i)}")
    if q0 is None:
        q = np.zeros((len(omega), 4), dtype)
        q[:, 3] = 1
    else:
        q = np.asarray(q0, dtype)
        if q.shape[-1:] != (4,) or q.ndim > 2:
            raise ValueError(f"q0 must have shape (4,) or (n, 4), got shape {q.shape}")
        try:
            q = np.broadcast_to(q, omega.shape[:1] + (4,)).copy()
        except ValueError:
            raise ValueError(f"q0 has {len(q)} rows but omega0 has {len(omega)}") from None
        check_finite("q0", q)
        check_unit_quaternions("q0", q)
    dt_value = check_step(dt)
    n_steps = positive_int("n_steps", n_steps)
    summary_every = positive_int("summary_every", summary_every)
    record_every = positive_int("record_every", record_every)
    for name, value in (("summary_every", summary_every), ("record_every", record_every)):
        if value > n_steps:
            raise ValueError(f"{name} must not exceed n_steps, got {name}={value} > n_steps={n_steps}")
    shape = (len(iy), len(iz), len(omega))
    record = tuple(tuple(operator.index(i) for i in index) for index in record)
    for index in record:
        if len(index) != 3 or not all(0 <= i < n for i, n in zip(index, shape, strict=True)):
            raise ValueError(f"record index {index} is not (i, j, k) within the sweep's shape {shape}")
    # torques and rotor momentum: validated, and their batch axes broadcast with the grid's
    probe = Dynamics(Inertia(1.0, 1.0, 1.0), torque=torque, rotor_momentum=rotor)
    broadcast_batch({"the grid (n_iy, n_iz, n_ic)": shape, "torque, rotor_momentum": probe.batch_shape})
    # The grid with no summaries yet: what every chunk reads its bodies from.
    spec = SweepResult(
        iy, iz, omega, q, float(dt_value), n_steps, summary_every, summaries={},
        torque=probe.torque, rotor_momentum=probe.rotor_momentum,
    )  # fmt: skip
    return spec, record


def _dynamics_description(spec):
    """What pins the torques and rotor momentum in a checkpoint's manifest: the terms by name
    (functions by their qualified name: a different function refuses to resume, the same one
    in a new process resumes) and every array by its path and fingerprint."""
    out = {}
    for name in ("torque", "rotor_momentum"):
        value = getattr(spec, name)
        if value is None:
            continue
        terms = value.terms if hasattr(value, "terms") else (value,)
        leaves = jax.tree_util.tree_flatten_with_path(value)[0]
        out[name] = {
            "terms": [_qualified_name(term) for term in terms],
            "arrays": {jax.tree_util.keystr(path): fingerprint(np.asarray(x)) for path, x in leaves},
        }
    return out


def _qualified_name(obj):
    """``module.qualname`` of a function, of a model's class, or of a partial's function."""
    target = getattr(obj, "func", obj)
    if not hasattr(target, "__qualname__"):
        target = type(target)
    return f"{target.__module__}.{target.__qualname__}"


def _devices(devices):
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices is empty: give at least one JAX device")
    return devices


def _grid_dynamics(spec):
    """The torques and rotor momentum laid out for every body of the grid: ``(torque,
    rotor)`` whose batched leaves are ``(n_bodies, ...)``, and whether each leaf is batched."""
    n = math.prod(spec.shape)
    rows, axes = Dynamics(Inertia(1.0, 1.0, 1.0), spec.torque, spec.rotor_momentum).flatten_batch(
        spec.shape, n
    )
    return rows, axes


def _gather_inputs(spec, index, grid=None):
    """``(state0, dynamics)`` of the bodies ``index`` (flat grid indices), host arrays."""
    i, j, k = np.unravel_index(index, spec.shape)
    inertia = unchecked(Inertia, Ix=np.ones(len(index), spec.iy_ix.dtype), Iy=spec.iy_ix[i], Iz=spec.iz_ix[j])
    state0 = unchecked(QuaternionState, omega=spec.omega0[k], q=spec.q0[k])
    rows, axes = grid if grid is not None else _grid_dynamics(spec)
    take = lambda x, axis: x if axis is None else np.asarray(x)[index]  # noqa: E731
    torque = None if rows.torque is None else jax.tree_util.tree_map(take, rows.torque, axes.torque)
    rotor = rows.rotor_momentum
    if rotor is not None and not callable(rotor):
        rotor = take(rotor, axes.rotor_momentum)
    return state0, unchecked_dynamics(inertia, torque, rotor)


def _chunk_runner(spec, devices, padded):
    """``run(start, stop)``: summaries of bodies ``start..stop`` as numpy arrays, the chunk
    padded to ``padded`` bodies (one compilation) and sharded over ``devices``."""
    mesh = jax.sharding.Mesh(np.asarray(devices), ("bodies",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("bodies"))
    put = lambda x: jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])  # noqa: E731
    dt = jnp.asarray(spec.dt, spec.iy_ix.dtype)
    t0 = jnp.zeros((), spec.iy_ix.dtype)
    grid = _grid_dynamics(spec)
    observer = SweepSummaries(spec.summary_every)

    def run_chunk(start, stop):
        index = np.arange(start, start + padded)
        index[stop - start :] = start  # padding: copies of a valid body, dropped below
        state0, dynamics = _gather_inputs(spec, index, grid)
        # the bodies' leaves are sharded over the devices; the others are the same for all
        axes = grid[1]
        shard = lambda x, axis: x if axis is None else put(np.asarray(x))  # noqa: E731
        torque = dynamics.torque
        if torque is not None:
            torque = jax.tree_util.tree_map(shard, torque, axes.torque)
        rotor = dynamics.rotor_momentum
        if rotor is not None and not callable(rotor):
            rotor = shard(rotor, axes.rotor_momentum)
        state0 = jax.tree_util.tree_map(put, state0)
        dynamics = unchecked_dynamics(jax.tree_util.tree_map(put, dynamics.inertia), torque, rotor)
        values = run(state0, dynamics, t0, dt, observer=observer, n_steps=spec.n_steps, batch=(padded,))
        values = {k: _to_host(v)[: stop - start] for k, v in values.items()}
        return finish_on_host(values, spec.n_steps * spec.dt)

    return run_chunk


def _to_host(x):
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(x)


def _record(spec, record, record_every):
    if not record:
        return {}
    index = np.ravel_multi_index(tuple(np.array(record).T), spec.shape)
    state0, dynamics = _gather_inputs(spec, index)
    solution = propagate(
        QuaternionState(state0.omega, state0.q),
        Inertia(*(dynamics.inertia.moments.T)),
        dt=spec.dt,
        n_steps=spec.n_steps,
        saveat=SaveAt(every=record_every),
        torque=dynamics.torque,
        rotor_momentum=dynamics.rotor_momentum,
    )
    t, states = solution.ts, solution.ys
    t = np.asarray(t)
    return {
        body: (t, QuaternionState(np.asarray(states.omega[n]), np.asarray(states.q[n])))
        for n, body in enumerate(record)
    }


# --- chunk size from memory ----------------------------------------------------------
PROBE_BODIES = 4096
HOST_VALUES_PER_BODY = 2 * (10 + len(SUMMARY_FIELDS))  # gathered inputs and fetched outputs, x2 copies


def free_memory(devices):
    """``(host bytes, per-device bytes or None)`` available now."""
    host = None
    try:
        with open("/proc/meminfo") as f:
            info = dict(line.split(":", 1) for line in f)
        host = int(info["MemAvailable"].split()[0]) * 1024
    except (OSError, KeyError, ValueError):
        try:
            host = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            host = 8 * 2**30  # unknown platform: assume a modest machine
    per_device = []
    for d in devices:
        stats = d.memory_stats() if hasattr(d, "memory_stats") else None
        if stats and "bytes_limit" in stats:
            per_device.append(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
    return host, (min(per_device) if len(per_device) == len(devices) else None)


@functools.cache
def device_bytes_per_body(dtype, summary_every):
    """Device bytes per body of the compiled torque-free loop (arguments, outputs and temporaries)."""
    identity = np.eye(4, dtype=dtype)[3:]
    ones = np.ones(1, dtype)
    spec = SweepResult(
        ones, ones, np.zeros((1, 3), dtype), identity, 1.0, 2 * summary_every + 1, summary_every, {}
    )
    return _probe_bytes(spec)


def _probe_bytes(spec):
    """Device bytes per body of the loop of ``spec`` (its torques included), from the
    compiled program's memory analysis on ``PROBE_BODIES`` bodies."""
    state0, dynamics = _gather_inputs(spec, np.zeros(PROBE_BODIES, int))
    dtype = spec.iy_ix.dtype
    scalar = jnp.zeros((), dtype)
    compiled = LOOP.plain.lower(
        state0, dynamics, scalar, scalar + 1, None, None, rep=representation_of(QuaternionState),
        solver=RK4(), observer=SweepSummaries(spec.summary_every), n_steps=2 * spec.summary_every + 1,
        batch=(PROBE_BODIES,), unroll=1, checkpoint=False,
    ).compile()  # fmt: skip
    stats = compiled.memory_analysis()
    used = stats.argument_size_in_bytes + stats.output_size_in_bytes + stats.temp_size_in_bytes
    return max(used / PROBE_BODIES, 1)


def chunk_size_for_memory(
    n_bodies, dtype, summary_every, devices, memory_fraction=0.5, memory=None, bytes_per_body=None
):
    """The bodies per chunk of a sweep that fit in ``memory_fraction`` of the free memory.

    The host also keeps the whole result (``len(SUMMARY_FIELDS)`` numbers per body).

    Arguments:
        n_bodies: the sweep's bodies.
        dtype: its float dtype.
        summary_every: its summary spacing, in steps.
        devices: the devices a chunk is sharded over.
        memory_fraction: the share of the free memory a chunk may take.
        memory: overrides the measured ``(host bytes, per-device bytes or None)``.
        bytes_per_body: the device bytes per body (by default measured from the compiled
            torque-free loop; ``sweep`` measures its own with torques).

    Returns:
        The chunk size, at most ``n_bodies`` (an int).

    Raises:
        ValueError: when not even one body fits.

    >>> import jax, numpy as np
    >>> memory = dict(memory=(2**30, None), bytes_per_body=400)  # 1 GiB free on the host
    >>> chunk_size_for_memory(10_000, np.float64, 10, jax.devices()[:1], **memory)
    10000
    """
    host, per_device = memory if memory is not None else free_memory(devices)
    item = np.dtype(dtype).itemsize
    device_cost = (
        bytes_per_body
        if bytes_per_body is not None
        else device_bytes_per_body(np.dtype(dtype), summary_every)
    )
    host_left = host * memory_fraction - n_bodies * len(SUMMARY_FIELDS) * item
    per_host = HOST_VALUES_PER_BODY * item + (device_cost if per_device is None else 0)
    limit = host_left / per_host
    if per_device is not None:
        limit = min(limit, len(devices) * per_device * memory_fraction / device_cost)
    chunk = int(limit) // len(devices) * len(devices)
    if chunk < len(devices):
        raise ValueError(
            f"not enough memory for a sweep of {n_bodies} bodies: {memory_fraction:.0%} of the "
            f"free memory ({host / 2**30:.2f} GiB on the host) holds fewer than one chunk"
        )
    return min(chunk, -(-n_bodies // len(devices)) * len(devices))


def _auto_chunk(n_bodies, spec, devices, memory_fraction):
    free = spec.torque is None and spec.rotor_momentum is None
    cost = None if free else _probe_bytes(spec)
    return chunk_size_for_memory(
        n_bodies, spec.iy_ix.dtype, spec.summary_every, devices, memory_fraction, bytes_per_body=cost
    )


# --- initial conditions --------------------------------------------------------------
SEED_TRANSVERSE = (0.0246, 0.01)  # rad/s: the seed's (p0, q0)


def rate_ratio_grid(rate_ratio, transverse=SEED_TRANSVERSE, *, p0=None, q0=None):
    """Initial rates ``(wx, wy, rho sqrt(wx^2 + wy^2))`` for each ratio ``rho``: the sweep maps'
    second axis, ``rho = r0 / |(p0, q0)|`` (``SweepResult.rate_ratio``).

    Arguments:
        rate_ratio: the ratios ``rho``, ``(n,)``.
        transverse: ``(wx, wy)`` rad/s; by default the seed's, whose case is ``rho = 0``.
        p0, q0: deprecated (``q0`` names the initial quaternion elsewhere): give ``transverse``.

    Returns:
        ``(n, 3)``, rad/s.

    >>> rate_ratio_grid([0.0, 1.0], transverse=(3.0, 4.0)).tolist()
    [[3.0, 4.0, 0.0], [3.0, 4.0, 5.0]]
    """
    if p0 is not None or q0 is not None:
        warnings.warn(
            "rate_ratio_grid's p0 and q0 are deprecated (q0 is the initial quaternion elsewhere): "
            "give transverse=(wx, wy)",
            DeprecationWarning,
            stacklevel=2,
        )
        transverse = (transverse[0] if p0 is None else p0, transverse[1] if q0 is None else q0)
    if np.shape(transverse) != (2,):
        raise ValueError(f"transverse must be the two rates (wx, wy), got {transverse!r}")
    wx, wy = (float(x) for x in transverse)
    check_finite("transverse", np.array([wx, wy]))
    if not np.hypot(wx, wy) > 0:
        raise ValueError(f"the transverse rates must not both be zero, got {transverse!r}")
    rho = _grid("rate_ratio", rate_ratio)
    return np.stack([np.full_like(rho, wx), np.full_like(rho, wy), rho * np.hypot(wx, wy)], axis=-1)


def random_initial_conditions(n, *, seed, rate=(0.01, 0.03)):
    """Seeded random initial rates and attitudes for a sweep.

    Rate directions are uniform on the sphere, magnitudes uniform in ``rate``, attitudes
    uniform on SO(3) (normalised Gaussian 4-vectors, ``q4 >= 0``). The same ``seed`` gives the
    same numbers.

    Arguments:
        n: how many.
        seed: the generator's seed.
        rate: ``(low, high)`` rad/s, or one number.

    Returns:
        ``(omega0, q0)``, ``(n, 3)`` and ``(n, 4)`` numpy arrays.

    >>> omega0, q0 = random_initial_conditions(3, seed=1, rate=0.02)
    >>> np.allclose(np.linalg.norm(omega0, axis=1), 0.02), np.allclose(np.linalg.norm(q0, axis=1), 1)
    (True, True)
    """
    n = positive_int("n", n)
    low, high = np.broadcast_to(np.asarray(rate, float), (2,))
    if not (np.isfinite([low, high]).all() and 0 < low <= high):
        raise ValueError(f"rate must be positive and finite, (low, high) with low <= high; got {rate}")
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    omega0 = direction * rng.uniform(low, high, size=(n, 1))
    q0 = rng.normal(size=(n, 4))
    q0 /= np.linalg.norm(q0, axis=1, keepdims=True)
    return omega0, q0 * np.where(q0[:, 3:] < 0, -1, 1)
