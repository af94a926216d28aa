"""The README's quickstart runs as written and prints what it says."""

import contextlib
import io
import pathlib
import re

README = (pathlib.Path(__file__).parent.parent / "README.md").read_text()


def test_quickstart_runs():
    code = re.search(r"## Quickstart\n\n```python\n(.*?)```", README, re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README quickstart", "exec"), {})
    assert out.getvalue().split("\n")[:2] == ["(1000, 201, 4)", "(1000, 201)"]


def test_sweep_example_runs():
    import matplotlib

    matplotlib.use("Agg")
    quickstart = re.search(r"## Quickstart\n\n```python\n(.*?)```", README, re.S).group(1)
    example = re.search(r"## Sweeps\n.*?```python\n(.*?)```", README, re.S).group(1)
    out = io.StringIO()
    namespace = {}
    with contextlib.redirect_stdout(out):
        exec(compile(quickstart, "README quickstart", "exec"), namespace)
        exec(compile(example, "README sweep example", "exec"), namespace)
    assert out.getvalue().split("\n")[2] == "(41, 1, 31)"
    assert (namespace["res"].regime != 0).sum() > 0.95 * namespace["res"].regime.size


def test_torque_diffrax_and_splitting_examples_run():
    quickstart = re.search(r"## Quickstart\n\n```python\n(.*?)```", README, re.S).group(1)
    torques = re.search(
        r"## Torques, inertia tensors and gyrostats\n.*?```python\n(.*?)```", README, re.S
    ).group(1)
    events = re.search(r"### diffrax interoperability\n.*?```python\n(.*?)```", README, re.S).group(1)
    splitting = re.search(
        r"### Long horizons: splitting solvers\n.*?```python\n(.*?)```", README, re.S
    ).group(1)
    out = io.StringIO()
    namespace = {}
    with contextlib.redirect_stdout(out):
        blocks = dict(quickstart=quickstart, torques=torques, events=events, splitting=splitting)
        for name, code in blocks.items():
            exec(compile(code, f"README {name}", "exec"), namespace)
    printed = out.getvalue().split("\n")[2:]
    # the splitting's loop prints RK4's Jacobi error, then its own. The tumbling is chaotic, so a
    # change of the flow at rounding level (such as the loop's layout) moves RK4's maximum between
    # 8e-2 and 2e-1 (measured) and the splitting's 1.5e-7 by several per cent.
    assert 5e-2 < float(printed[4]) < 3e-1 and printed[5] == "1e-07", printed
    # each line prints what its comment says
    expected = [line.split("# ")[-1] for line in (torques + events).splitlines() if line.startswith("print(")]
    assert printed[:4] == ["[0.8967 1.0054 0.4979]", "(11, 3) 1e-12", "1e-12", "5583.74"]
    assert [e.split(" (")[0] for e in expected] == printed[:4]
    # the event time is where attjax's own RK4 run crosses 30 degrees
    aj, np = namespace["aj"], namespace["np"]
    solution = aj.propagate(
        namespace["state0"], namespace["J"], dt=1.0, n_steps=6000, torque=namespace["args"].torque
    )
    t, traj = solution.ts, solution.ys
    G = np.asarray(aj.angular_momentum_body(traj, namespace["J"]))
    angle = np.arccos(G[:, 2] / np.linalg.norm(G, axis=-1)) - np.radians(30.0)
    i = int(np.flatnonzero(angle < 0)[0])
    crossing = float(t[i - 1] - angle[i - 1] * (t[i] - t[i - 1]) / (angle[i] - angle[i - 1]))
    assert abs(crossing - float(namespace["sol"].ts[-1])) < 1e-3


def test_readme_gives_exactly_the_two_commands():
    commands = re.findall(r"^make \w+", README, re.M)
    assert commands == ["make demo", "make test"]


def test_telemetry_example_runs():
    quickstart = re.search(r"## Quickstart\n\n```python\n(.*?)```", README, re.S).group(1)
    example = re.search(r"### From telemetry.*?```python\n(.*?)```", README, re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(quickstart + example, "README telemetry example", "exec"), {})
    printed = out.getvalue().split("\n")[2:5]
    prints = [line for line in example.splitlines() if line.startswith("print(")]
    expected = [line.split("# ")[-1].split(" (")[0] for line in prints]
    assert printed == expected, (printed, expected)


def test_status_example_runs():
    code = re.search(r"### No silent NaN\n.*?```python\n(.*?)```", README, re.S).group(1)
    namespace = {}
    exec(compile(code, "README status example", "exec"), namespace)
    assert namespace["status"].first_non_finite.tolist() == [4, -1] and "[4, -1]" in code
