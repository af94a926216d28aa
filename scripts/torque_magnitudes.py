"""Which torque dominates where: the largest torques on a 3U CubeSat against altitude, drawn
into ``docs/assets/torque_magnitudes.png`` (the environment guide's figure).

    python scripts/torque_magnitudes.py [--out PATH]

Each curve is attjax's own torque model at the worst attitude on a circular orbit, evaluated
over altitudes of 300 to 2,000 km:
- gravity gradient, for an inertia difference of 0.01 kg m^2 (the body turned 45 degrees
  about its largest axis from the local vertical, where ``3 mu / r^3 (Iy - Ix) / 2`` peaks);
- a residual dipole of 0.01 A m^2 perpendicular to the field, in IGRF-14's 2025 dipole, over
  the magnetic equator (the weakest field) and over the magnetic pole (twice as strong).
"""

import argparse
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import attjax as aj  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
CUBESAT = aj.Inertia(0.03, 0.04, 0.05)  # Iy - Ix = 0.01 kg m^2
DIPOLE = 0.01  # A m^2


def gravity_gradient(altitudes):
    """The peak gravity-gradient torque (N m) on circular orbits at ``altitudes`` (m)."""
    half = np.pi / 8  # a 45-degree turn about z
    about_z = aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0.0, np.sin(half), np.cos(half)]))
    sizes = []
    for h in altitudes:
        torque = aj.GravityGradient(aj.CircularOrbit(aj.EARTH_RADIUS + h))
        sizes.append(float(jnp.linalg.norm(torque(0.0, about_z, aj.Dynamics(CUBESAT)))))
    return np.array(sizes)


def residual_dipole(altitudes, field):
    """The dipole's torque (N m) with the moment perpendicular to the field, over the magnetic
    equator and over the magnetic pole, at ``altitudes`` (m): ``(equator, pole)``."""
    g10, g11, h11 = np.asarray(field.coefficients)
    axis = np.array([g11, h11, g10]) / np.linalg.norm([g11, h11, g10])  # Earth-fixed
    equator = np.cross(axis, [0.0, 0.0, 1.0])
    equator /= np.linalg.norm(equator)
    out = []
    for direction in (equator, axis):
        positions = [(aj.EARTH_RADIUS + h) * direction for h in altitudes]
        sizes = [float(jnp.linalg.norm(field.earth_fixed(0.0, r))) for r in positions]
        out.append(DIPOLE * np.array(sizes))  # |m x B| = m B with m perpendicular to B
    return tuple(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = ROOT / "docs" / "assets" / "torque_magnitudes.png"
    parser.add_argument("--out", type=pathlib.Path, default=default)
    options = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    altitudes = np.linspace(3e5, 2e6, 60)
    gg = gravity_gradient(altitudes)
    equator, pole = residual_dipole(altitudes, aj.DipoleField("2025-01-01"))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    km = altitudes / 1e3
    ax.fill_between(km, equator, pole, alpha=0.25, color="C1")
    ax.semilogy(km, equator, color="C1", label=f"residual dipole {DIPOLE} A m$^2$ (equator to pole)")
    ax.semilogy(km, pole, color="C1")
    ax.semilogy(km, gg, color="C0", label="gravity gradient, $I_y - I_x$ = 0.01 kg m$^2$")
    ax.set_xlabel("altitude (km)")
    ax.set_ylabel("largest torque (N m)")
    ax.set_title("3U CubeSat: which torque dominates")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    options.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(options.out, dpi=120)
    ratio = equator[0] / gg[0]
    print(f"wrote {options.out}")
    print(f"at 300 km, over the magnetic equator, the dipole's torque is {ratio:.1f}x gravity gradient's")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
