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
