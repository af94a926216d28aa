"""The ``attjax`` command: ``attjax fit DATA.csv``, ``attjax sweep --out DIR`` and ``attjax
demo``; ``attjax COMMAND --help`` says more. Each command is a program, so it turns on
``jax_enable_x64`` itself (``enable_x64``); the library never does.

>>> main(["--version"])  # doctest: +ELLIPSIS
attjax ...
0
"""

import argparse
import importlib
import importlib.metadata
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


def main(argv=None):
    """Run ``attjax COMMAND ARGS...``; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    listing = "\n".join(f"  {name:<7s} {text}" for name, text in COMMANDS.items())
    parser = argparse.ArgumentParser(
        prog="attjax",
        description="Batched, differentiable spacecraft attitude propagation in JAX.",
        epilog=f"commands:\n{listing}\n\n'attjax COMMAND --help' describes a command's options.",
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
    importlib.import_module(f"attjax._cli.{args.command}").main(args.args)
    return 0
