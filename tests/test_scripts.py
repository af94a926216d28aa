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
import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import sweep as sweep_script  # noqa: E402

SWEEP = Path(__file__).parent.parent / "scripts" / "sweep.py"
# 64 bodies in 8 chunks of about 0.2 s each: long enough to be killed mid-run.
SWEEP_ARGS = ["--iy-ix", "0.745:1.255:8", "--rate-ratio", "0:1:8", "--horizon", "100000", "--chunk-size", "8"]


def test_sweep_script_resumes_after_kill_9(tmp_path):
    out = tmp_path / "killed"
    command = [sys.executable, str(SWEEP), "--out", str(out), "--no-plots", *SWEEP_ARGS]
    job = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (out / "chunks" / "00001.npz").exists():
        assert job.poll() is None and time.monotonic() < deadline, "the sweep ended before it could be killed"
        time.sleep(0.01)
    job.send_signal(signal.SIGKILL)
    job.wait()
    finished = sorted(p.name for p in (out / "chunks").glob("*.npz"))
    assert 2 <= len(finished) < 8 and not (out / "sweep.npz").exists()
    resumed = subprocess.run(command, capture_output=True, text=True, check=True)
    assert "ETA" in resumed.stderr and resumed.stdout.startswith("resumed 64 bodies")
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
