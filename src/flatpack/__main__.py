"""``python -m flatpack``: the same as the ``flatpack`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
