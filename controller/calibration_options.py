"""The ECU's calibration options, shared by ``abs-ecu`` (controller/__main__.py) and ``abs-ecu-c``'s wrapper
(controller/ecu_c.py), so the two programs offer the same names, choices and defaults by construction.

Import-light on purpose: ``abs-ecu-c``'s wrapper must start without python-can or the runtime.
"""

from __future__ import annotations

import argparse

from controller.core.params import Road

#: the road calibrations by name (``Road.CUSTOM`` is a road the ECU is told about, never one it can be set to)
ROADS = {r.name.lower(): r for r in Road if r is not Road.CUSTOM}


def add_calibration_arguments(ap: argparse.ArgumentParser) -> None:
    """``--road``, ``--sensing``, ``--target``. The C program parses the same three itself;
    tests/test_ecu_c.py checks its choice tables against these."""
    ap.add_argument("--road", choices=["auto", *ROADS], default="auto",
                    help="road calibration (default auto: from the SIM_Control frame, else dry_asphalt)")
    ap.add_argument("--sensing", choices=("auto", "ideal", "realistic"), default="auto",
                    help="ideal = use SIM_Truth* frames (default auto: from SIM_Control)")
    ap.add_argument("--target", choices=("adaptive", "paper"), default="adaptive",
                    help="slip target: adaptive (default) estimates the friction peak per wheel; paper uses "
                         "the road calibration's target slip and refuses a custom road")
