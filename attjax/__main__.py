"""``python -m attjax COMMAND``: the ``attjax`` command (see ``attjax.cli``)."""

import sys

from attjax.cli import main

if __name__ == "__main__":
    sys.exit(main())
