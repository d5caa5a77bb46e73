"""Board checks from the command line: ``python -m tools.board {build,emulate,misra}``.

    python -m tools.board build [--road dry_asphalt] [--out out/board]   # core + amplifier images, checks
    python -m tools.board emulate [--road R] [--speed V] [--sensing S]   # instructions per step of a stop
    python -m tools.board misra                                          # cppcheck + MISRA C:2012

Exit status: 0 when every check holds, 1 when one fails (the reason is printed), 2 for bad input or a
missing tool (one line on stderr, as every command of the project: :mod:`common.cli`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from common import cli
from common.outputs import output_dir
from tools.board import misra, toolchain

PROG = "python -m tools.board"

STACK_LIMIT_BYTES = 256
INSTRUCTIONS_LIMIT = 3000


def _build(args: argparse.Namespace) -> int:
    from sim.offline import RunConfig
    from tools.board.core import build_core

    params = RunConfig(_surface(args.road), 20.0, sensing="realistic").controller_params()
    image = build_core(params, args.out)
    stack, chain = image.worst_stack()
    print(f"image        {image.elf}")
    print(f"core flash   {image.library_text_bytes()} B (whole image {image.image_text_bytes()} B)")
    print(f"worst stack  {stack} B: {' -> '.join(chain)}")
    bad = image.double_helpers() + image.forbidden_symbols()
    print(f"forbidden    {', '.join(bad) if bad else 'none (no __aeabi_d*, malloc/free, printf, errno)'}")
    amp_bad, amp_stack = _build_amp(args.out / "amp")
    return 1 if bad or amp_bad or stack > STACK_LIMIT_BYTES or amp_stack > STACK_LIMIT_BYTES else 0


def _build_amp(out: Path) -> tuple[list[str], int]:
    """The PIEZO_AMP node's image (firmware/board_amp.c): flash, stack and symbol checks, as for the core."""
    from tools.board.build import AMP_FIRMWARE, build

    image = build(AMP_FIRMWARE, out)
    stack, chain = image.worst_stack()
    bad = image.double_helpers() + image.forbidden_symbols()
    print(f"amp image    {image.elf}")
    print(f"amp flash    {image.library_text_bytes()} B of safety logic, ring, E2E, codec and tables "
          f"(whole image {image.image_text_bytes()} B)")
    print(f"amp stack    {stack} B: {' -> '.join(chain)}")
    print(f"amp forbid.  {', '.join(bad) if bad else 'none'}")
    return bad, stack


def _emulate(args: argparse.Namespace) -> int:
    from bench.common import percentile
    from tools.board.core import replay
    from tools.board.record import record_stop

    _surface(args.road)  # refused before the recording starts
    stop = record_stop(args.road, args.speed, sensing=args.sensing, seed=args.seed)
    with tempfile.TemporaryDirectory(prefix="board-") as tmp:
        res = replay(stop, Path(tmp))
    n = res.instructions
    print(f"{args.road} from {args.speed:g} m/s ({args.sensing}): {len(n)} periods, instructions per "
          f"abs_core_step min {min(n)} / median {percentile(n, 50):.0f} / p99 {percentile(n, 99):.0f} / "
          f"max {max(n)}")  # fmt: skip
    return 1 if max(n) > INSTRUCTIONS_LIMIT else 0


def _misra(_args: argparse.Namespace) -> int:
    findings = misra.run(misra.SOURCES, misra.INCLUDES, misra.DEFINES)
    for f in findings:
        print(f)
    listed = misra.read_deviations()
    print(f"{misra.version()}: {len(findings)} finding(s) outside the {len(listed)} listed deviations "
          f"({misra.SUPPRESSIONS.name})")
    return 1 if findings else 0


def _surface(road: str) -> object:
    from plant_sim.tyre import SurfaceError, get_surface

    try:
        return get_surface(road)
    except SurfaceError as exc:
        raise cli.UsageError(f"--road: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build the Cortex-M4F images (core, PIEZO_AMP node) and check them")
    b.add_argument("--road", default="dry_asphalt", help="calibration (built-in road name or .toml)")
    b.add_argument("--out", type=output_dir(), default=Path("out/board"), help="build directory")
    e = sub.add_parser("emulate", help="replay a recorded stop into the image in Unicorn")
    e.add_argument("--road", default="dry_asphalt")
    e.add_argument("--speed", type=cli.number(0.0, 70.0, lo_open=True, unit="m/s"), default=20.0,
                   help="initial speed, m/s")
    e.add_argument("--sensing", choices=("ideal", "realistic"), default="realistic")
    e.add_argument("--seed", type=cli.number(0, 2**32 - 1, integer=True), default=0)
    sub.add_parser("misra", help="cppcheck + MISRA C:2012 against the deviations list")
    return p


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return {"build": _build, "emulate": _emulate, "misra": _misra}[args.cmd](args)
    except toolchain.ToolMissingError as exc:
        raise cli.UsageError(str(exc)) from None


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
