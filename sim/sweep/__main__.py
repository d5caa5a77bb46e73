"""``python -m sim.sweep``: same as ``abs-sweep``."""

import sys

from sim.sweep.cli import main

sys.exit(main())
