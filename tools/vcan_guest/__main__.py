"""``python -m tools.vcan_guest``."""

from __future__ import annotations

import sys

from tools.vcan_guest.cli import main

if __name__ == "__main__":
    sys.exit(main())
