"""The reproduction script writes the seed's figures and prints its checks with numbers."""

import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent.parent / "scripts"))

import reproduce_paper  # noqa: E402


def test_reproduce_paper_writes_figures_and_checks(tmp_path, capsys):
    reproduce_paper.main(["--out", str(tmp_path), "--horizon", "1500"])
    out = capsys.readouterr().out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == [
        "fig1_quaternion_axisymmetric.png",
        "fig2_rates_axisymmetric.png",
        "fig3_quaternion_asymmetric.png",
        "fig4_rates_asymmetric.png",
        "fig5_precession.png",
        "fig6_andoyer_axisymmetric.png",
        "fig7_andoyer_asymmetric.png",
    ]
    assert all((tmp_path / p).stat().st_size > 10_000 for p in pngs)
    value = lambda pattern: float(re.search(pattern, out).group(1))  # noqa: E731
    assert value(r"max \|q3 - q3\(0\)\| = (\S+)") < 1e-14  # the seed reports 1e-15
    assert value(r"max \| \|q\| - 1 \| = ([^,\s]+)") < 1e-9
    assert value(r"max \|dq\| = ([^,\s]+)") < 1e-7  # RK4 at dt = 1 s: 1e-8 measured
    measured, exact = (
        float(x) for x in re.search(r"period = (\S+) s \(exact 4K/\|lambda\| = (\S+) s\)", out).groups()
    )
    assert abs(measured - exact) < 1e-3 * exact
    measured, expected = (
        float(x) for x in re.search(r"\(p, q\):\s+(\S+) s \(seed eq. 4: 2 pi / k = (\S+) s\)", out).groups()
    )
    assert abs(measured - expected) < 1e-6 * expected
    # Andoyer: G, H, h (and L when axisymmetric) constant to rounding; l librates, g drifts.
    spreads = [float(x) for x in re.findall(r"spread of \w = (\S+?)[,\n]", out)]
    assert len(spreads) == 7 and max(spreads) < 1e-15
    secular = dict(re.findall(r"(\w) = linear \+ periodic:\s+secular rate = (\S+) rad/s", out))
    assert abs(float(secular["l"])) < 1e-6 and float(secular["g"]) > 1e-2


import signal  # noqa: E402
import subprocess  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import sweep as sweep_script  # noqa: E402

SWEEP = Path(__file__).parent.parent / "scripts" / "sweep.py"
# 64 bodies in 8 chunks.
SWEEP_ARGS = ["--iy-ix", "0.745:1.255:8", "--rate-ratio", "0:1:8", "--horizon", "100000", "--chunk-size", "8"]


# The sweep script, killed by SIGKILL (as by `kill -9`) right after it has written chunk KILLED_AFTER:
# a deterministic kill point, whatever the machine's speed or the compile cache.
KILLED_AFTER = 2
KILL_AFTER_CHUNK = """
import os, runpy, signal, sys
from attjax.base._checkpoint import Checkpoint
save, last = Checkpoint.save, int(sys.argv[1])
def save_then_die(self, index, values):
    save(self, index, values)
    if index == last:
        os.kill(os.getpid(), signal.SIGKILL)
Checkpoint.save = save_then_die
sys.argv = sys.argv[2:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def test_sweep_script_resumes_after_kill_9(tmp_path):
    out = tmp_path / "killed"
    command = [sys.executable, str(SWEEP), "--out", str(out), "--no-plots", *SWEEP_ARGS]
    killed = [sys.executable, "-c", KILL_AFTER_CHUNK, str(KILLED_AFTER), *command[1:]]
    job = subprocess.run(killed, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=300)
    assert job.returncode == -signal.SIGKILL
    finished = sorted(p.name for p in (out / "chunks").glob("*.npz"))
    assert finished == [f"{c:05d}.npz" for c in range(KILLED_AFTER + 1)] and not (out / "sweep.npz").exists()
    resumed = subprocess.run(command, capture_output=True, text=True, check=True)
    assert resumed.stdout.startswith("resumed 64 bodies")
    # tqdm's bar: it starts at the finished chunks' bodies, and its rate counts this run's alone
    start = re.search(r"\b(\d+)/64 \[", resumed.stderr)
    assert start and int(start.group(1)) == 8 * len(finished) and "64/64 [" in resumed.stderr, resumed.stderr
    # The same sweep, uninterrupted, with its figures.
    reference = sweep_script.main(["--out", str(tmp_path / "whole"), "--quiet", *SWEEP_ARGS])
    assert sorted(p.name for p in (tmp_path / "whole").glob("*.png")) == [
        "nutation_amplitude.png", "r_period.png", "regime.png",
    ]  # fmt: skip
    with np.load(out / "sweep.npz") as a, np.load(tmp_path / "whole" / "sweep.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for name in a.files:
            assert np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f"), name
    assert np.array_equal(reference.regime, np.sign(reference.separatrix_margin))


def test_sweep_script_keeps_p0_and_q0_for_a_release(tmp_path, capsys):
    short = ["--quiet", "--no-plots", "--horizon", "100", "--rate-ratio", "0,1"]
    new = sweep_script.main(["--out", str(tmp_path / "new"), "--transverse", "0.03", "0.002", *short])
    old = sweep_script.main(["--out", str(tmp_path / "old"), "--p0", "0.03", "--q0", "0.002", *short])
    assert "--p0 is deprecated" in capsys.readouterr().err
    np.testing.assert_array_equal(old.omega0, new.omega0)
    assert new.omega0[0].tolist() == [0.03, 0.002, 0.0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--dt", "0.5"], "different parameters"),
        (["--iy-ix", "0.5:1.2:5"], "not a physical body"),
        (["--dt", "-1"], "--dt must be positive"),
        (["--horizon", "10.5"], "multiple of --dt"),
        (["--rate-ratio", ""], "expected START:STOP:NUM"),
        (["--iy-ix", "1:2:0"], "expected START:STOP:NUM"),
    ],
)
def test_sweep_script_refuses_bad_parameters(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    if message == "different parameters":
        sweep_script.main(["--out", str(out), "--quiet", "--no-plots", "--horizon", "100"])
    with pytest.raises(SystemExit) as exit_info:
        sweep_script.main(["--out", str(out), "--quiet", "--no-plots", "--horizon", "100", *args])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert out.exists() == (message == "different parameters")  # nothing written before the check


import fit_inertia as fit_script  # noqa: E402


def write_csv(path, header, rows):
    path.write_text(
        ",".join(header) + "\n" + "".join(",".join(repr(float(x)) for x in row) + "\n" for row in rows)
    )
    return path


@pytest.fixture(scope="module")
def spin_history():
    import jax.numpy as jnp

    import attjax as aj

    t = np.arange(600.0)
    s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.1, 0.2, 0.3, np.sqrt(0.86)]))
    exact = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t)
    noise = np.random.default_rng(7).normal(scale=1e-5, size=(600, 3))
    return t, np.asarray(exact.omega) + noise, np.asarray(exact.q)


def test_fit_inertia_script_reports_and_plots(tmp_path, capsys, spin_history):
    t, omega, q = spin_history
    data = write_csv(tmp_path / "spin.csv", ["t", "p", "q", "r"], np.column_stack([t, omega]))
    fit = fit_script.main([str(data)])
    out = capsys.readouterr().out
    assert "600 samples over 599 s" in out and "converged" in out
    ratio = dict(re.findall(r"(Iy/Ix|Iz/Ix)\s+= (\S+) \+-", out))
    assert abs(float(ratio["Iy/Ix"]) - 0.95) < 4 * fit.ratio_errors[0]
    assert abs(float(ratio["Iz/Ix"]) - 0.26) < 4 * fit.ratio_errors[1]
    assert (tmp_path / "spin_fit.png").stat().st_size > 10_000
    # with attitudes: q0 is fitted too (columns in any order), here at uneven times with a gap
    keep = np.r_[0:150, 190:400, 401:600:3]
    rows = np.column_stack([q, t, omega])[keep]
    data = write_csv(tmp_path / "att.csv", ["q1", "q2", "q3", "q4", "t", "p", "q", "r"], rows)
    fit = fit_script.main([str(data), "--plot", str(tmp_path / "att.png")])
    out = capsys.readouterr().out
    assert fit.q0 is not None and "attitude quaternion at t0 = " in out and (tmp_path / "att.png").exists()
    assert f"{len(keep)} samples over 599 s" in out and "converged" in out
    assert np.all(np.abs(fit.ratios - (0.95, 0.26)) < 4 * fit.ratio_errors), (fit.ratios, fit.ratio_errors)


def test_fit_inertia_script_fits_a_tensor_with_wheels_and_torques_at_uneven_times(tmp_path, capsys):
    """Columns h1..h3 and tau1..tau3 (any order), uneven times, --disturbance, --huber and
    --scale-factors: the tensor fit with an unknown constant torque and the gyro's scale
    factors, robust to a spike, its report and both figures."""
    import jax.numpy as jnp

    import attjax as aj

    rng = np.random.default_rng(11)
    t = np.cumsum(np.r_[0.0, rng.choice([1.0, 1.3, 1.7, 3.0], 300)])
    J = np.array([[0.030, 0.002, -0.001], [0.002, 0.025, 0.0015], [-0.001, 0.0015, 0.012]])
    h = np.stack([0 * t, 2e-5 * np.sin(0.01 * t), 1e-4 + 0 * t], -1)
    tau = np.stack([1e-6 * np.cos(0.02 * t), 0 * t, -5e-7 + 0 * t], -1)
    disturbance = np.array([2e-7, -1e-7, 0.0])
    s0 = aj.QuaternionState(jnp.array([0.02, -0.03, 0.04]), jnp.array([0.0, 0, 0, 1]))
    truth = aj.propagate(s0, aj.InertiaTensor(J), dt=0.5, saveat=aj.SaveAt(times=t),
        rotor_momentum=lambda s: jnp.stack([0 * s, 2e-5 * jnp.sin(0.01 * s), 1e-4 + 0 * s], -1),
        torque=[aj.TorqueHistory(t, tau), aj.ConstantTorque(body=disturbance)]).ys  # fmt: skip
    omega = np.asarray(truth.omega) + [1e-4, 0, -1e-4] + 1e-5 * rng.normal(size=(len(t), 3))
    omega[100, 1] += 1e-3  # a spike of 100 sigma
    header = ["h3", "tau2", "t", "p", "q", "r", "h1", "tau1", "tau3", "h2"]
    rows = np.column_stack([h[:, 2], tau[:, 1], t, omega, h[:, 0], tau[:, 0], tau[:, 2], h[:, 1]])
    data = write_csv(tmp_path / "cubesat.csv", header, rows)
    fit = fit_script.main([str(data), "--disturbance", "--huber", "--scale-factors"])
    out = capsys.readouterr().out
    assert "inertia tensor in the gyro frame (kg m^2)" in out and "converged" in out and "NOT" not in out
    assert "principal axis 3 (body frame)" in out and "gyro bias r = " in out
    assert "disturbance torque z = " in out and " N m" in out
    assert "1 outlier(s) beyond 4.5 sigma, at sample indices 100" in out and "gyro scale factor q = " in out
    assert np.all(np.abs(fit.gyro_scale_factors) < 4 * fit.gyro_scale_factor_errors)  # none in the data
    errors = np.sqrt(np.diagonal(fit.tensor_covariance))
    truth = np.array([J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])
    estimate = fit.tensor[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    assert np.all(np.abs(estimate - truth) < 4 * errors), (estimate - truth) / errors
    assert np.all(np.abs(fit.disturbance_torque - disturbance) < 4 * fit.disturbance_torque_errors)
    assert (tmp_path / "cubesat_fit.png").stat().st_size > 10_000
    assert (tmp_path / "cubesat_fit_axes.png").stat().st_size > 10_000


def test_fit_inertia_script_fits_a_tensor_to_star_tracker_attitudes_alone(tmp_path, capsys):
    """Columns t,q1..q4 only (no gyro), uneven times, noise 1e-4 rad: the tensor's shape, the
    attitude at t0, the attitude residuals and both figures."""
    import jax.numpy as jnp

    import attjax as aj
    from attjax.dynamics._rotations import attitude_error, quaternion_multiply, small_rotation

    rng = np.random.default_rng(12)
    t = np.cumsum(np.r_[0.0, rng.choice([1.0, 1.3, 1.7, 3.0], 300)])
    J = np.array([[0.030, 0.002, -0.001], [0.002, 0.025, 0.0015], [-0.001, 0.0015, 0.012]])
    q0 = np.array([0.5, 0.5, -0.5, 0.5])
    truth = aj.exact(
        aj.QuaternionState(jnp.array([0.02, -0.03, 0.04]), jnp.asarray(q0)), aj.InertiaTensor(J), t
    )
    q = np.asarray(
        quaternion_multiply(small_rotation(jnp.asarray(1e-4 * rng.normal(size=(len(t), 3)))), truth.q)
    )
    data = write_csv(tmp_path / "tracker.csv", ["t", "q1", "q2", "q3", "q4"], np.column_stack([t, q]))
    fit = fit_script.main([str(data)])
    out = capsys.readouterr().out
    assert "inertia tensor in the gyro frame (unit trace" in out and "converged" in out and "NOT" not in out
    assert "attitude quaternion at t0 = " in out and "attitude residual rms" in out and "gyro bias" not in out
    errors = np.sqrt(np.diagonal(fit.tensor_covariance))
    shape = J / np.trace(J)
    estimate = fit.tensor[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    truth_components = shape[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    assert np.all(np.abs(estimate - truth_components) < 4 * errors), (estimate - truth_components) / errors
    at = fit.parameters.index("delta_x")
    turned = np.asarray(attitude_error(jnp.asarray(fit.q0), jnp.asarray(q0)))
    assert np.all(np.abs(turned) < 4 * fit.standard_errors[at : at + 3])
    assert (tmp_path / "tracker_fit.png").stat().st_size > 10_000
    assert (tmp_path / "tracker_fit_axes.png").stat().st_size > 10_000


def test_fit_inertia_script_fits_a_tensor_under_gravity_gradient(tmp_path, capsys):
    """--orbit RADIUS INCLINATION RAAN ARG_LAT0 (m, degrees): gravity gradient in the tensor fit
    of a slow tumbler's rates (noise 1e-5 rad/s, a bias) and attitudes (1e-4 rad) at uneven
    times; without attitudes it is refused, naming what is missing."""
    import jax.numpy as jnp

    import attjax as aj
    from attjax.dynamics._rotations import quaternion_multiply, small_rotation

    rng = np.random.default_rng(13)
    t = np.cumsum(np.r_[0.0, rng.choice([5.0, 7.0, 11.0], 200)])
    J = np.array([[0.030, 0.002, -0.001], [0.002, 0.025, 0.0015], [-0.001, 0.0015, 0.012]])
    orbit = aj.CircularOrbit(7.0e6, *np.radians([51.6, 20.0, 10.0]))
    s0 = aj.QuaternionState(jnp.array([0.002, -0.003, 0.0025]), jnp.array([0.5, 0.5, -0.5, 0.5]))
    truth = aj.propagate(
        s0, aj.InertiaTensor(J), dt=0.5, saveat=aj.SaveAt(times=t), torque=aj.GravityGradient(orbit)
    ).ys
    omega = np.asarray(truth.omega) + [1e-4, 0, -1e-4] + 1e-5 * rng.normal(size=(len(t), 3))
    q = np.asarray(
        quaternion_multiply(small_rotation(jnp.asarray(1e-4 * rng.normal(size=(len(t), 3)))), truth.q)
    )
    header = ["t", "p", "q", "r", "q1", "q2", "q3", "q4"]
    data = write_csv(tmp_path / "gravity.csv", header, np.column_stack([t, omega, q]))
    fit = fit_script.main([str(data), "--orbit", "7e6", "51.6", "20", "10"])
    out = capsys.readouterr().out
    assert "gravity gradient on a circular orbit of radius 7e+06 m (period 5828.5 s)" in out
    assert "inertia tensor in the gyro frame (unit trace" in out and "converged" in out and "NOT" not in out
    errors = np.sqrt(np.diagonal(fit.tensor_covariance))
    shape = (J / np.trace(J))[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    estimate = fit.tensor[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    assert np.all(np.abs(estimate - shape) < 4 * errors), (estimate - shape) / errors
    assert (tmp_path / "gravity_fit.png").stat().st_size > 10_000
    rates = write_csv(tmp_path / "rates.csv", header[:4], np.column_stack([t, omega]))
    with pytest.raises(SystemExit) as exit_info:
        fit_script.main([str(rates), "--orbit", "7e6", "51.6", "20", "10"])
    assert exit_info.value.code == 2 and "torque_model needs the attitude" in capsys.readouterr().err


@pytest.mark.parametrize(
    "header, edit, message",
    [
        (["t", "p", "q"], None, "missing column(s) r"),
        (["t", "p", "q", "r", "h1"], None, "rotor momentum columns are incomplete: missing h2, h3"),
        (["t", "p", "q", "r", "tau1", "tau3"], None, "torque columns are incomplete: missing tau2"),
        (["t", "p", "q", "r", "q1", "q2"], None, "quaternion columns are incomplete: missing q3, q4"),
        (["t", "q1", "q2", "q3", "q4", "p"], None, "rate columns are incomplete: missing q, r"),
        (["t", "p", "q", "r"], lambda rows: rows.__setitem__((4, 2), np.nan), "line 6, column q: not finite"),
        (["t", "p", "q", "r"], lambda rows: rows.__setitem__((7, 0), 5.0), "line 9: t = 5 does not increase"),
        (["t", "p", "q", "r"], "short", "3 samples; a fit needs at least 10"),
    ],
)
def test_fit_inertia_script_names_the_bad_line_or_column(
    tmp_path, capsys, spin_history, header, edit, message
):
    t, omega, q = spin_history
    rows = np.column_stack([t, omega, q])[:40, : len(header)]
    if edit == "short":
        rows = rows[:3]
    elif edit is not None:
        edit(rows)
    data = write_csv(tmp_path / "bad.csv", header, rows)
    with pytest.raises(SystemExit) as exit_info:
        fit_script.main([str(data)])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_torque_magnitudes_script_draws_which_torque_dominates(tmp_path, capsys):
    """The environment guide's figure: the residual dipole's torque over gravity gradient's at
    300 km over the magnetic equator (both fall as 1/r^3: 12.9x, measured)."""
    import torque_magnitudes

    out = tmp_path / "torques.png"
    assert torque_magnitudes.main(["--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    ratio = float(capsys.readouterr().out.split("torque is ")[1].split("x")[0])
    assert 10 < ratio < 16
