"""``python -m ergosar``: the same command line as the ``ergosar`` console script."""

import sys

from ergosar.cli import main

sys.exit(main())
