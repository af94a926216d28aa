"""Sweeps: on-the-fly summaries against the exact solution, regimes against the analytic
separatrix, batch = loop, chunking and sharding change nothing, checkpoints resume."""

import contextlib
import json
import os
import pathlib
import re
import socket
import subprocess
import sys
import textwrap
import time

import jax.numpy as jnp
import multihost_worker
import numpy as np
import pytest
from scipy.integrate import simpson
from scipy.special import ellipk

import attjax as aj
from attjax.paper import polhode_period
from attjax.sweeps._sweep import device_bytes_per_body
from conftest import EPS32, SEED_IX, SEED_IZ, cpu_only

IZ = SEED_IZ / SEED_IX
IY = np.array([0.9, 0.95, 1.1])  # x major; the seed's case; y major with x intermediate
OMEGA0 = aj.rate_ratio_grid([0.0, 0.8])  # r0 = 0 (the seed's) and a minor-axis regime
HORIZON = 20_000.0


def dense_exact(iy, omega0, n=200_001):
    t = jnp.linspace(0.0, HORIZON, n)
    s0 = aj.QuaternionState(jnp.asarray(omega0), jnp.array([0.0, 0.0, 0.0, 1.0]))
    return np.asarray(t), np.asarray(aj.exact(s0, aj.Inertia(1.0, iy, IZ), t).omega)


def peak(x):
    """The largest value of a densely sampled smooth ``x``, refined by the parabola through
    the three samples around it (error O(spacing^3) instead of O(spacing^2))."""
    i = int(np.clip(np.argmax(x), 1, len(x) - 2))
    a, b, c = x[i - 1 : i + 2]
    den = a - 2 * b + c
    return b - (c - a) ** 2 / (8 * den) if den < 0 else b


@pytest.fixture(scope="module")
def exact_reference():
    """Per body, from the exact solution on a 0.1 s grid: the extremes of r and of the
    nutation angle, its Simpson mean, and the exact period 4K/|lambda| (2K for r = dn)."""
    out = {}
    for i, iy in enumerate(IY):
        for k, w in enumerate(OMEGA0):
            t, omega = dense_exact(iy, w)
            G = np.linalg.norm(np.array([1.0, iy, IZ]) * w)
            r = omega[:, 2]
            period = polhode_period(aj.Inertia(1.0, iy, IZ), w)
            out[i, k] = {
                "r_max": peak(r),
                "r_min": -peak(-r),
                "mean": simpson(np.arccos(IZ * r / G), x=t) / HORIZON,
                "period": period / 2 if (np.sign(r) == np.sign(w[2])).all() else period,
            }
            out[i, k]["r_scale"] = max(abs(out[i, k]["r_max"]), abs(out[i, k]["r_min"]))
            out[i, k]["theta"] = np.arccos(IZ * np.array([out[i, k]["r_max"], out[i, k]["r_min"]]) / G)
    return out


def summary_errors(dt, summary_every, reference):
    res = aj.sweep(IY, IZ, OMEGA0, dt=dt, n_steps=round(HORIZON / dt), summary_every=summary_every)
    errors = []
    for (i, k), ref in reference.items():
        errors.append(
            [
                abs(res.r_period[i, 0, k] / ref["period"] - 1),
                abs(res.r_amplitude[i, 0, k] - 0.5 * (ref["r_max"] - ref["r_min"])) / ref["r_scale"],
                max(
                    abs(res.nutation_min[i, 0, k] - ref["theta"][0]),
                    abs(res.nutation_max[i, 0, k] - ref["theta"][1]),
                ),
                abs(res.nutation_mean[i, 0, k] - ref["mean"]),
            ]
        )
    return res, np.max(errors, axis=0)


def test_summaries_converge_to_the_exact_solution_at_their_orders(exact_reference):
    # dt = 0.125 s keeps RK4's own error (1e-11) below the sampling error; the sample spacing
    # h = summary_every * dt is halved twice. Hermite extremes: value O(h^4), time O(h^3).
    errors = np.array([summary_errors(0.125, every, exact_reference)[1] for every in (80, 40, 20)])
    order = np.log2(errors[0] / errors[-1]) / 2  # observed order over the two halvings
    period, amplitude, extremes, mean = order
    # Measured orders 2.8, 3.7, 4.3 and 4.0. The worst peak's phase against the samples
    # changes with h, so one halving of a fourth-order error gains between 8x and 21x.
    assert period > 2.7  # third order: the extremum's time
    assert amplitude > 3.5 and extremes > 3.5  # fourth order: the extremum's value
    assert mean > 3.7  # trapezoid with the Hermite end correction: fourth order
    # The default sampling (10 steps of dt = 1 s: 1/60 of the shortest r period here).
    res, (period, amplitude, extremes, mean) = summary_errors(1.0, 10, exact_reference)
    assert period < 1e-6 and amplitude < 3e-7 and extremes < 1e-7 and mean < 3e-9
    assert np.all(res.r_maxima >= 2)


def test_regimes_flips_and_periods_of_known_cases():
    res = aj.sweep(IY, IZ, OMEGA0, dt=1.0, n_steps=20_000)
    # r0 = 0: rotation about the major axis; x is the major axis for Iy/Ix < 1 (no flip)
    # and the intermediate one for Iy/Ix = 1.1, where the body flips (Dzhanibekov).
    assert res.regime[:, 0, 0].tolist() == [1, 1, 1]
    assert res.spin_axis[:, 0, 0].tolist() == [0, 0, 1]
    assert res.flips[:, 0, 0].tolist() == [False, False, True]
    # r0 = 0.8 |(p0, q0)|: rotation about the minor axis z, where x (closest to G) turns over.
    assert res.regime[:, 0, 1].tolist() == [-1, -1, -1] and (res.spin_axis[:, 0, 1] == 2).all()
    assert np.array_equal(res.regime, np.sign(res.separatrix_margin))
    # The seed's case, circulating about x (the major axis): with J1 < J2 < J3 = (Iz, Iy, Ix), r
    # carries cn, so its period is 4 K(k^2) / lambda (639.14 s); nutation about 90 deg.
    (J1, J2, J3), (p, q, r) = (IZ, IY[1], 1.0), OMEGA0[0]
    G2, twoE = p**2 + (J2 * q) ** 2 + (J1 * r) ** 2, p**2 + J2 * q**2 + J1 * r**2
    k2 = (J2 - J1) * (twoE * J3 - G2) / ((J3 - J2) * (G2 - twoE * J1))
    lam = np.sqrt((J3 - J2) * (G2 - twoE * J1) / (J1 * J2 * J3))
    assert abs(res.r_period[1, 0, 0] - 4 * ellipk(k2) / lam) < 1e-3
    assert abs(res.nutation_mean[1, 0, 0] - np.pi / 2) < 1e-3
    assert np.all(res.energy_drift < 1e-8) and np.all(res.momentum_drift < 1e-7)


def test_to_xarray_labels_every_summary_and_round_trips_through_netcdf(tmp_path):
    """The dataset holds the result's own numbers on labelled axes, with each summary's unit,
    selects by ratio, and is written to netCDF (h5netcdf) and read back unchanged."""
    import xarray as xr

    res = aj.sweep(IY, IZ, OMEGA0, dt=1.0, n_steps=200)
    ds = res.to_xarray()
    sizes = {"iy_ix": len(IY), "iz_ix": 1, "initial_condition": len(OMEGA0), "axis": 3, "component": 4}
    assert set(ds.data_vars) == set(aj.SUMMARY_FIELDS) and ds.sizes == sizes
    for name, (unit, description) in aj.SUMMARY_FIELDS.items():
        np.testing.assert_array_equal(ds[name].values, getattr(res, name))
        assert ds[name].dims == ("iy_ix", "iz_ix", "initial_condition")
        assert ds[name].attrs == {"units": unit, "description": description}
    np.testing.assert_array_equal(ds.iy_ix, IY)
    np.testing.assert_array_equal(ds.omega0, res.omega0)
    np.testing.assert_array_equal(ds.q0.sel(component="q4"), res.q0[:, 3])
    np.testing.assert_array_equal(ds.rate_ratio, res.rate_ratio)
    picked = ds.nutation_max.sel(iy_ix=IY[1], iz_ix=IZ)
    np.testing.assert_array_equal(picked, res.nutation_max[1, 0])
    assert ds.attrs["dt"] == 1.0 and ds.attrs["n_steps"] == 200 and ds.attrs["horizon"] == 200.0
    ds.to_netcdf(tmp_path / "sweep.nc", engine="h5netcdf")
    with xr.open_dataset(tmp_path / "sweep.nc", engine="h5netcdf") as back:
        xr.testing.assert_identical(back.load(), ds)


def test_degenerate_bodies():
    iy = [1.0, 0.95]
    omega0 = [[0.0246, 0.01, 0.02], [0.02, 0.0, 0.0], [0.0, 0.02, 0.0]]
    res = aj.sweep(iy, IZ, omega0, dt=1.0, n_steps=5000)
    # Ix = Iy: r is constant, so no period and no nutation range; z keeps its sign (minor axis).
    assert res.r_amplitude[0, 0, 0] == 0 and np.isnan(res.r_period[0, 0, 0]) and res.r_maxima[0, 0, 0] == 0
    assert res.nutation_min[0, 0, 0] == res.nutation_max[0, 0, 0] and res.regime[0, 0, 0] == -1
    # Pure spin about the major axis x: steady, a regime of its own axis, nothing turns over.
    assert res.spin_axis[1, 0, 1] == 0 and res.regime[1, 0, 1] == 1 and not res.flips[1, 0, 1]
    assert res.r_amplitude[1, 0, 1] == 0 and res.nutation_min[1, 0, 1] == np.pi / 2
    assert abs(res.nutation_mean[1, 0, 1] - np.pi / 2) < 500 * np.finfo(float).eps  # 500 samples summed
    # Pure spin about the intermediate axis y (an unstable equilibrium, on the separatrix).
    assert res.separatrix_margin[1, 0, 2] == 0 and res.regime[1, 0, 2] == 0
    # Ix = Iy with r0 = 0: uniform rotation about a transverse axis; no regime can be observed.
    res = aj.sweep(1.0, IZ, [0.0246, 0.01, 0.0], dt=1.0, n_steps=100)
    assert res.spin_axis.item() == -1 and res.regime.item() == 0


def test_batch_equals_single_runs_and_recorded_trajectories():
    omega0, q0 = aj.random_initial_conditions(3, seed=5)
    kwargs = dict(dt=1.0, n_steps=3000, summary_every=10)
    res = aj.sweep(IY[:2], [IZ, 0.3], omega0, q0, record=[(1, 1, 2)], record_every=10, **kwargs)
    assert res.shape == (2, 2, 3)
    for i, j, k in np.ndindex(*res.shape):
        one = aj.sweep(IY[i], res.iz_ix[j], omega0[k], q0[k], **kwargs)
        for name in aj.SUMMARY_FIELDS:
            assert np.array_equal(one.summaries[name][0, 0, 0], res.summaries[name][i, j, k]), name
    # The recorded trajectory is the same RK4 run (through propagate, compiled apart): its
    # final state gives the same drifts to rounding (n_steps eps), and r at the samples
    # stays inside the (interpolated) extremes.
    rounding = kwargs["n_steps"] * np.finfo(float).eps
    t, traj = res.trajectories[1, 1, 2]
    assert t.shape == (301,) and traj.omega.shape == (301, 3)
    inertia = aj.Inertia(1.0, IY[1], 0.3)
    energy = np.asarray(aj.kinetic_energy(traj, inertia))
    assert abs(abs(energy[-1] / energy[0] - 1) - res.energy_drift[1, 1, 2]) < rounding
    r = traj.omega[:, 2]
    assert res.r_amplitude[1, 1, 2] >= 0.5 * (r.max() - r.min())
    G = np.asarray(aj.angular_momentum_inertial(traj, inertia))
    assert abs(np.linalg.norm(G[-1] - G[0]) / np.linalg.norm(G[0]) - res.momentum_drift[1, 1, 2]) < rounding


def test_float32_is_kept_with_its_own_accuracy():
    n_steps = 5000
    a = aj.sweep(IY, IZ, OMEGA0, dt=1.0, n_steps=n_steps)
    b = aj.sweep(IY.astype(np.float32), np.float32(IZ), OMEGA0.astype(np.float32), dt=1.0, n_steps=n_steps)
    assert b.nutation_mean.dtype == np.float32 and b.r_period.dtype == np.float32
    bound = n_steps * EPS32  # rounding of n_steps float32 steps, relative
    for name in ("r_period", "r_amplitude", "nutation_min", "nutation_max", "nutation_mean"):
        x, y = a.summaries[name], b.summaries[name].astype(float)
        assert np.nanmax(np.abs(y / x - 1)) < bound, name
    assert np.array_equal(a.regime, b.regime) and np.array_equal(a.flips, b.flips)
    assert np.all(b.energy_drift < np.sqrt(n_steps) * EPS32 * 10)


@cpu_only
def test_chunks_change_nothing_and_their_size_follows_memory():
    omega0 = aj.rate_ratio_grid(np.linspace(0, 1, 5))
    kwargs = dict(dt=1.0, n_steps=500)
    whole = aj.sweep(IY, IZ, omega0, **kwargs)
    chunked = aj.sweep(IY, IZ, omega0, chunk_size=4, **kwargs)  # 15 bodies: 4 chunks, last one padded
    for name in aj.SUMMARY_FIELDS:
        assert np.array_equal(whole.summaries[name], chunked.summaries[name], equal_nan=True)
    gib = 2**30
    devices = [None]  # one device; memory given explicitly
    per_body = device_bytes_per_body(np.dtype(np.float64), 10)
    assert 100 < per_body < 4000  # measured from the compiled program: about 350 B
    assert aj.chunk_size_for_memory(10**6, np.float64, 10, devices, memory=(24 * gib, None)) == 10**6
    small = aj.chunk_size_for_memory(10**6, np.float64, 10, devices, memory=(gib, None))
    assert 1000 < small < 10**6
    assert small * per_body < 0.5 * gib
    # a GPU-like device with 64 MiB free: its memory binds, not the host's
    gpu = aj.chunk_size_for_memory(10**6, np.float64, 10, [None, None], memory=(24 * gib, 64 * 2**20))
    assert gpu % 2 == 0 and gpu * per_body <= 2 * 0.5 * 64 * 2**20
    with pytest.raises(ValueError, match="not enough memory"):
        aj.chunk_size_for_memory(10**6, np.float64, 10, devices, memory=(10 * 2**20, None))


def test_sweeps_of_counts_within_a_bucket_share_one_program():
    """A sweep of one chunk is padded to a bucket of bodies: 9 and 10 bodies (both 10)
    run one compiled program, and each body's summaries are the same bit for bit."""
    from attjax.solvers._integrate import LOOP

    iy = np.linspace(0.8, 0.99, 10)
    kwargs = dict(dt=1.0, n_steps=300)
    before = LOOP._tuned._cache_size()
    nine, ten = (aj.sweep(iy[:n], IZ, OMEGA0[0], **kwargs) for n in (9, 10))
    assert LOOP._tuned._cache_size() == before + 1
    for name in aj.SUMMARY_FIELDS:
        assert np.array_equal(nine.summaries[name], ten.summaries[name][:9], equal_nan=True), name


SHARDED = textwrap.dedent(
    """
    import sys, jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np, attjax as aj
    devices, paths = int(sys.argv[1]), sys.argv[2:]
    assert len(jax.devices()) == devices, jax.devices()
    chunks = dict(chunk_size=5) if devices > 1 else {}  # one device: the whole grid at once
    res = aj.sweep(np.linspace(0.8, 1.2, 7), 0.26, aj.rate_ratio_grid([0.0, 0.3, 0.9]),
                   dt=1.0, n_steps=1003, **chunks)
    res.save(paths[0])
    orbit = aj.CircularOrbit(np.linspace(7e6, 8e6, 7)[:, None, None])  # batched: sharded with the bodies
    res = aj.sweep(np.linspace(0.8, 1.2, 7), 0.26, aj.rate_ratio_grid([0.0, 0.3, 0.9]), dt=1.0, n_steps=503,
                   chunk_size=5, torque=aj.GravityGradient(orbit), rotor_momentum=[0.0, 0.0, 1e-3])
    res.save(paths[1])
    """
)


def xla_defaults_env(devices=None):
    """The environment of a subprocess on the CPU that compiles as XLA does by default (without
    the suite's faster-compiling emitters, see the root conftest), with ``devices`` host devices
    (jax's default if ``None``). Bit-for-bit identity across devices and processes is a property
    of the programs XLA compiles by default: with the elemental emitters, 2 devices and 1 differ
    in the last bits of momentum_drift (measured)."""
    flags = f"--xla_force_host_platform_device_count={devices}" if devices else ""
    return os.environ | {"XLA_FLAGS": flags, "JAX_PLATFORMS": "cpu"}


def test_two_devices_give_identical_results(tmp_path):
    """A sweep sharded over two devices, in chunks, equals one device's, bit for bit."""
    runs = {}
    for devices in (2, 1):
        runs[devices] = [str(tmp_path / f"{devices}_{name}.npz") for name in ("free", "torqued")]
        subprocess.run([sys.executable, "-c", SHARDED, str(devices), *runs[devices]],
                       env=xla_defaults_env(devices), check=True)  # fmt: skip
    for two, one in zip(runs[2], runs[1], strict=True):
        two, one = aj.SweepResult.load(two), aj.SweepResult.load(one)
        for name in aj.SUMMARY_FIELDS:
            assert np.array_equal(one.summaries[name], two.summaries[name], equal_nan=True), name


@contextlib.contextmanager
def _reserved_port():
    """A free localhost port, held (bound with SO_REUSEPORT, not listening) while the block runs:
    the coordinator, whose gRPC server binds with SO_REUSEPORT too, can bind it, and no other
    program can take it between the choice and that bind."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        s.bind(("localhost", 0))
        yield s.getsockname()[1]


def _two_processes(directory, port, *exit_after):
    """Start ``multihost_worker`` as processes 0 and 1 of one ``jax.distributed`` run."""
    port = str(port)
    env = xla_defaults_env()
    command = [sys.executable, str(pathlib.Path(__file__).with_name("multihost_worker.py"))]
    return [
        subprocess.Popen([*command, str(i), port, str(directory), *map(str, exit_after)], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for i in (0, 1)
    ]  # fmt: skip


def test_two_processes_sweep_as_one_and_resume_after_one_is_killed(tmp_path):
    """Two processes on localhost, one CPU device each, joined by jax.distributed with gloo's CPU
    collectives, run one sharded sweep into one checkpoint. Process 1 dies after the first of
    three chunks (its peer's next collective then fails, and the job is killed); a rerun of
    both loads that chunk, computes the other two, and every summary equals one process's."""
    chunks = tmp_path / "checkpoint" / "chunks"
    with _reserved_port() as port:
        first = _two_processes(tmp_path, port, 4)
        assert first[1].wait(timeout=240) == 3, first[1].communicate()[0]
        deadline = time.monotonic() + 30
        while not (chunks / "00000.npz").exists() and time.monotonic() < deadline:
            time.sleep(0.1)  # process 0 writes the chunk that both computed (atomically), then fails
        first[0].kill()  # at its next collective, and may hang in the runtime's shutdown
        first[0].communicate()
    assert sorted(p.name for p in chunks.iterdir()) == ["00000.npz"]
    with _reserved_port() as port:
        again = _two_processes(tmp_path, port)
        for process in again:
            output = process.communicate(timeout=240)[0]
            assert process.returncode == 0, output
    report = json.loads((tmp_path / "progress_0.json").read_text())
    assert report == {"devices": 2, "reported": [4, 8, 10]}  # resumed: the first chunk's 4 bodies loaded
    two = np.load(tmp_path / "summaries.npz")
    one, env = tmp_path / "one.npz", xla_defaults_env()  # the same sweep in one process, compiled alike
    subprocess.run([sys.executable, multihost_worker.__file__, "one", one], env=env, check=True)
    one = np.load(one)
    for name in aj.SUMMARY_FIELDS:
        assert np.array_equal(one[name], two[name], equal_nan=True), name


def test_rate_ratio_grid_keeps_its_old_keywords_for_a_release():
    """p0 and q0 (q0 is also the initial quaternion's name) give way to transverse=(wx, wy)."""
    new = aj.rate_ratio_grid([0.0, 0.5], (0.004, 0.002))
    np.testing.assert_allclose(new[1], [0.004, 0.002, 0.5 * np.hypot(0.004, 0.002)], rtol=1e-15)
    with pytest.warns(DeprecationWarning, match="rate_ratio_grid's p0 and q0 are deprecated"):
        old = aj.rate_ratio_grid([0.0, 0.5], p0=0.004, q0=0.002)
    np.testing.assert_array_equal(old, new)
    with pytest.raises(ValueError, match=r"transverse must be the two rates \(wx, wy\), got 0.004"):
        aj.rate_ratio_grid([0.0], 0.004)
    with pytest.raises(ValueError, match=r"the transverse rates must not both be zero"):
        aj.rate_ratio_grid([0.0], (0.0, 0.0))


def test_progress_true_draws_a_bar_from_the_resumed_count(tmp_path, capsys):
    """progress=True draws tqdm's bar (text here, a widget in notebooks with ipywidgets); a
    resumed run's bar starts at the bodies already done."""
    kwargs = dict(dt=1.0, n_steps=400, chunk_size=2, checkpoint=tmp_path)
    aj.sweep(IY, IZ, OMEGA0, **kwargs)
    (tmp_path / "chunks" / "00002.npz").unlink()
    aj.sweep(IY, IZ, OMEGA0, progress=True, **kwargs)
    bar = capsys.readouterr().err
    assert re.search(r"\b4/6 \[", bar) and "6/6 [" in bar and "bodies/s" in bar, bar
    with pytest.raises(TypeError, match=r"progress must be a function progress\(done, total\), True or None"):
        aj.sweep(IY, IZ, OMEGA0, dt=1.0, n_steps=400, progress="yes")


def test_checkpoint_resumes_and_refuses_other_parameters(tmp_path):
    args = (IY, IZ, OMEGA0)
    kwargs = dict(dt=1.0, n_steps=400, chunk_size=2)
    calls = []
    first = aj.sweep(*args, checkpoint=tmp_path, progress=lambda d, n: calls.append((d, n)), **kwargs)
    assert calls[0] == (0, 6) and calls[-1] == (6, 6) and len(calls) == 4
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["format"] == "attjax.sweep" and manifest["chunk_size"] == 2
    # Lose a chunk, corrupt another, leave a stale temp file: the rerun recomputes just those.
    (tmp_path / "chunks" / "00001.npz").unlink()
    (tmp_path / "chunks" / "00002.npz").write_bytes(b"truncated")
    (tmp_path / "chunks" / ".00001.npz.tmp-12345").write_bytes(b"partial")
    calls.clear()
    again = aj.sweep(
        *args,
        checkpoint=tmp_path,
        progress=lambda d, n: calls.append((d, n)),
        chunk_size=None,
        dt=1.0,
        n_steps=400,
    )
    assert calls == [(2, 6), (4, 6), (6, 6)]
    assert not list((tmp_path / "chunks").glob(".*"))
    for name in aj.SUMMARY_FIELDS:
        assert np.array_equal(first.summaries[name], again.summaries[name], equal_nan=True)
    loaded = aj.SweepResult.load(tmp_path)
    assert np.array_equal(loaded.r_period, first.r_period, equal_nan=True) and loaded.dt == 1.0
    with pytest.raises(ValueError, match=r"different parameters.*\n  dt: 1.0 \(saved\) vs 0.5 \(now\)"):
        aj.sweep(*args, checkpoint=tmp_path, dt=0.5, n_steps=400)
    with pytest.raises(ValueError, match="iy_ix: different values"):
        aj.sweep(IY + 0.01, IZ, OMEGA0, checkpoint=tmp_path, dt=1.0, n_steps=400)
    with pytest.raises(ValueError, match="chunk_size=2"):
        aj.sweep(*args, checkpoint=tmp_path, dt=1.0, n_steps=400, chunk_size=3)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(iy_ix=[]), "iy_ix is empty"),
        (dict(iy_ix=[0.9, 1.5]), r"iy_ix\[1\] = 1.5 .* not a physical body"),
        (dict(iy_ix=[0.9, -1.0]), r"iy_ix must be positive, got -1.0 at iy_ix\[1\]"),
        (dict(iz_ix=[[0.26]]), "iz_ix must be a number or a 1-D grid"),
        (dict(omega0=[[0.01, np.nan, 0.0]]), "omega0 must be finite"),
        (dict(omega0=[[0.01, 0.0, 0.0], [0.0, 0.0, 0.0]]), r"omega0 must be nonzero .* at index \(1,\)"),
        (dict(omega0=np.zeros((0, 3))), "omega0 is empty"),
        (dict(omega0=[0.01, 0.02]), r"omega0 must have shape \(3,\) or \(n, 3\)"),
        (dict(q0=[0.0, 0.0, 0.0, 2.0]), "q0 must be a unit quaternion"),
        (dict(dt=0.0), "dt must be positive"),
        (dict(dt=np.inf), "dt must be finite"),
        (dict(n_steps=0), "n_steps must be at least 1"),
        (dict(summary_every=200), "summary_every must not exceed n_steps"),
        (dict(record=[(0, 0, 5)]), r"record index \(0, 0, 5\)"),
        (dict(chunk_size=0), "chunk_size must be at least 1"),
        (dict(memory_fraction=1.5), r"memory_fraction must be in \(0, 1\]"),
    ],
)
def test_bad_parameters_are_refused_before_any_work(tmp_path, change, message):
    kwargs = (
        dict(
            iy_ix=[0.9],
            iz_ix=IZ,
            omega0=[[0.0246, 0.01, 0.0]],
            dt=1.0,
            n_steps=100,
            checkpoint=tmp_path / "out",
        )
        | change
    )
    with pytest.raises(ValueError, match=message):
        aj.sweep(**kwargs)
    assert not (tmp_path / "out").exists()


# --- torques and rotors ----------------------------------------------------------------
GG = aj.GravityGradient(aj.CircularOrbit(7.0e6))
TORQUED = dict(iy_ix=[0.9, 1.1], iz_ix=IZ, omega0=aj.rate_ratio_grid([0.0, 0.5], (0.004, 0.002)))


def refined_extremes(t, x):
    """Max and min of a densely sampled smooth ``x``, each refined by its parabola."""
    return peak(x), -peak(-x)


def test_torqued_summaries_follow_the_actual_momentum():
    """Under gravity gradient |G| changes, so the nutation comes from the actual momentum:
    against a dense (every step) run of the same bodies, with parabola-refined extremes."""
    res = aj.sweep(**TORQUED, dt=1.0, n_steps=3000, torque=GG, record=[(0, 0, 0), (1, 0, 1)], record_every=1)
    for (i, j, k), (t, traj) in res.trajectories.items():
        inertia = aj.Inertia(1.0, res.iy_ix[i], res.iz_ix[j])
        M = np.asarray(aj.angular_momentum_body(traj, inertia))
        theta = np.arccos(M[:, 2] / np.linalg.norm(M, axis=-1))
        hi, lo = refined_extremes(t, theta)
        # Hermite extremes at h = 10 s against parabolas through 1 s samples: both O(1e-8)
        assert abs(res.nutation_max[i, j, k] - hi) < 1e-7 and abs(res.nutation_min[i, j, k] - lo) < 1e-7
        assert abs(res.nutation_mean[i, j, k] - simpson(theta, x=t) / t[-1]) < 1e-8
        # |G| itself is not conserved here (the torque-free test conserves it to 1e-9)
        G = np.linalg.norm(M, axis=-1)
        assert np.ptp(G) / G[0] > 1e-4
        # the final state is that of the same RK4 run: the drifts follow from it
        energy = np.asarray(aj.kinetic_energy(traj, inertia))
        assert abs(abs(energy[-1] / energy[0] - 1) - res.energy_drift[i, j, k]) < 3000 * np.finfo(float).eps


def test_general_nutation_form_equals_the_conserved_one_without_torque():
    """A zero rotor momentum takes the general (actual-momentum) form; torque-free it must
    give what the conserved-|G| form gives, to the Hermite rule's error."""
    kwargs = dict(dt=1.0, n_steps=3000)
    rigid = aj.sweep(**TORQUED, **kwargs)
    general = aj.sweep(**TORQUED, rotor_momentum=np.zeros(3), **kwargs)
    for name in ("nutation_min", "nutation_max", "nutation_mean"):
        np.testing.assert_allclose(general.summaries[name], rigid.summaries[name], rtol=0, atol=1e-7)
    # the same RK4 run: the zero rotor terms change the compiled program, not the values
    # beyond rounding (n_steps eps)
    rounding = 3000 * np.finfo(float).eps
    for name in ("r_amplitude", "r_period"):
        np.testing.assert_allclose(general.summaries[name], rigid.summaries[name], rtol=rounding)
    for name in ("energy_drift", "momentum_drift"):  # themselves rounding-sized: absolute
        np.testing.assert_allclose(general.summaries[name], rigid.summaries[name], rtol=0, atol=rounding)
    for name in ("r_maxima", "regime", "flips", "spin_axis"):
        np.testing.assert_array_equal(general.summaries[name], rigid.summaries[name])
    assert np.isnan(general.separatrix_margin).all()


def test_torques_batched_over_the_grid_equal_single_sweeps(tmp_path):
    radii = np.array([7.0e6, 9.0e6])[:, None, None]  # one orbit per Iy/Ix
    kwargs = dict(dt=1.0, n_steps=1000)
    both = aj.sweep(
        **TORQUED, torque=aj.GravityGradient(aj.CircularOrbit(radii)), checkpoint=tmp_path, **kwargs
    )
    for i, radius in enumerate(radii.ravel()):
        one = aj.sweep(
            TORQUED["iy_ix"][i],
            IZ,
            TORQUED["omega0"],
            torque=aj.GravityGradient(aj.CircularOrbit(radius)),
            **kwargs,
        )
        # a batched orbit compiles its sines per body, a single one once: rounding apart
        rounding = 1000 * np.finfo(float).eps
        for name in aj.SUMMARY_FIELDS:
            np.testing.assert_allclose(
                one.summaries[name][0],
                both.summaries[name][i],
                rtol=rounding,
                atol=rounding if name.endswith("drift") else 0,
                err_msg=name,
            )
    # the checkpoint pins the torque: another orbit is refused
    with pytest.raises(ValueError, match="different parameters.*\n  torque: "):
        aj.sweep(**TORQUED, torque=aj.GravityGradient(aj.CircularOrbit(8.0e6)), checkpoint=tmp_path, **kwargs)
    with pytest.raises(ValueError, match=r"batch shapes do not broadcast"):
        aj.sweep(**TORQUED, torque=aj.GravityGradient(aj.CircularOrbit(np.ones(3) * 7e6)), **kwargs)


def test_checkpoint_with_a_function_torque_resumes_in_a_new_process(tmp_path):
    """The manifest names a function torque by its qualified name, not its address."""
    script = textwrap.dedent(
        """
        import sys, jax
        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp, attjax as aj

        def drag(t, state, args):
            return -1e-4 * state.omega

        res = aj.sweep([0.9, 1.1], 0.26, [[0.0246, 0.01, 0.0]], dt=1.0, n_steps=200, chunk_size=1,
                       torque=drag, checkpoint=sys.argv[1])
        print(float(res.r_amplitude[1, 0, 0]))
        """
    )

    def run():
        done = subprocess.run(
            [sys.executable, "-c", script, str(tmp_path)], check=True, capture_output=True, text=True
        )
        return done.stdout

    first = run()
    (tmp_path / "chunks" / "00001.npz").unlink()
    assert run() == first  # resumed (a refused manifest would raise)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["parameters"]["torque"]["terms"] == ["__main__.drag"]
