"""``python -m krasovskii``: the command line."""

import sys

from ._interface.cli import main

sys.exit(main())
