"""B12: the first answer's latency, each call in a fresh process (``scripts/bench.py --cases B12``).

    python scripts/first_call.py                      # this checkout
    python scripts/first_call.py --baseline a665850   # and an older commit, side by side
    python scripts/bench.py --cases B12 --b12-baseline a665850   # the same, from the driver

Each row is what a user does once in a new process: a tensor fit of one body, the ``attjax fit``
command, a first ``exact`` call, ``exact`` again at another count of times, ``propagate`` again
at another count of steps, and a first torqued ``propagate`` with the splitting solver. Each runs
twice in fresh subprocesses: cold, with an empty ``JAX_COMPILATION_CACHE_DIR``, and warm, with
that folder again. A row reports the call's
wall time (the whole process's for a command), and from ``jax.monitoring``'s duration events the
number of programs compiled (or loaded from the cache) and the seconds spent tracing, lowering
and compiling. The peer row is what a user with one satellite would otherwise run: scipy
``least_squares`` on a ``solve_ivp`` model of the same tensor fit, on the same CSV, from
attjax's own start, timed as a whole process.

``--baseline REV`` runs the same rows on a worktree of commit ``REV`` (its ``attjax`` first on
``PYTHONPATH``), in the same run, so that the ratios compare like with like.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import textwrap
import time

HERE = pathlib.Path(__file__).resolve().parent.parent  # scripts/, where the package benchmarks lives
N_SAMPLES = 2944  # the tensor fit's history: B5b's first body, at uneven times with two gaps

# Each snippet runs in a fresh process after PRELUDE; it sets `call`, timed once (after any
# `setup`, which runs first in the same process and is not timed).
PRELUDE = """
import json, sys, time
import jax
jax.config.update("jax_enable_x64", True)
from jax import monitoring
events = {"trace": 0.0, "lower": 0.0, "compile": 0.0, "programs": 0}
names = {"/jax/core/compile/jaxpr_trace_duration": "trace",
         "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
         "/jax/core/compile/backend_compile_duration": "compile"}
def listen(event, seconds, **kwargs):
    if event in names:
        events[names[event]] += seconds
        events["programs"] += event.endswith("backend_compile_duration")
monitoring.register_event_duration_secs_listener(listen)
import numpy as np
import attjax as aj
if hasattr(aj, "enable_compile_cache"):  # attjax's own call (the command makes it too)
    aj.enable_compile_cache()
"""

ROWS = {
    "fit(History, TensorModel()), 1 body": dict(
        setup="""
data = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1)
t, omega = data[:, 0], data[:, 1:4]
""",
        call="""
if hasattr(aj, "fit"):
    fit = aj.fit(aj.History(t, omega=omega), aj.TensorModel())
else:  # a baseline from before the fit's objects
    fit = aj.fit_inertia(t, omega, tensor=True)
assert fit.converged, fit.message
""",
    ),
    "attjax fit DATA.csv --tensor (whole command)": dict(
        command=True,
        call="""
import importlib.util
command = "attjax.cli" if importlib.util.find_spec("attjax.cli") else "attjax._cli"  # a baseline's
importlib.import_module(command).main(["fit", sys.argv[1], "--tensor", "--plot", sys.argv[2]])
""",
    ),
    "first exact (1 body, 100 times)": dict(
        setup="""
s0 = aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0.0, 0.0, 1.0]))
inertia = aj.Inertia(0.39499, 0.95 * 0.39499, 0.10307)
""",
        call="""
aj.exact(s0, inertia, np.linspace(0.0, 1e4, 100)).q.block_until_ready()
""",
    ),
    "exact again at 200 times": dict(
        setup="""
s0 = aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0.0, 0.0, 1.0]))
inertia = aj.Inertia(0.39499, 0.95 * 0.39499, 0.10307)
aj.exact(s0, inertia, np.linspace(0.0, 1e4, 100)).q.block_until_ready()
""",
        call="""
aj.exact(s0, inertia, np.linspace(0.0, 1e4, 200)).q.block_until_ready()
""",
    ),
    "propagate again at 1,100 steps instead of 1,000": dict(
        setup="""
s0 = aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0.0, 0.0, 1.0]))
inertia = aj.Inertia(0.39499, 0.95 * 0.39499, 0.10307)
aj.propagate(s0, inertia, dt=1.0, n_steps=1000, saveat=aj.SaveAt(every=10)).ys.q.block_until_ready()
""",
        call="""
aj.propagate(s0, inertia, dt=1.0, n_steps=1100, saveat=aj.SaveAt(every=10)).ys.q.block_until_ready()
""",
    ),
    "first propagate(Splitting(), GravityGradient)": dict(
        setup="""
s0 = aj.QuaternionState(np.array([0.002, -0.003, 0.0025]), np.array([0.5, 0.5, -0.5, 0.5]))
inertia = aj.Inertia(0.030, 0.025, 0.012)
torque = aj.GravityGradient(aj.CircularOrbit(7.0e6, 0.9, 0.4, 0.2))
""",
        call="""
traj = aj.propagate(s0, inertia, dt=10.0, n_steps=1000, saveat=aj.SaveAt(every=10), solver=aj.Splitting(),
                       torque=torque).ys
traj.q.block_until_ready()
""",
    ),
    "peer: scipy least_squares + solve_ivp, same CSV": dict(
        command=True,
        peer=True,
        call="""
sys.path.insert(0, sys.argv[3])
from benchmarks.b12_first_call import scipy_tensor_fit
scipy_tensor_fit(sys.argv[1])
""",
    ),
}


def write_history(path):
    """B5b's first body (a full tensor, a gyro bias, noise 1e-5 rad/s) at ``N_SAMPLES`` uneven
    times, as the ``attjax fit`` CSV (t,p,q,r)."""
    from .b05b_tensor_fit import b5b_problem

    t, _, omega, _ = b5b_problem(1, N_SAMPLES)
    rows = "".join(",".join(repr(float(x)) for x in row) + "\n" for row in zip(t, *omega[0].T, strict=True))
    path.write_text("t,p,q,r\n" + rows)
    return path


def scipy_tensor_fit(csv_path):
    """The peer: scipy ``least_squares`` (2-point Jacobian) on a ``solve_ivp`` DOP853 model of the
    tensor's shape, ``omega0`` and the gyro bias, from attjax's own linear start."""
    import numpy as np

    import attjax as aj

    from .b05b_tensor_fit import scipy_ivp_tensor_fit

    data = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    t, omega = data[:, 0], data[:, 1:4]
    problem = aj.least_squares_problem(aj.History(t, omega=omega), aj.TensorModel())
    return scipy_ivp_tensor_fit(t, omega, problem)


def run_row(name, spec, csv_path, cache, pythonpath, workdir):
    """One fresh process: ``{"seconds", "trace", "lower", "compile", "programs"}``."""
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(cache)}
    env.pop("XLA_FLAGS", None)  # XLA's defaults, as a user gets them
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    report = "print('B12 ' + json.dumps({'seconds': time.perf_counter() - start, **events}))"
    code = (
        PRELUDE
        + textwrap.dedent(spec.get("setup", ""))
        + "\nevents.update(trace=0.0, lower=0.0, compile=0.0, programs=0)\nstart = time.perf_counter()\n"
        + textwrap.dedent(spec["call"])
        + "\n"
        + report
    )
    argv = [sys.executable, "-c", code, str(csv_path), str(workdir / "fit.png"), str(HERE)]
    start = time.perf_counter()
    done = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=workdir)
    elapsed = time.perf_counter() - start
    if done.returncode:
        raise RuntimeError(f"{name}: exit {done.returncode}\n{done.stderr[-3000:]}")
    line = next(x for x in done.stdout.splitlines() if x.startswith("B12 "))
    row = json.loads(line[4:])
    if spec.get("command"):
        row["seconds"] = elapsed  # the whole process, interpreter and imports included
    return row


def measure(csv_path, pythonpath, label, rows, workdir):
    results = {}
    for name, spec in ROWS.items():
        if name not in rows or (spec.get("peer") and pythonpath is not None):
            continue
        with tempfile.TemporaryDirectory(dir=workdir) as cache:
            cold = run_row(name, spec, csv_path, cache, pythonpath, workdir)
            warm = run_row(name, spec, csv_path, cache, pythonpath, workdir)
        results[name] = {"cold": cold, "warm": warm}
        print(f"  {label:10s} {name:46s} {describe(cold)}   warm {describe(warm)}", flush=True)
    return results


def describe(row):
    return (
        f"{row['seconds']:6.2f} s ({row['programs']:3d} programs: trace {row['trace']:4.2f}, "
        f"lower {row['lower']:4.2f}, compile {row['compile']:4.2f} s)"
    )


def run_b12(baseline=None, rows=tuple(ROWS)):
    """B12's rows for this checkout (and for commit ``baseline``, if given), side by side."""
    print("\nB12: the first call in a fresh process, cold (empty compile cache) and warm")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        workdir = pathlib.Path(tmp)
        csv_path = write_history(workdir / "history.csv")
        versions = {"attjax": None}
        if baseline is not None:
            tree = workdir / "baseline"
            subprocess.run(["git", "worktree", "add", "--detach", str(tree), baseline], check=True,
                           capture_output=True, cwd=HERE)  # fmt: skip
            versions[baseline] = tree
        try:
            for label, path in versions.items():
                results[label] = measure(csv_path, path, label, rows, workdir)
        finally:
            if baseline is not None:
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=HERE, check=False)
    return results


def report(options):
    """B12 from the driver: this checkout, and ``--b12-baseline`` beside it."""
    return run_b12(options.b12_baseline)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="also measure this commit (a worktree of it), in the same run")
    parser.add_argument(
        "--rows", default="", help="comma-separated row numbers (from 1) to run (default: all)"
    )
    parser.add_argument("--json", type=pathlib.Path, help="write the results here")
    args = parser.parse_args(argv)
    names = list(ROWS)
    rows = [names[int(k) - 1] for k in args.rows.split(",") if k.strip()] or names
    results = run_b12(args.baseline, rows)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
