"""``python -m attjax COMMAND``: the ``attjax`` command (see ``attjax._cli``)."""

import sys

from attjax._cli import main

if __name__ == "__main__":
    sys.exit(main())
