"""The ``attjax sweep`` command, run from a checkout (its code is attjax.cli.sweep)."""

from attjax.cli.sweep import main

if __name__ == "__main__":
    main()
