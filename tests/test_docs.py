"""The docs site's sources: every page's README section exists, the benchmark tables and figure
come from ``docs/bench.json``, and the API reference shows each doctest as code. ``make docs`` builds the site
itself, in strict mode."""

import pathlib
import re

import yaml

ROOT = pathlib.Path(__file__).parent.parent
README = (ROOT / "README.md").read_text()


def test_every_included_readme_section_is_marked_once():
    included = {
        m
        for page in (ROOT / "docs").glob("*.md")
        for m in re.findall(r'--8<-- "README.md:(\w+)"', page.read_text())
    }
    assert included
    for name in included:
        assert README.count(f"--8<-- [start:{name}]") == 1, name
        assert README.count(f"--8<-- [end:{name}]") == 1, name
        assert README.index(f"[start:{name}]") < README.index(f"[end:{name}]"), name


def test_every_page_and_notebook_is_in_the_navigation():
    config = yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=yaml.BaseLoader)

    def leaves(node):
        if isinstance(node, str):
            yield node
        elif isinstance(node, dict):
            for value in node.values():
                yield from leaves(value)
        else:
            for item in node:
                yield from leaves(item)

    nav = set(leaves(config["nav"]))
    pages = {p.name for p in (ROOT / "docs").glob("*.md")}
    notebooks = {f"notebooks/{p.name}" for p in (ROOT / "notebooks").glob("*.ipynb")}
    assert nav == pages | notebooks


def test_the_readme_benchmark_table_is_the_one_drawn_from_bench_json(docs_module):
    tables = docs_module("benchmark_tables")
    bench = tables.load()
    assert tables.readme_with_headline(README, bench) == README, (
        "README's benchmark table differs from docs/bench.json: python docs/benchmark_tables.py --readme"
    )
    table = README.split(tables.START)[1].split(tables.END)[0]
    assert table.count("\n| B") == 6 and "nan" not in table


def test_the_benchmark_page_fills_every_placeholder_from_bench_json(docs_module):
    tables = docs_module("benchmark_tables")
    bench = tables.load()
    page = docs_module("hooks").benchmark_markdown((ROOT / "docs" / "benchmarks.md").read_text(), bench)
    assert "{{" not in page and "nan" not in page
    for case in ("B1", "B2", "B3", "B4", "B5", "B5b", "B6", "B7", "B9"):
        assert f"| {case} |" in page, case
    svg = tables.rates_figure(bench)
    assert svg.startswith("<?xml") and "<svg" in svg


def test_doctests_are_fenced_and_prose_is_left_alone(docs_module):
    fence = docs_module("doctest_blocks").fence_doctests
    text = "Prose with ``code``.\n\n>>> 1 + 1\n2\n>>> x = 3\n\nMore prose.\n    >>> indented\n"
    assert fence(text) == (
        "Prose with ``code``.\n\n```pycon\n>>> 1 + 1\n2\n>>> x = 3\n```\n\n"
        "More prose.\n```pycon\n    >>> indented\n```"
    )


def test_the_extending_page_runs():
    """docs/extending.md adds a torque, an observer and a solver, each in under 40 lines; its
    code checks their physics itself (a damped spin's exp(-k t / I), an energy range kept to
    RK4's error, a first-order splitting's observed order)."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "extending.md").read_text(), re.S)
    assert len(blocks) == 3
    assert [len(block.strip().splitlines()) < 40 for block in blocks] == [True] * 3
    namespace = {}
    for block in blocks:
        exec(compile(block, "docs/extending.md", "exec"), namespace)
    assert namespace["errors"][1] < namespace["errors"][0]


def test_every_public_docstring_has_its_sections_and_an_example():
    """Public functions say their Arguments and Returns, classes their Arguments or Attributes
    (abstract bases describe their methods, warnings and errors need neither), and every one
    has an example, which the doctests run."""
    import inspect

    import attjax
    import attjax.elliptic
    import attjax.paper
    import attjax.plotting

    missing = []
    for module in (attjax, attjax.elliptic, attjax.paper, attjax.plotting):
        for name in module.__all__ if hasattr(module, "__all__") else dir(module):
            obj = getattr(module, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or name.startswith("_"):
                continue
            if getattr(obj, "__module__", "").split(".")[0] != "attjax":
                continue
            doc = inspect.getdoc(obj) or ""
            needs = [">>>"]
            if inspect.isfunction(obj):
                needs += ["Returns:"] + (["Arguments:"] if inspect.signature(obj).parameters else [])
            elif not (name.startswith("Abstract") or issubclass(obj, Warning | Exception) or name == "RK4"):
                needs += ["Arguments:" if "Arguments:" in doc else "Attributes:"]
            missing += [f"{module.__name__}.{name}: {n}" for n in needs if n not in doc]
    assert not missing, missing
