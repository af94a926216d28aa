"""The ``attjax`` command: ``attjax fit DATA.csv``, ``attjax sweep --out DIR`` and ``attjax
demo``; ``attjax COMMAND --help`` says more. Each command is a program, so it turns on
``jax_enable_x64`` itself (``enable_x64``) and JAX's persistent compilation cache (``add_cache_option``,
``use_cache``: in ``attjax.default_cache_dir()``, unless ``--no-cache``); the library does neither.

>>> main(["--version"])  # doctest: +ELLIPSIS
attjax ...
0
"""

import argparse
import importlib
import importlib.metadata
import os
import sys

COMMANDS = {
    "fit": "fit the inertia (ratios, or the whole tensor) to a measured spin history in a CSV file",
    "sweep": "a resumable Monte Carlo sweep over Iy/Ix, Iz/Ix and initial rates",
    "demo": "reproduce the seed paper's figures and print its checks",
}


def enable_x64():
    """Turn on float64 (before any array is made): the commands compute in double precision."""
    import jax

    jax.config.update("jax_enable_x64", True)


def add_cache_option(parser):
    """The command's ``--no-cache`` flag."""
    import attjax

    variable = "JAX_COMPILATION_CACHE_DIR"
    where = f"${variable}" if os.environ.get(variable) else attjax.default_cache_dir()
    parser.add_argument(
        "--no-cache", action="store_true",
        help=f"compile every program afresh: neither read nor write the compile cache ({where}; "
        "delete that folder to clear it)",
    )  # fmt: skip


def use_cache(args):
    """Turn on the compile cache, or with ``--no-cache`` turn it off (even where
    ``$JAX_COMPILATION_CACHE_DIR``, which JAX itself reads, names a folder)."""
    if args.no_cache:
        import jax

        jax.config.update("jax_enable_compilation_cache", False)
    else:
        import attjax

        attjax.enable_compile_cache()


def main(argv=None):
    """Run ``attjax COMMAND ARGS...``; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    listing = "\n".join(f"  {name:<7s} {text}" for name, text in COMMANDS.items())
    parser = argparse.ArgumentParser(
        prog="attjax",
        description="Batched, differentiable spacecraft attitude propagation in JAX.",
        epilog=f"commands:\n{listing}\n\n'attjax COMMAND --help' describes a command's options.\n\n"
        "Compiled programs are kept on disk (attjax.default_cache_dir(), or $JAX_COMPILATION_CACHE_DIR),\n"
        "so that a later run loads them instead of compiling them; a command's --no-cache turns that off.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    parser.add_argument("command", nargs="?", choices=COMMANDS, metavar="COMMAND", help=", ".join(COMMANDS))
    parser.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.version:
        print(f"attjax {importlib.metadata.version('attjax')}")
        return 0
    if args.command is None:
        parser.print_help()
        return 2
    importlib.import_module(f"attjax.cli.{args.command}").main(args.args)
    return 0
