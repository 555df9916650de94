"""``python -m dobcert`` runs the same command line as the ``dobcert`` script."""

import sys

from dobcert.cli import main

if __name__ == "__main__":
    sys.exit(main())
