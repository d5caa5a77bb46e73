"""Generate the board codec's const tables (dbc/c/abs_piezo_tables.{h,c}) from the DBC.

    python -m dbc.gen_c_tables              # rewrite dbc/c/abs_piezo_tables.h and .c
    python -m dbc.gen_c_tables --check      # exit 1 if the files in the tree are not what it would write

One row per signal, from the same :class:`dbc.codec.SignalSpec` the Python codec and ``dbc/_ccodec.c`` are
generated from (:meth:`~dbc.codec.SignalSpec.c_layout`: clamp codes, NaN code, SNA code, conversion case),
so nothing is typed by hand.  Reals are C99 hexadecimal literals, exact for ``abs_codec_real_t`` = double
and rounded to nearest for float (``ABS_CODEC_REAL(d, f)`` picks one).  Per message: an
``abs_codec_message_t`` named ``abs_piezo_<message>`` and index macros ``ABS_PIEZO_<MESSAGE>_<SIGNAL>``
into its values array.  tests/test_board_codec.py checks the files are current and that the C codec over
them packs and unpacks like the Python codec.
"""

from __future__ import annotations

import argparse
import re
import struct
import sys
from pathlib import Path

from common.outputs import atomic_write_text
from dbc import DBC_PATH
from dbc.codec import Codec, SignalSpec

C_DIR = Path(__file__).resolve().parent / "c"
HEADER = C_DIR / "abs_piezo_tables.h"
SOURCE = C_DIR / "abs_piezo_tables.c"
COMMAND = "python -m dbc.gen_c_tables"
RAW_LIMIT = 1 << 30  # abs_codec.c rounds through int32_t: raw codes must stay well inside it


class TableError(ValueError):
    """A DBC signal the board codec cannot represent (the generator refuses it by name)."""


def _hex(x: float) -> str:
    mant, _, exp = float.hex(x).partition("p")
    whole, _, frac = mant.partition(".")
    return f"{whole}.{frac.rstrip('0') or '0'}p{exp}"


def _real(x: float) -> str:
    f32 = struct.unpack("<f", struct.pack("<f", x))[0]
    return f"ABS_CODEC_REAL({_hex(x)}, {_hex(f32)}f)"


def _ident(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z]", "_", name).upper()


def _check(msg: str, spec: SignalSpec) -> None:
    where = f"{msg}.{spec.name}"
    if spec.length > 32:
        raise TableError(f"{where}: {spec.length}-bit signal; the board codec takes at most 32 bits")
    raw_min, raw_max = spec.raw_limits
    for x in (spec.minimum, spec.maximum):
        q = x if spec.phys_kind == 0 else (x - spec.offset) / spec.scale
        if not abs(q) < RAW_LIMIT:
            raise TableError(f"{where}: physical limit {x} is raw {q:g}, beyond +-2^30")
    if not (abs(raw_min) < RAW_LIMIT and abs(raw_max) < RAW_LIMIT):
        raise TableError(f"{where}: raw limits {raw_min}..{raw_max} beyond +-2^30")


def _signal_row(msg: str, spec: SignalSpec) -> str:
    _check(msg, spec)
    start, length, signed, kind, scale, offset, minimum, maximum, (min_b, max_b, nan_b), sna = spec.c_layout()
    sign = (1 << (length - 1)) if signed else 0
    fields = [
        f".scale = {_real(scale)}", f".offset = {_real(offset)}",
        f".minimum = {_real(minimum)}", f".maximum = {_real(maximum)}",
        f".mask = {spec.mask:#x}u", f".sign = {sign:#x}u",
        f".min_bits = {min_b:#x}u", f".max_bits = {max_b:#x}u", f".nan_bits = {nan_b:#x}u",
        f".sna_bits = {(sna if sna is not None else 0):#x}u",
        f".start = {start}u", f".kind = {kind}u", f".has_sna = {'true' if sna is not None else 'false'}",
    ]
    return f"    {{ /* {spec.name} [{spec.unit}] */\n        " + ",\n        ".join(fields) + "},"


def render(codec: Codec) -> tuple[str, str]:
    """``(header, source)`` text for every message of ``codec``'s database."""
    names = [m.name for m in codec.db.messages]
    head = [
        "/*",
        f" * abs_piezo_tables.h - board codec tables of {DBC_PATH.name}. GENERATED, do not edit: {COMMAND}",
        " *",
        " * One abs_codec_message_t per message (dbc/c/abs_codec.h) and the index of each signal in its",
        " * values array. Build with abs_codec.c (and abs_e2e.c for protected messages).",
        " */",
        "#ifndef ABS_PIEZO_TABLES_H",
        "#define ABS_PIEZO_TABLES_H",
        "",
        '#include "abs_codec.h"',
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
    ]
    src = [
        "/*",
        f" * abs_piezo_tables.c - board codec tables of {DBC_PATH.name}. GENERATED, do not edit: {COMMAND}",
        " */",
        '#include "abs_piezo_tables.h"',
        "",
    ]
    for name in names:
        m = codec.message(name)
        ident = _ident(name)
        var = f"abs_piezo_{name.lower()}"
        e2e = f", E2E P11 Data ID 0x{m.e2e_data_id:03X}" if m.e2e_data_id is not None else ""
        head.append(f"/* {name}: 0x{m.frame_id:03X}, {m.length} bytes, {len(m.signals)} signals{e2e} */")
        head.append(f"extern const abs_codec_message_t {var};")
        head.append(f"#define ABS_PIEZO_{ident}_N_SIGNALS ({len(m.signals)}u)")
        for spec in m.signals:
            head.append(f"#define ABS_PIEZO_{ident}_{_ident(spec.name)} ({spec.index}u)")
        head.append("")
        src.append(f"static const abs_codec_signal_t {var}_signals[{len(m.signals)}] = {{")
        src += [_signal_row(name, spec) for spec in m.signals]
        src.append("};")
        src.append("")
        src.append(f"const abs_codec_message_t {var} = {{")
        src.append(f"    .frame_id = {m.frame_id:#x}u, .length = {m.length}u, "
                   f".n_signals = {len(m.signals)}u,")
        src.append(f"    .protected_e2e = {'true' if m.e2e_data_id is not None else 'false'}, "
                   f".e2e_data_id = {(m.e2e_data_id or 0):#x}u,")
        src.append(f"    .signals = {var}_signals,")
        src.append("};")
        src.append("")
    head += ["", "#ifdef __cplusplus", "}", "#endif", "", "#endif /* ABS_PIEZO_TABLES_H */", ""]
    return "\n".join(head), "\n".join(src)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the tables in the tree are not current")
    args = ap.parse_args(argv)
    try:
        header, source = render(Codec.from_path())
    except TableError as exc:
        print(f"gen_c_tables: {exc}", file=sys.stderr)
        return 2
    if args.check:
        stale = [p.name for p, t in ((HEADER, header), (SOURCE, source))
                 if not p.exists() or p.read_text() != t]
        if stale:
            print(f"gen_c_tables: {', '.join(stale)} not current; run {COMMAND}", file=sys.stderr)
            return 1
        return 0
    atomic_write_text(HEADER, header)
    atomic_write_text(SOURCE, source)
    return 0


if __name__ == "__main__":
    sys.exit(main())
