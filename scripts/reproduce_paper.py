"""The ``attjax demo`` command, run from a checkout (its code is attjax.cli.demo)."""

from attjax.cli.demo import main

if __name__ == "__main__":
    main()
