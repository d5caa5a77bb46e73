"""Codec speed vs cantools: ``python -m bench.codec [--json PATH] [--frames N] [--backend B]``.

For every E2E-protected message: ``pack_protected`` (pack + counter + CRC) against cantools ``encode`` and
``unpack`` (DLC + CRC + counter check + decode into a preallocated array) against cantools ``decode``, in the
same process on the same frames. cantools does no E2E, so ``cantools_decode_e2e_us`` also reports cantools
``decode`` plus :meth:`dbc.e2e.P11Receiver.check` (what a cantools-based receiver would really spend).
Times are microseconds per frame, best of ``--repeat`` runs (less scheduler noise on a shared machine).

The top-level figures are for ``--backend`` (default: the codec's default, i.e. the compiled backend where
it is built). When that is the C backend, ``python_backend`` reports the pure-Python fallback in the same
run, so the JSON shows what a machine without a compiler gets.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from array import array
from collections.abc import Callable
from typing import Any

from bench.common import write_json
from common import cli
from common.outputs import output_file
from dbc import codec as codec_mod
from dbc import e2e, load_database
from dbc.codec import Codec, MessageCodec

TARGET_RATIO = 10.0  # issue 3 goal


def _best_us(fn: Callable[[], None], loops: int, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        for _ in range(loops):
            fn()
        best = min(best, (time.perf_counter_ns() - t0) / loops / 1000.0)
    return best


def bench_message(mc: MessageCodec, frames: int, repeat: int) -> dict[str, Any]:
    """Time one protected message; returns per-frame microseconds."""
    msg = load_database().get_message_by_name(mc.name)
    assert mc.pack_protected is not None and mc.rx is not None
    values = array("d", mc.values)
    buf = bytearray(mc.length)
    ring = []  # 15 consecutive frames so that every unpack takes the accepted (OK) path
    for _ in range(15):
        mc.pack_protected(values, buf)
        ring.append(bytes(buf))
    out = array("d", values)
    signals = msg.decode(ring[0])
    length = mc.length
    pack_protected, unpack = mc.pack_protected, mc.unpack
    rx = e2e.P11Receiver(mc.e2e_data_id or 0, length)

    def ours_pack() -> None:
        for _ in ring:
            pack_protected(values, buf)

    def ours_unpack() -> None:
        for f in ring:
            unpack(f, length, out)

    def ct_encode() -> None:
        for _ in ring:
            msg.encode(signals)

    def ct_decode() -> None:
        for f in ring:
            msg.decode(f)

    def ct_decode_e2e() -> None:
        for f in ring:
            if e2e.status_accepted(rx.check(f, length)):
                msg.decode(f)

    loops = max(1, frames // len(ring))
    n = len(ring)
    mc.rx.reset()
    res = {
        "name": mc.name,
        "signals": len(mc.signals),
        "pack_us": _best_us(ours_pack, loops, repeat) / n,
        "unpack_us": _best_us(ours_unpack, loops, repeat) / n,
        "cantools_encode_us": _best_us(ct_encode, max(1, loops // 4), repeat) / n,
        "cantools_decode_us": _best_us(ct_decode, max(1, loops // 4), repeat) / n,
        "cantools_decode_e2e_us": _best_us(ct_decode_e2e, max(1, loops // 4), repeat) / n,
    }
    assert mc.rx.status == e2e.E2EStatus.OK, "the benchmark must time the accepted path"
    res["pack_ratio"] = res["cantools_encode_us"] / res["pack_us"]
    res["unpack_ratio"] = res["cantools_decode_us"] / res["unpack_us"]
    return res


def run(frames: int, repeat: int, backend: str | None = None) -> dict[str, Any]:
    """Benchmark all protected messages; averages are over messages (each message weighted equally)."""
    codec = Codec(load_database(), backend=backend)
    result = _run_codec(codec, frames, repeat)
    result["backend"] = codec.backend
    result["backend_reason"] = (codec_mod.BACKEND_REASON if backend is None
                                else f"requested with --backend {backend}")
    if codec.backend == "c":
        py = _run_codec(Codec(load_database(), backend="python"), frames, repeat)
        result["python_backend"] = {k: py[k] for k in ("pack_us", "unpack_us", "cantools_encode_us",
                                                       "cantools_decode_us", "pack_ratio", "unpack_ratio")}
    return result


def _run_codec(codec: Codec, frames: int, repeat: int) -> dict[str, Any]:
    rows = [bench_message(m, frames, repeat) for m in codec.messages if m.pack_protected is not None]

    def mean(key: str) -> float:
        return sum(r[key] for r in rows) / len(rows)

    result: dict[str, Any] = {k: mean(k) for k in ("pack_us", "unpack_us", "cantools_encode_us",
                                                   "cantools_decode_us", "cantools_decode_e2e_us")}
    result["pack_ratio"] = result["cantools_encode_us"] / result["pack_us"]
    result["unpack_ratio"] = result["cantools_decode_us"] / result["unpack_us"]
    result["unpack_ratio_vs_cantools_with_e2e"] = result["cantools_decode_e2e_us"] / result["unpack_us"]
    result["target_ratio"] = TARGET_RATIO
    result["frames"] = frames
    result["python"] = sys.version.split()[0]
    result["messages"] = rows
    return result


def format_table(result: dict[str, Any]) -> str:
    """Readable per-message table plus the averages."""
    head = (f"{'message':22s} {'sig':>3s} {'pack':>6s} {'encode':>7s} {'x':>5s} "
            f"{'unpack':>7s} {'decode':>7s} {'x':>5s} {'dec+e2e':>7s}")
    lines = [head, "-" * len(head)]
    for r in [*result["messages"], {"name": "average", "signals": 0, **result}]:
        lines.append(f"{r['name']:22s} {r['signals'] or '':>3} {r['pack_us']:6.2f} "
                     f"{r['cantools_encode_us']:7.2f} {r['pack_ratio']:5.1f} {r['unpack_us']:7.2f} "
                     f"{r['cantools_decode_us']:7.2f} {r['unpack_ratio']:5.1f} "
                     f"{r['cantools_decode_e2e_us']:7.2f}")
    lines.append(f"(us per frame, {result['backend']} backend: {result['backend_reason']}; goal >= "
                 f"{TARGET_RATIO:.0f}x; unpack vs cantools decode + e2e check: "
                 f"{result['unpack_ratio_vs_cantools_with_e2e']:.1f}x)")
    py = result.get("python_backend")
    if py:
        lines.append(f"pure-Python fallback in the same run: pack {py['pack_us']:.2f} us "
                     f"({py['pack_ratio']:.1f}x), unpack {py['unpack_us']:.2f} us "
                     f"({py['unpack_ratio']:.1f}x)")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m bench.codec", description=__doc__.splitlines()[0])
    p.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    p.add_argument("--frames", type=cli.number(15, 10**8, integer=True), default=15_000,
                   help="frames per timing run and message (>= 15, one counter cycle)")
    p.add_argument("--repeat", type=cli.number(1, 1000, integer=True), default=3,
                   help="timing runs per measurement (best is kept)")
    p.add_argument("--backend", choices=("auto", "c", "python"), default=None,
                   help=f"codec backend to time (default: ${codec_mod.BACKEND_ENV} or auto)")
    return p


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    try:
        codec_mod.resolve_backend(args.backend)  # an unbuilt or unknown backend: one line, exit 2
    except (ValueError, RuntimeError) as exc:
        raise cli.UsageError(str(exc)) from None
    gc.disable()  # as in the real-time processes; keeps collector pauses out of the numbers
    try:
        result = run(args.frames, args.repeat, args.backend)
    finally:
        gc.enable()
    print(format_table(result))
    write_json(args.json, result)
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.codec")


if __name__ == "__main__":
    sys.exit(main())
