"""The core in C: host parity, float32 closed-loop error, the board build: ``python -m bench.c_core``.

    python -m bench.c_core [--json PATH] [--quick]

Host (the compiled extensions of :mod:`controller.core.backend`), on the 18 paper runs (3 roads x 10/20/30
m/s, ideal and realistic sensing) through :func:`sim.offline.run`:

* ``double_bit_identical_runs``: runs in which the double build (``c``) reproduces every recorded series
  of the Python reference bit for bit (commands, estimates, and so the whole plant trajectory);
* ``float32_max_distance_rel`` / ``float32_max_slip_rms_abs``: the float32 build (``c_f32``, the board's
  arithmetic) against the reference: worst relative stopping-distance difference, worst absolute slip-RMS
  difference of any wheel (goals 0.1 % and 5e-4, issue 11).

Board (Cortex-M4F, ``arm-none-eabi-gcc -O2``, ``real_t`` = float; :mod:`tools.board`):

* ``m4f_text_bytes``: flash of the core (code + constants of abs_core.o and abs_expf.o kept in the link);
* ``m4f_stack_bytes``: worst stack of ``abs_core_step`` along its call graph (``-fstack-usage``);
* ``m4f_instructions_per_step_median`` / ``_max``: instructions executed by ``abs_core_step`` (4 wheels)
  in the Unicorn emulator, over every period of recorded stops (realistic sensing, the Python core in the
  loop) replayed into the board build (goal <= 3000: under 2 % of a 1 ms period at 168 MHz);
* ``m4f_fp_divides_per_step_max``: how many of those instructions were ``vdiv.f32``/``vsqrt.f32`` (14
  cycles each on the M4, where most others take 1), the part of the cycle count the instructions hide;
* ``m4f_double_helpers``: software double-precision helpers in the linked image (must be empty);
* ``m4f_host_f32_identical_periods`` of ``m4f_periods``: periods in which the emulated board and the host
  float32 extension produce the same output bits on the same inputs.

The whole ECU node on the board (controller/c, :mod:`tools.board.node`: the integrated board's image, one
per road with ``abs-ecu``'s calibration of that road, realistic sensing; the plant frames of the road's
recorded stop from 20 m/s, closed over the Python ECU, fed period by period):

* ``m4f_node_instructions_per_cycle_max`` / ``_median``: one period = that period's frames through the CAN
  RX ISR + ``abs_node_tick`` (drain, E2E and receive state machine, monitors, supervision, core step,
  encode, transmit, piezo outputs, watchdog); goal <= 20,000 (12 % of 1 ms at 168 MHz);
* ``m4f_node_text_bytes``: flash of the node's library in the link (node, shell, safety, core, codec and
  tables, E2E, ring; goal <= 32 KiB); ``m4f_node_static_ram_bytes``: its ``.data`` + ``.bss`` (the one
  static node of abs_node_board.c, its receive ring and calibration; goal <= 8 KiB);
* ``m4f_node_stack_bytes``: worst stack of ``abs_node_tick`` along its call graph (``-fstack-usage``, and
  the libgcc helpers it reaches bounded from their disassembly; goal <= 1 KiB), ``_chain`` its deepest
  chain; ``m4f_node_stack_high_water_bytes``: the painted stack's high water over every period in the
  emulator; ``m4f_node_rx_isr_stack_bytes``: the RX ISR's static bound.

Exit status 2 with a one-line reason where the extensions are not built or a board tool is missing.
"""

from __future__ import annotations

import argparse
import struct
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.common import format_goals, goal_row, machine, percentile, write_json
from bench.paper import ROADS, SPEEDS_MPS
from common import cli
from common.outputs import output_file
from controller.core import backend
from plant_sim.tyre import get_surface
from sim.offline import SERIES, RunConfig, RunResult, run
from tools.board import toolchain
from tools.board.record import OUTPUT_FIELDS, Snapshot, apply, record_stop, snapshot

DISTANCE_REL_GOAL = 1e-3
SLIP_RMS_GOAL = 5e-4
INSTRUCTIONS_GOAL = 3000
STACK_GOAL_BYTES = 256
NODE_INSTRUCTIONS_GOAL = 20_000
NODE_TEXT_GOAL_BYTES = 32 * 1024
NODE_RAM_GOAL_BYTES = 8 * 1024
NODE_STACK_GOAL_BYTES = 1024
SENSINGS = ("ideal", "realistic")
BOARD_SPEED_MPS = 20.0


def _same_bits(a: RunResult, b: RunResult) -> bool:
    """Every recorded series of two runs equal bit for bit (NaN payloads included)."""
    return all(a.series[k].shape == b.series[k].shape and a.series[k].tobytes() == b.series[k].tobytes()
               for k in SERIES)


def host_parity(roads: tuple[str, ...], speeds: tuple[float, ...]) -> dict[str, Any]:
    """Python reference vs the double and float32 C builds, closed loop, on roads x speeds x sensings."""
    for name in ("c", "c_f32"):
        backend.resolve_backend(name)  # RuntimeError with the reason where it is not built
    rows = []
    for road in roads:
        surface = get_surface(road)
        for v0 in speeds:
            for sensing in SENSINGS:
                res = {
                    name: run(RunConfig(surface, v0, sensing=sensing, seed=0, core_backend=name))
                    for name in ("python", "c", "c_f32")
                }
                ref, f32 = res["python"], res["c_f32"]
                d_ref = ref.stop_distance_m
                rows.append({
                    "road": road, "v0_mps": v0, "sensing": sensing,
                    "double_bit_identical": _same_bits(ref, res["c"]),
                    "distance_m": d_ref,
                    "float32_distance_m": f32.stop_distance_m,
                    "float32_distance_rel": abs(f32.stop_distance_m - d_ref) / d_ref,
                    "float32_slip_rms_abs": max(abs(a - b)
                                                for a, b in zip(f32.slip_rms, ref.slip_rms, strict=True)),
                })  # fmt: skip
    return {
        "runs": len(rows),
        "double_bit_identical_runs": sum(r["double_bit_identical"] for r in rows),
        "float32_max_distance_rel": max(r["float32_distance_rel"] for r in rows),
        "float32_max_slip_rms_abs": max(r["float32_slip_rms_abs"] for r in rows),
        "per_run": rows,
    }


def _bits(snap: Snapshot) -> bytes:
    return b"".join(
        struct.pack(f"<{len(snap[name])}{kind}", *snap[name]) for name, kind, _ in OUTPUT_FIELDS
    )


def board(roads: tuple[str, ...], speed_mps: float, max_periods: int | None,
          node_speed_mps: float = BOARD_SPEED_MPS) -> dict[str, Any]:
    """Board build of the core: size, stack, and emulated instructions over recorded stops."""
    toolchain.check_board_tools()
    toolchain.check_unicorn()
    from tools.board.core import CoreBoard, build_core

    f32 = backend.core("c_f32") if backend.available("c_f32") else None
    counts: list[int] = []
    divides: list[int] = []
    per_stop = []
    identical = periods = 0
    image = None
    with tempfile.TemporaryDirectory(prefix="bench-c-core-") as tmp:
        for road in roads:
            stop = record_stop(road, speed_mps, sensing="realistic", seed=0, max_periods=max_periods)
            image = build_core(stop.params, Path(tmp) / road)
            emu = CoreBoard(image)
            if f32 is not None:
                p, st, inp, out = f32.params(stop.params), f32.State(), f32.Inputs(), f32.Outputs()
            stop_counts = []
            for snap in stop.inputs:
                arm, n = emu.step(snap)
                stop_counts.append(n)
                divides.append(emu.divides)
                if f32 is not None:
                    apply(snap, inp)
                    f32.step(p, st, inp, out)
                    identical += _bits(arm) == _bits(snapshot(out, OUTPUT_FIELDS))
                periods += 1
            counts += stop_counts
            per_stop.append({
                "road": road, "v0_mps": speed_mps, "periods": len(stop_counts),
                "instructions_median": percentile(stop_counts, 50), "instructions_max": max(stop_counts),
            })  # fmt: skip
        assert image is not None
        stack, chain = image.worst_stack()
        res = {
            "m4f_text_bytes": image.library_text_bytes(),
            "m4f_image_text_bytes": image.image_text_bytes(),
            "m4f_stack_bytes": stack,
            "m4f_stack_chain": list(chain),
            "m4f_instructions_per_step_median": percentile(counts, 50),
            "m4f_instructions_per_step_max": max(counts),
            "m4f_instructions_per_step_min": min(counts),
            "m4f_fp_divides_per_step_max": max(divides),
            "m4f_double_helpers": image.double_helpers(),
            "m4f_forbidden_symbols": image.forbidden_symbols(),
            "m4f_periods": periods,
            "m4f_host_f32_identical_periods": identical if f32 is not None else None,
            "m4f_stops": per_stop,
        }
    from tools.board import node

    res.update(node.metrics(roads, node_speed_mps))
    return res


def build_parser() -> argparse.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m bench.c_core", description=__doc__.splitlines()[0])
    p.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    p.add_argument("--quick", action="store_true",
                   help="2 host runs (dry asphalt, 10 m/s), one 1500-period board replay of the core and "
                        "one of the node (a 10 m/s stop)")  # fmt: skip
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (see the module docstring); a missing toolchain or bad input: one line, exit 2."""
    return cli.run(lambda: _main(argv), "python -m bench.c_core")


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    roads, speeds = (("dry_asphalt",), (10.0,)) if args.quick else (ROADS, SPEEDS_MPS)
    t0 = time.perf_counter()
    try:
        host = host_parity(roads, speeds)
        brd = board(roads, BOARD_SPEED_MPS, 1500 if args.quick else None,
                    node_speed_mps=10.0 if args.quick else BOARD_SPEED_MPS)
    except (RuntimeError, toolchain.ToolMissingError) as exc:
        raise cli.UsageError(str(exc)) from None
    result: dict[str, Any] = {
        "benchmark": "c_core",
        "machine": machine(),
        "quick": args.quick,
        **{k: host[k] for k in ("runs", "double_bit_identical_runs", "float32_max_distance_rel",
                                "float32_max_slip_rms_abs")},
        **brd,
        "per_run": host["per_run"],
        "wall_s": time.perf_counter() - t0,
    }  # fmt: skip
    result["goals"] = [
        goal_row("double build bit-identical runs", host["double_bit_identical_runs"], host["runs"], "runs",
                 True),
        goal_row("float32 stopping distance, worst", 100.0 * host["float32_max_distance_rel"],
                 100.0 * DISTANCE_REL_GOAL, "%", False),
        goal_row("float32 slip RMS, worst", host["float32_max_slip_rms_abs"], SLIP_RMS_GOAL, "", False),
        goal_row("M4F instructions per step, median", brd["m4f_instructions_per_step_median"],
                 INSTRUCTIONS_GOAL, "instr", False),
        goal_row("M4F instructions per step, max", brd["m4f_instructions_per_step_max"], INSTRUCTIONS_GOAL,
                 "instr", False),
        goal_row("M4F worst stack", brd["m4f_stack_bytes"], STACK_GOAL_BYTES, "B", False),
        goal_row("M4F double helpers in the image", len(brd["m4f_double_helpers"]), 0, "", False),
        goal_row("M4F node instructions per period, max", brd["m4f_node_instructions_per_cycle_max"],
                 NODE_INSTRUCTIONS_GOAL, "instr", False),
        goal_row("M4F node flash", brd["m4f_node_text_bytes"], NODE_TEXT_GOAL_BYTES, "B", False),
        goal_row("M4F node static RAM", brd["m4f_node_static_ram_bytes"], NODE_RAM_GOAL_BYTES, "B", False),
        goal_row("M4F node worst stack", brd["m4f_node_stack_bytes"], NODE_STACK_GOAL_BYTES, "B", False),
        goal_row("M4F node double helpers in the image", len(brd["m4f_node_double_helpers"]), 0, "", False),
    ]  # fmt: skip
    write_json(args.json, result)
    print(f"host: {host['double_bit_identical_runs']}/{host['runs']} runs bit-identical in double; float32 "
          f"distance within {100 * host['float32_max_distance_rel']:.4f} %, slip RMS within "
          f"{host['float32_max_slip_rms_abs']:.2e}")
    print(f"M4F: {brd['m4f_text_bytes']} B flash (core), {brd['m4f_stack_bytes']} B stack, instructions per "
          f"step median {brd['m4f_instructions_per_step_median']:.0f} / max "
          f"{brd['m4f_instructions_per_step_max']} over {brd['m4f_periods']} periods; board == host float32 "
          f"in {brd['m4f_host_f32_identical_periods']} periods")
    print(f"M4F node: {brd['m4f_node_text_bytes']} B flash, {brd['m4f_node_static_ram_bytes']} B static RAM, "
          f"{brd['m4f_node_stack_bytes']} B stack, instructions per period median "
          f"{brd['m4f_node_instructions_per_cycle_median']} / max "
          f"{brd['m4f_node_instructions_per_cycle_max']} over {brd['m4f_node_periods']} periods")
    print(format_goals(result["goals"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
