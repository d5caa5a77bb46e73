"""Build of the optional compiled codec backend ``dbc._ccodec`` (all other metadata is in pyproject.toml).

``optional=True``: on a machine without a C compiler or Python headers the install still succeeds and
:mod:`dbc.codec` falls back to its generated pure-Python backend (``dbc.codec.BACKEND`` says which one runs).
The SHA-256 of the C sources is compiled in (``dbc._ccodec.SOURCE_HASH``): :mod:`dbc.codec` refuses a build
that does not match the sources next to it (an edit whose rebuild failed quietly).
"""

import hashlib
from pathlib import Path

from setuptools import Extension, setup

PKG = Path(__file__).resolve().parent / "dbc"
# Same files, order and hashing as dbc.codec.C_SOURCES / c_sources_hash (tests/test_codec_backends.py
# checks that the built extension carries the hash dbc.codec computes).
C_SOURCES = ("_ccodec.c", "c/abs_e2e.c", "c/abs_e2e.h")


def sources_hash() -> str:
    h = hashlib.sha256()
    for name in C_SOURCES:
        h.update(name.encode())
        h.update((PKG / name).read_bytes())
    return h.hexdigest()


setup(
    ext_modules=[
        Extension(
            "dbc._ccodec",
            sources=["dbc/_ccodec.c", "dbc/c/abs_e2e.c"],
            include_dirs=["dbc"],
            depends=["dbc/c/abs_e2e.h"],
            define_macros=[("ABS_CCODEC_SOURCE_HASH", f'"{sources_hash()}"')],
            # Bit-identical to the Python backend: no FMA contraction of raw * scale + offset.
            extra_compile_args=["-O2", "-ffp-contract=off", "-Wall", "-Wextra"],
            optional=True,
        )
    ]
)
