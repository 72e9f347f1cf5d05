"""``python -m hsgnav``: the same as the ``hsgnav`` command."""

import sys

from hsgnav.cli import main

if __name__ == "__main__":
    sys.exit(main())
