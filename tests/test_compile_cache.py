"""The compile cache: ``enable_compile_cache`` keeps attjax's programs for the next process, and
the command turns it on by itself (in the user's cache folder, or ``$JAX_COMPILATION_CACHE_DIR``)
unless it is given ``--no-cache``."""

import os
import subprocess
import sys

import attjax as aj

COUNT_MISSES = """
import sys, jax
jax.config.update("jax_enable_x64", True)
from jax import monitoring
events = {"/jax/compilation_cache/cache_misses": 0, "/jax/compilation_cache/cache_hits": 0}
def count(event, **_):
    if event in events:
        events[event] += 1
monitoring.register_event_listener(count)
import numpy as np, attjax as aj
print("folder", aj.enable_compile_cache(sys.argv[1]))
s0 = aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0.0, 0.0, 1.0]))
aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), np.linspace(0.0, 1e3, int(sys.argv[2]))).q.block_until_ready()
print("misses", *events.values())
"""


def environment(**changes):
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    return {**env, **{k: str(v) for k, v in changes.items()}}


def counts(output):
    words = output.split()
    return int(words[words.index("misses") + 1]), int(words[words.index("misses") + 2])


def test_a_later_process_loads_every_program_instead_of_compiling_it(tmp_path):
    """Every program is kept, the smallest too (JAX's default keeps only those that took over a
    second), so a new process doing the same compiles nothing."""
    run = [sys.executable, "-c", COUNT_MISSES, str(tmp_path / "cache"), "100"]
    first = subprocess.run(run, env=environment(), capture_output=True, text=True, check=True)
    misses, hits = counts(first.stdout)
    assert misses > 0 and hits == 0 and f"folder {tmp_path / 'cache'}" in first.stdout
    assert len(list((tmp_path / "cache").iterdir())) >= misses
    again = subprocess.run(run, env=environment(), capture_output=True, text=True, check=True)
    assert counts(again.stdout) == (0, misses), again.stdout


def test_default_folder_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "mine"))
    assert aj.default_cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert aj.default_cache_dir() == tmp_path / "xdg" / "attjax" / "jax-cache"


SWEEP = ["-m", "attjax", "sweep", "--iy-ix", "0.9:1.0:2", "--rate-ratio", "0:1:2", "--horizon", "50",
         "--quiet", "--no-plots"]  # fmt: skip


def test_the_command_caches_in_the_user_folder_unless_told_not_to(tmp_path):
    """With no ``$JAX_COMPILATION_CACHE_DIR``, the command keeps its programs in the user's cache
    folder (``$XDG_CACHE_HOME/attjax/jax-cache`` here); ``--no-cache`` writes none, even where
    ``$JAX_COMPILATION_CACHE_DIR`` names a folder (which JAX alone would use)."""
    env = environment(XDG_CACHE_HOME=tmp_path / "xdg")
    command = [sys.executable, *SWEEP, "--out"]
    subprocess.run([*command, tmp_path / "a"], env=env, check=True, capture_output=True)
    assert any((tmp_path / "xdg" / "attjax" / "jax-cache").iterdir())
    env = environment(XDG_CACHE_HOME=tmp_path / "xdg2", JAX_COMPILATION_CACHE_DIR=tmp_path / "named")
    subprocess.run([*command, tmp_path / "b", "--no-cache"], env=env, check=True, capture_output=True)
    assert not (tmp_path / "xdg2").exists() and not any((tmp_path / "named").glob("*"))
    assert (tmp_path / "b" / "sweep.npz").exists()
    usage = subprocess.run([sys.executable, *SWEEP[:3], "--help"], env=env, capture_output=True, text=True)
    usage = " ".join(usage.stdout.split())  # argparse wraps the help to the terminal's width
    assert "--no-cache compile every program afresh: neither read nor write the compile cache " in usage
    assert "($JAX_COMPILATION_CACHE_DIR; delete that folder to clear it)" in usage
