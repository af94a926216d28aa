"""The ``attjax fit`` command, run from a checkout (its code is attjax._cli.fit)."""

from attjax._cli.fit import main

if __name__ == "__main__":
    main()
