"""``python -m deeplocnet ...``: the same as the ``deeplocnet`` command."""

import sys

from deeplocnet.cli import main

if __name__ == "__main__":
    sys.exit(main())
