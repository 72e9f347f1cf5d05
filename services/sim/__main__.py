"""``python -m services.sim``: run the sim service alone."""

import sys

from services.sim.service import main

if __name__ == "__main__":
    sys.exit(main())
