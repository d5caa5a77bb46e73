"""Write the board's ``const`` calibration header from the Python calibration (the one source of truth).

    python -m controller.core.gen_params --road dry_asphalt [--sensing realistic] [--period-s 0.001]
        [-o controller/core/c/abs_core_params.h]

The header defines ``ABS_CORE_PARAMS``, a ``static const abs_core_params_t`` (controller/core/c/abs_core.h)
holding exactly the values :func:`controller.core.backend.param_values` gives the host extension, written
as C99 hexadecimal floating literals so that no decimal rounding happens on the way: the double build reads
the Python doubles bit for bit, the float build (``ABS_CORE_REAL_FLOAT``) their round-to-nearest float
values, the same bits the host float32 extension stores. Include it in the one C file that calls
``abs_core_step`` (a ``static const`` object in every file that includes it would be an unused copy).
tests/test_gen_params.py compiles it in both builds and compares every field with Python.

The default calibration's header is kept in the tree (controller/core/c/abs_core_params.h, dry asphalt,
realistic sensing, 1 kHz) for the board build; the test checks it is current.
"""

from __future__ import annotations

import argparse
import math
import struct
import sys
from dataclasses import replace
from pathlib import Path

from controller.core.backend import INT_FIELDS, PARAM_FIELDS, param_values
from controller.core.params import ROAD_CALIBRATIONS, ControllerParams, Road

DEFAULT_HEADER = Path(__file__).resolve().parent / "c" / "abs_core_params.h"
ROAD_NAMES = {r.name.lower(): r for r in ROAD_CALIBRATIONS}


def calibration(road: str = "dry_asphalt", sensing: str = "realistic", period_s: float = 1.0e-3
                ) -> ControllerParams:
    """The :class:`ControllerParams` the header is written for (as :class:`controller.node.EcuConfig`)."""
    if road not in ROAD_NAMES:
        raise ValueError(f"road must be one of {', '.join(ROAD_NAMES)}, got {road!r}")
    if sensing not in ("ideal", "realistic"):
        raise ValueError(f"sensing must be 'ideal' or 'realistic', got {sensing!r}")
    return replace(ControllerParams(period_s=period_s).for_road(Road(ROAD_NAMES[road])),
                   ideal_sensing=sensing == "ideal")


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _hex(x: float) -> str:
    """Shortest exact C99 hexadecimal literal of ``x`` (``float.hex`` without trailing zero digits)."""
    mant, _, exp = float.hex(x).partition("p")
    whole, _, frac = mant.partition(".")
    return f"{whole}.{frac.rstrip('0') or '0'}p{exp}"


def _literal(name: str, value: float | int, real_float: bool) -> str:
    if name in INT_FIELDS:
        return f"{int(value)}u"
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value}: a calibration constant must be finite")
    if real_float:
        return _hex(_f32(float(value))) + "f"
    return _hex(float(value))


def _initializer(p: ControllerParams, real_float: bool, indent: str) -> list[str]:
    """``{ .a = x, .road = { ... }, ... }`` lines in PARAM_FIELDS order (struct order)."""
    lines = [f"{indent}static const abs_core_params_t ABS_CORE_PARAMS = {{"]
    group = ""
    for name, value in zip(PARAM_FIELDS, param_values(p), strict=True):
        head, _, leaf = name.rpartition(".")
        if head != group:
            if group:
                lines.append(f"{indent}    }},")
            if head:
                lines.append(f"{indent}    .{head} = {{")
            group = head
        pad = "        " if head else "    "
        lines.append(f"{indent}{pad}.{leaf} = {_literal(name, value, real_float)},")
    if group:
        lines.append(f"{indent}    }},")
    lines.append(f"{indent}}};")
    return lines


def render(p: ControllerParams, command: str) -> str:
    """The header text for ``p`` (``command``: how it was generated, written into its comment)."""
    road = next((r.name.lower() for r, c in ROAD_CALIBRATIONS.items() if c == p.road), "custom")
    out = [
        "/*",
        " * abs_core_params.h - calibration of the core (abs_core_params_t). GENERATED, do not edit:",
        f" * {command}",
        " *",
        " * From controller.core.params.ControllerParams (the one source of truth) through",
        " * controller.core.backend.param_values: hexadecimal literals, exact for real_t = double,",
        " * rounded to nearest for real_t = float (ABS_CORE_REAL_FLOAT): the values the host builds hold.",
        f" * Road {road}, target slip {p.road.target_slip}, {'ideal' if p.ideal_sensing else 'realistic'} "
        f"sensing, period {p.period_s * 1e3:g} ms.",
        " * Include in the one C file that calls abs_core_step().",
        " */",
        "#ifndef ABS_CORE_PARAMS_H",
        "#define ABS_CORE_PARAMS_H",
        "",
        '#include "abs_core.h"',
        "",
        "#if ABS_CORE_REAL_IS_FLOAT",
        *_initializer(p, True, ""),
        "#else",
        *_initializer(p, False, ""),
        "#endif",
        "",
        "#endif /* ABS_CORE_PARAMS_H */",
        "",
    ]
    return "\n".join(out)


def command_line(road: str, sensing: str, period_s: float) -> str:
    return f"python -m controller.core.gen_params --road {road} --sensing {sensing} --period-s {period_s:g}"


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    ap = argparse.ArgumentParser(prog="python -m controller.core.gen_params",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--road", default="dry_asphalt", choices=sorted(ROAD_NAMES))
    ap.add_argument("--sensing", default="realistic", choices=("ideal", "realistic"))
    ap.add_argument("--period-s", type=float, default=1.0e-3, help="control period (default 0.001 s)")
    ap.add_argument("-o", "--output", type=Path, default=None, help="header to write (default: stdout)")
    args = ap.parse_args(argv)
    try:
        p = calibration(args.road, args.sensing, args.period_s)
    except ValueError as exc:
        print(f"gen_params: {exc}", file=sys.stderr)
        return 2
    text = render(p, command_line(args.road, args.sensing, args.period_s))
    if args.output is None:
        sys.stdout.write(text)
    else:
        tmp = args.output.with_name(args.output.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
