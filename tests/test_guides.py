"""The docs pages' examples run as written and print what their comments say.

A page's ```python blocks run top to bottom in one namespace, as a reader would paste them;
blocks fenced ```py are illustrations that are not run (a second process, a deliberate
error)."""

import contextlib
import io
import pathlib
import re

DOCS = pathlib.Path(__file__).parent.parent / "docs"


def blocks(page):
    return re.findall(r"```python\n(.*?)```", (DOCS / page).read_text(), re.S)


def run(page):
    """Run a page's examples; returns (printed lines, namespace, the code)."""
    out, namespace = io.StringIO(), {}
    code = blocks(page)
    with contextlib.redirect_stdout(out):
        for i, block in enumerate(code):
            exec(compile(block, f"docs/{page}, example {i + 1}", "exec"), namespace)
    return out.getvalue().splitlines(), namespace, "\n".join(code)


def comments(code):
    """What each print's comment says it prints (up to a parenthesis that explains it)."""
    return [line.split("# ")[-1].split(" (")[0] for line in code.splitlines() if line.startswith("print(")]


def test_exact_example_runs():
    printed, _, code = run("exact.md")
    assert printed == comments(code)


def test_torque_and_diffrax_examples_run():
    printed, namespace, code = run("torques.md")
    assert printed == ["[0.8967 1.0054 0.4979]", "(11, 3) 1e-12", "1e-12", "5583.74"]
    assert printed == comments(code)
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


def test_splitting_example_runs():
    printed, _, _ = run("splitting.md")
    # RK4's Jacobi error, then the splitting's. The tumbling is chaotic, so a change of the flow
    # at rounding level (such as the loop's layout) moves RK4's maximum between 8e-2 and 2e-1
    # (measured) and the splitting's 1.5e-7 by several per cent.
    assert 5e-2 < float(printed[0]) < 3e-1 and printed[1] == "1e-07", printed


def test_identification_examples_run():
    printed, _, code = run("identification.md")
    assert printed == comments(code)


def test_sweep_example_runs():
    import matplotlib

    matplotlib.use("Agg")
    printed, namespace, _ = run("sweeps.md")
    assert printed == ["(41, 1, 31)"]
    assert (namespace["res"].regime != 0).sum() > 0.95 * namespace["res"].regime.size


def test_status_example_runs():
    _, namespace, code = run("representations.md")
    assert namespace["status"].first_non_finite.tolist() == [4, -1] and "[4, -1]" in code


def test_every_runnable_example_is_tested():
    tested = {"exact.md", "torques.md", "splitting.md", "identification.md", "sweeps.md", "environment.md"}
    tested |= {"representations.md", "extending.md"}  # extending.md: tests/test_docs.py
    assert {p.name for p in DOCS.glob("*.md") if blocks(p.name)} == tested


def test_environment_examples_run():
    printed, _, code = run("environment.md")
    assert printed == comments(code)
