"""The package's layers import only downward, and nothing outside the package's core imports a
private name: read from the source with ``ast``, so that nothing needs importing."""

import ast
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "attjax"

# What each layer may import, besides itself. The order is the architecture: the dynamics never
# integrate, the exact solution integrates nothing, the loop knows nothing of fits or sweeps.
ALLOWED = {
    "typing": set(),
    "base": {"typing"},
    "elliptic": {"base"},
    "environment": {"base", "typing"},
    "dynamics": {"base", "typing", "environment"},
    "analytic": {"base", "typing", "environment", "dynamics", "elliptic"},
    "solvers": {"base", "typing", "environment", "dynamics", "analytic", "elliptic"},
    "identification": {"base", "typing", "environment", "dynamics", "analytic", "elliptic", "solvers"},
    "sweeps": {"base", "typing", "environment", "dynamics", "analytic", "elliptic", "solvers"},
    "io": {"base", "typing", "environment", "dynamics", "identification"},
    "paper": {"base", "typing", "dynamics", "analytic"},
    "plotting": {"base", "typing", "dynamics", "sweeps"},
}
# Imported by any layer: they import nothing of attjax.
EVERYWHERE = {"typing", "_version"}
# The package's face: they may import any layer.
TOP = {"__init__", "__main__", "_version", "cli"}


def layer_of(path):
    """The layer of a file of the package: its subpackage, or its module's name at the top."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return parts[0]


def imported_layers(path, text=None):
    """``(layer, line)`` of every attjax module that ``path`` (or ``text``, read as that file)
    imports, at any depth of its code."""
    tree = ast.parse(path.read_text() if text is None else text)
    here = path.relative_to(ROOT).with_suffix("").parts[:-1]  # the importing module's package
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                target = [*base, *(node.module.split(".") if node.module else [])]
            else:
                target = (node.module or "").split(".")
            if target[0] != "attjax":
                continue
            if len(target) == 1:  # from attjax import X / from . import X: X names the layer
                found += [(alias.name, node.lineno) for alias in node.names]
            else:
                found.append((target[1], node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name.split(".")[1], node.lineno) for a in node.names if a.name.startswith("attjax.")]
    return found


def library_files():
    return sorted(p for p in PACKAGE.rglob("*.py") if layer_of(p) not in TOP)


@pytest.mark.parametrize("path", library_files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_layers_import_only_downward(path):
    layer = layer_of(path)
    assert layer in ALLOWED, f"{path.relative_to(ROOT)}: a new layer; add it to ALLOWED"
    upward = [
        f"line {line}: {target}"
        for target, line in imported_layers(path)
        if target != layer and target not in ALLOWED[layer] | EVERYWHERE
    ]
    assert not upward, f"{path.relative_to(ROOT)} ({layer}) imports above its layer: {upward}"


def test_no_import_hides_in_a_function():
    """Intra-package imports are at module level: a function-level one hides a cycle. Optional
    dependencies (xarray, tqdm) and jax's own lazy modules may be imported where they are used."""
    hidden = []
    for path in library_files():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                for inner in ast.walk(node):
                    if isinstance(inner, ast.ImportFrom) and (
                        inner.level or (inner.module or "").startswith("attjax")
                    ):
                        hidden.append(f"{path.relative_to(ROOT)}:{inner.lineno}")
    assert not hidden, hidden


def outside_files():
    """The files outside the package's core: its command, the scripts, the docs, the notebooks."""
    files = [
        *(PACKAGE / "cli").rglob("*.py"),
        *(ROOT / "scripts").rglob("*.py"),
        *(ROOT / "docs").rglob("*.py"),
    ]
    return sorted(files) + sorted((ROOT / "notebooks").glob("*.ipynb")) + sorted((ROOT / "docs").glob("*.md"))


def python_sources(path):
    """The Python code of a file: itself, a notebook's code cells, or a page's ``python`` blocks."""
    text = path.read_text()
    if path.suffix == ".ipynb":
        return ["".join(cell["source"]) for cell in json.loads(text)["cells"] if cell["cell_type"] == "code"]
    if path.suffix == ".md":
        blocks, inside, block = [], False, []
        for line in text.splitlines():
            if line.strip().startswith("```"):
                if inside:
                    blocks.append("\n".join(block))
                inside, block = (not inside and line.strip() == "```python"), []
            elif inside:
                block.append(line)
        return blocks
    return [text]


def private_names(source):
    """Every private attjax name that ``source`` imports or reads as ``attjax.X`` or ``aj.X``."""
    aliases = {"attjax"}
    tree = ast.parse(source)
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "attjax":
                    aliases.add(a.asname or "attjax")
                    names += [part for part in a.name.split(".") if part.startswith("_")]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "attjax":
            names += [part for part in node.module.split(".") if part.startswith("_")]
            names += [a.name for a in node.names if a.name.startswith("_")]
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            if isinstance(root, ast.Name) and root.id in aliases:
                names.append(node.attr)
    return [n for n in names if not (n.startswith("__") and n.endswith("__"))]


@pytest.mark.parametrize("path", [pytest.param(p, id=str(p.relative_to(ROOT))) for p in outside_files()])
def test_nothing_outside_the_core_imports_a_private_name(path):
    private = [name for source in python_sources(path) for name in private_names(source)]
    assert not private, f"{path.relative_to(ROOT)} uses private names: {sorted(set(private))}"


def test_the_checks_see_what_they_look_for():
    """The two readers find an upward import and a private name where there is one."""
    assert private_names("import attjax as aj\naj.solvers._integrate.run") == ["_integrate"]
    assert private_names("from attjax.identification._telemetry import TensorModel") == ["_telemetry"]
    assert private_names("import attjax\nattjax.propagate") == []
    sample = PACKAGE / "dynamics" / "_rhs.py"
    assert all(target in ALLOWED["dynamics"] | {"dynamics"} for target, _ in imported_layers(sample))
    assert imported_layers(PACKAGE / "dynamics" / "_new.py", "from ..solvers import _rk4\n") == [
        ("solvers", 1)
    ]
    assert imported_layers(PACKAGE / "dynamics" / "_new.py", "from . import _state\n") == [("dynamics", 1)]


def test_no_subpackage_is_shadowed_by_a_public_name():
    """``attjax.X`` of a subpackage is that subpackage: no public function shares its name (a
    function ``fit`` would hide a subpackage ``fit`` from ``attjax.fit._module``)."""
    import importlib

    attjax = importlib.import_module("attjax")
    for path in sorted(p.parent for p in PACKAGE.glob("*/__init__.py")):
        module = importlib.import_module(f"attjax.{path.name}")
        assert getattr(attjax, path.name) is module, f"attjax.{path.name} is {getattr(attjax, path.name)!r}"
