"""``python -m services.planner``: run the planner service alone."""

import sys

from services.planner.service import main

if __name__ == "__main__":
    sys.exit(main())
