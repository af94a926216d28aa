"""Installed, not just cloned: the built wheel holds the library and its ``attjax`` command, and a
fresh virtual environment outside the checkout runs the README's quickstart and the command."""

import re
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).parent.parent
README = (ROOT / "README.md").read_text()
QUICKSTART = re.search(r"## Quickstart\n\n```python\n(.*?)```", README, re.S).group(1)


def run(*command, **kwargs):
    done = subprocess.run([str(c) for c in command], capture_output=True, text=True, timeout=300, **kwargs)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_the_wheel_installs_the_library_and_its_command(tmp_path):
    run(sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", tmp_path / "dist", ROOT)
    (wheel,) = (tmp_path / "dist").glob("attjax-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        info = {n.rsplit("/", 1)[-1]: archive.read(n).decode() for n in names if ".dist-info/" in n}
    metadata, entry_points = info["METADATA"], info["entry_points.txt"]
    commands = {f"attjax/cli/{name}.py" for name in ("__init__", "fit", "sweep", "demo")}
    assert {"attjax/__init__.py", "attjax/__main__.py", *commands} <= set(names)
    assert not any(n.startswith(("tests/", "scripts/", "notebooks/")) for n in names)
    required = set(re.findall(r"^Requires-Dist: ([a-z]+)[^;\n]*$", metadata, re.M))
    expected = {"jax", "numpy", "optax", "matplotlib", "tqdm", "jaxtyping", "platformdirs", "flatbuffers"}
    assert required == expected, required
    assert "attjax = attjax.cli:main" in entry_points

    # A fresh environment: the wheel installed into it, its dependencies those of this one (a
    # path entry to this environment's site-packages, whose own .pth files, this checkout's
    # editable install among them, are not read), and the checkout nowhere on its path.
    fresh = tmp_path / "fresh"
    run(sys.executable, "-m", "venv", "--without-pip", fresh)
    python, command = fresh / "bin" / "python", fresh / "bin" / "attjax"
    site = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip())
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run(sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps", "--no-index", wheel)
    work = tmp_path / "work"
    work.mkdir()
    where = run(python, "-c", "import attjax; print(attjax.__file__)", cwd=work)
    assert Path(where.strip()).is_relative_to(site), where
    printed = run(python, "-c", QUICKSTART, cwd=work).splitlines()
    assert printed[:2] == ["(1000, 201, 4)", "(1000, 201)"]
    assert "fit     fit the inertia" in run(command, "--help", cwd=work)
    assert run(command, "--version", cwd=work).strip() == "attjax 0.1.0"
    assert run(command, "fit", "--help", cwd=work).startswith("usage: attjax fit")
    assert run(python, "-m", "attjax", "sweep", "--help", cwd=work).startswith("usage: attjax sweep")
