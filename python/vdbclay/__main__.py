"""python -m vdbclay: the command line (vdbclay.cli)."""

import sys

from .cli import main

sys.exit(main())
