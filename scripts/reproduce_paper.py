"""The ``attjax demo`` command, run from a checkout (its code is attjax._cli.demo)."""

from attjax._cli.demo import main

if __name__ == "__main__":
    main()
