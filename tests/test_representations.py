"""One attitude, three representations: quaternion, ZXZ and Andoyer runs agree."""

import numpy as np

import attjax as aj


def test_three_representations_agree_over_10000_seconds():
    rng = np.random.default_rng(3)
    n = 4
    # Asymmetric bodies spinning about their major axis z, momentum far from inertial Z:
    # theta stays between I - J and I + J, so sin(theta) >= 0.7 and ZXZ stays regular.
    Iy, Iz = rng.uniform(1.1, 1.4, n), rng.uniform(1.5, 1.9, n)
    inertia = aj.Inertia(np.ones(n), Iy, Iz)
    G = rng.uniform(0.02, 0.04, n) * Iz
    andoyer0 = aj.AndoyerState(
        G,
        G * rng.uniform(0.75, 0.9, n),
        G * rng.uniform(-0.15, 0.15, n),
        rng.uniform(-3, 3, n),
        rng.uniform(-3, 3, n),
        rng.uniform(-3, 3, n),
    )
    quat0 = aj.to_quaternion(andoyer0, inertia)
    euler0 = aj.to_euler(quat0)
    dt, T = 0.125, 10_000.0
    n_steps = round(T / dt)
    runs = [
        aj.propagate(s, inertia, dt=dt, n_steps=n_steps, saveat=aj.SaveAt(every=n_steps // 50)).ys
        for s in (quat0, euler0, andoyer0)
    ]
    assert np.abs(np.sin(runs[1].angles[..., 1])).min() > 0.6
    per_time = inertia.expand_dims(-1)
    A = [np.asarray(aj.attitude_matrix(r)) for r in runs]
    omega = [np.asarray(aj.body_rates(r, per_time)) for r in runs]
    # Each run carries its own RK4 truncation error. Measured gaps of the attitude matrices
    # over 10,000 s: 7.2e-7 at dt = 1, 4.5e-8 at 0.5, 2.8e-9 at 0.25 (x1/16 per halving,
    # order 4), hence ~1.7e-10 at dt = 0.125; 1e-9 is the bound the design asks for.
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert np.abs(A[i] - A[j]).max() < 1e-9, (i, j, np.abs(A[i] - A[j]).max())
        assert np.abs(omega[i] - omega[j]).max() < 1e-9 * np.abs(omega[0]).max()
