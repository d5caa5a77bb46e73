"""Coverage-guided fuzz of the receive decoder with atheris (optional: ``pip install atheris``).

``python -m bench.atheris_decoder -atheris_runs=200000`` (libFuzzer flags pass through).  Input bytes:
byte 0..1 = frame ID (11 bit), byte 2 = DLC (mod 9), the rest = payload; each input goes through the
generated codec of every message (``unpack``) and through the ECU shell + supervisor + one period.
Any exception is a finding (atheris stops and prints the input).
"""

from __future__ import annotations

import sys

import atheris

with atheris.instrument_imports():
    from controller.node import EcuConfig, EcuNode
    from dbc.codec import Codec

CODEC = Codec.from_path()
NODE = EcuNode(EcuConfig(), Codec.from_path())
K = [0]


def test_one_input(data: bytes) -> None:
    if len(data) < 3:
        return
    fid = int.from_bytes(data[:2], "little") & 0x7FF
    dlc = data[2] % 9
    payload = (data[3:] + bytes(8))[:dlc]
    for m in CODEC.messages:
        m.unpack(payload, dlc, m.values)
    NODE.on_frame(fid, payload, dlc, K[0] * 1_000_000)
    NODE.cycle(K[0] * 1_000_000)
    K[0] += 1
    for x in NODE.shell.sent_v:
        if not -350.0 <= x <= 350.0:
            raise AssertionError(f"command out of limits: {x}")


def main() -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
