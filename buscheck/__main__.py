"""``python -m buscheck`` = ``abs-buscheck``."""

import sys

from buscheck.cli import main

sys.exit(main())
