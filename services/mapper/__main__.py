"""``python -m services.mapper``: run the mapper service alone."""

import sys

from services.mapper.service import main

if __name__ == "__main__":
    sys.exit(main())
