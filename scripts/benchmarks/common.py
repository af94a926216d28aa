"""What every case shares: B1's problem (the seed's body, Iy/Ix evenly in [0.8, 1.0]), the
best-of-n timer, the rate table and the machine's description."""

import os
import platform
import sys
import time

import jax
import numpy as np

IX, IZ = 0.39499, 0.10307


OMEGA0 = (0.0246, 0.01, 0.0)


DT = 1.0


def problem(n):
    Iy = np.linspace(0.8, 1.0, n) * IX
    return Iy, np.tile(np.array(OMEGA0 + (0.0, 0.0, 0.0, 1.0)), (n, 1))  # (n, 7): p q r q1..q4


def best_time(fn, repeats):
    fn()  # warm-up (compilation, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def comma_list(text, item=str.strip):
    """The non-empty comma-separated items of ``text``, each through ``item``."""
    return [item(x) for x in text.split(",") if x.strip()]


DIFFERENCES = ("max_diff_vs_attjax", "max_diff_vs_attjax_rigid", "max_attitude_diff_vs_attjax_rigid")


def print_rate_table(rows, width=26):
    """Each row's body-steps per second, attjax's speedup over it and its final state's largest
    difference from attjax's."""
    print(
        f"  {'implementation':{width}s} {'body-steps/s':>13s} {'attjax is':>10s}  {'max |diff|':>10s}  measured on"
    )
    for name, row in rows.items():
        diff = next((row[k] for k in DIFFERENCES if k in row), None)
        print(
            f"  {name:{width}s} {row['rate']:13.3e} {row['attjax_speedup']:9.2f}x  "
            f"{'-' if diff is None else f'{diff:.1e}':>10s}  {row['bodies']} bodies x {row['steps']} steps"
        )


def machine():
    """What the run ran on, for the JSON."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "jax": jax.__version__,
        "jax_devices": [str(d) for d in jax.devices()],
    }
