"""Build of the optional compiled codec backend ``dbc._ccodec`` (all other metadata is in pyproject.toml).

``optional=True``: on a machine without a C compiler or Python headers the install still succeeds and
:mod:`dbc.codec` falls back to its generated pure-Python backend (``dbc.codec.BACKEND`` says which one runs).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "dbc._ccodec",
            sources=["dbc/_ccodec.c", "dbc/c/abs_e2e.c"],
            include_dirs=["dbc"],
            depends=["dbc/c/abs_e2e.h"],
            # Bit-identical to the Python backend: no FMA contraction of raw * scale + offset.
            extra_compile_args=["-O2", "-ffp-contract=off", "-Wall", "-Wextra"],
            optional=True,
        )
    ]
)
