"""The ``attjax fit`` command, run from a checkout (its code is attjax.cli.fit)."""

from attjax.cli.fit import main

if __name__ == "__main__":
    main()
