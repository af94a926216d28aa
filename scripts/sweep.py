"""The ``attjax sweep`` command, run from a checkout (its code is attjax._cli.sweep)."""

from attjax._cli.sweep import main

if __name__ == "__main__":
    main()
