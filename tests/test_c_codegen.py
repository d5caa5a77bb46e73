"""cantools generate_c_source + dbc/c/abs_e2e.c compile warning-free and produce the Python codec's bytes."""

from __future__ import annotations

import math
import random
import shutil
import subprocess
import sys
from array import array
from pathlib import Path

import pytest
from cantools.database.can.c_source import camel_to_snake_case

from dbc import DBC_PATH, load_database
from dbc.codec import Codec

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "dbc" / "c"
TEST_C = ROOT / "tests" / "c"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
GCC = shutil.which("gcc")

pytestmark = pytest.mark.skipif(GCC is None, reason="gcc not found on PATH; C port not checked")


def _dispatch_source(db_name: str) -> str:
    """pack_dispatch(): raw values -> generated <db>_<msg>_pack(), one case per DBC message."""
    db = load_database()
    out = [f'#include "{db_name}.h"', "#include <stddef.h>", "#include <stdint.h>", "#include <string.h>",
           "int pack_dispatch(uint32_t frame_id, const int64_t *raw, int n, uint8_t *out, size_t *len);",
           "int pack_dispatch(uint32_t frame_id, const int64_t *raw, int n, uint8_t *out, size_t *len)", "{",
           "    switch (frame_id) {"]
    for m in db.messages:
        snake = camel_to_snake_case(m.name)
        out.append(f"    case {m.frame_id}u: {{")
        out.append(f"        struct {db_name}_{snake}_t msg;")
        out.append("        memset(&msg, 0, sizeof(msg));")
        out.append(f"        if (n != {len(m.signals)}) {{ return -1; }}")
        for i, s in enumerate(m.signals):
            out.append(f"        msg.{camel_to_snake_case(s.name)} = raw[{i}];")
        out.append(f"        *len = {m.length}u;")
        out.append(f"        return {db_name}_{snake}_pack(out, &msg, {m.length}u);")
        out.append("    }")
    out += ["    default:", "        return -1;", "    }", "}", ""]
    return "\n".join(out)


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("cgen")
    subprocess.run([sys.executable, "-m", "cantools", "generate_c_source", str(DBC_PATH), "-o", str(tmp)],
                   check=True, capture_output=True, text=True)
    (tmp / "pack_dispatch.c").write_text(_dispatch_source("abs_piezo"))
    for exe, sources in (("pack", [tmp / "abs_piezo.c", tmp / "pack_dispatch.c", TEST_C / "pack_main.c"]),
                         ("vectors", [TEST_C / "test_e2e_vectors.c"])):
        cmd = [GCC, *CFLAGS, "-I", str(tmp), "-I", str(C_DIR), *map(str, sources), str(C_DIR / "abs_e2e.c"),
               "-o", str(tmp / exe)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    return tmp


def test_c_e2e_vectors(build: Path) -> None:
    res = subprocess.run([str(build / "vectors")], capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stdout
    assert "all e2e vectors passed" in res.stdout


def test_generated_c_matches_python_codec(build: Path) -> None:
    codec = Codec(load_database())
    rng = random.Random(3)
    lines, expected = [], []
    for mc in codec.messages:
        for _ in range(40):
            values = array("d", mc.values)
            for i, s in enumerate(mc.signals):
                lo = math.ceil((s.minimum - s.offset) / s.scale - 1e-9)
                hi = math.floor((s.maximum - s.offset) / s.scale + 1e-9)
                raw = rng.randint(lo, hi)
                values[i] = math.nan if s.sna_raw is not None and rng.random() < 0.1 else s.raw_to_phys(raw)
            buf = bytearray(mc.length)
            if mc.pack_protected is not None:
                mc.pack_protected(values, buf)
            else:
                mc.pack(values, buf)
            # Raw ints of exactly those bytes (what the board's application would put in the struct).
            raws = load_database().get_message_by_name(mc.name).decode(bytes(buf), scaling=False,
                                                                       decode_choices=False)
            raw_list = [int(raws[n]) for n in mc.signal_names]
            data_id = mc.e2e_data_id if mc.e2e_data_id is not None else -1
            if data_id >= 0:
                raw_list[0] = 0  # the C side computes the CRC itself
            lines.append(" ".join(map(str, [mc.frame_id, data_id, len(raw_list), *raw_list])))
            expected.append(bytes(buf).hex())
    res = subprocess.run([str(build / "pack")], input="\n".join(lines) + "\n", capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == expected
