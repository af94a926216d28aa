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


def test_readme_gives_exactly_the_two_commands():
    commands = re.findall(r"^make \w+", README, re.M)
    assert commands == ["make demo", "make test"]
