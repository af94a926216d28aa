"""The README's quickstart runs as written and prints what it says, and the README gives the two
commands. The other examples live in the docs pages (tests/test_guides.py)."""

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


def test_readme_gives_exactly_the_two_commands():
    commands = re.findall(r"^make \w+", README, re.M)
    assert commands == ["make demo", "make test"]


def test_readme_is_short():
    assert len(README.splitlines()) <= 200
