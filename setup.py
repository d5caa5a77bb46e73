"""Build of the optional compiled backends (all other metadata is in pyproject.toml).

* ``dbc._ccodec``: the CAN codec (dbc/_ccodec.c + the board's E2E code).
* ``controller.core._ccore`` and ``controller.core._ccore_f32``: the controller core's board C
  (controller/core/c/abs_core.c) for the host, built with ``real_t`` = double (bit-identical to the Python
  reference, the default core where built) and = float with the project's own expf (the board's arithmetic).
* ``sim._cbatch``: the Monte Carlo batch loop (sim/c/abs_batch_loop.c, the port of sim.batch's period) with
  the batch plant (plant_sim/c/abs_batch_plant.c, the port of plant_sim/batch.py) and the same board C core
  (real_t = double), for ``sim.batch`` / ``abs-sweep`` / ``bench.monte_carlo``.
* ``piezo_amp._camp``: the amplifier node's safety logic (piezo_amp/c/amp_safety.c, double) for its parity
  tests against piezo_amp/safety.py.
* ``controller.safety._csafety``: the ECU's safety logic in the board's C (controller/safety/c), with
  real_t = double.
* ``controller._cnode`` and ``controller._cnode_f32``: the whole ECU node in the board's C
  (controller/c/abs_node.c, abs_shell.c over the safety, core and codec C), real_t = double (the default
  ``EcuNode`` backend where built, controller.cnode) and = float (the board's arithmetic, ``c_f32``).
* ``abs-ecu-c`` (not an extension: an executable, Linux only): the ECU node's C port on the POSIX board
  (controller/c/posix/abs_ecu_main.c), built by :class:`BuildExtWithEcuC` into ``controller/_bin/`` and
  run by the ``abs-ecu-c`` console script (controller/ecu_c.py).

``optional=True``: on a machine without a C compiler or Python headers the install still succeeds and
:mod:`dbc.codec` / :mod:`controller.core.backend` & co. fall back to the pure-Python code (their ``BACKEND``
says which one runs; ``abs-ecu`` prints its node's, the test run's header lists them all). A failed build is
not silent: :class:`BuildExtWithEcuC` prints, for each extension that failed, a warning with the compiler's
error and what runs instead (:data:`FALLBACKS`), and a summary at the end of the build (pip shows the build
output with ``-v``; without it, ``python -m pytest`` and ``abs-ecu`` say which backend runs).

The SHA-256 of the C sources is compiled in (``SOURCE_HASH``): the selection modules refuse a build that
does not match the sources next to them (an edit whose rebuild failed quietly).

Flags: ``-ffp-contract=off`` is what makes the compiled arithmetic round like CPython's (no FMA contraction);
never ``-ffast-math`` (the NaN guards depend on IEEE comparisons).
"""

import hashlib
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, CompileError, LinkError, PlatformError

ROOT = Path(__file__).resolve().parent
# Same files, order and hashing as dbc.codec.C_SOURCES / c_sources_hash (tests/test_codec_backends.py
# checks that the built extension carries the hash dbc.codec computes).
C_SOURCES = ("_ccodec.c", "c/abs_e2e.c", "c/abs_e2e.h")
# Same as controller.core.backend.C_SOURCES (tests/test_core_backends.py checks the built hash).
CORE_C_SOURCES = ("_ccore.c", "c/abs_core.c", "c/abs_core.h", "c/abs_expf.c", "c/abs_expf.h")
# Same as sim.batch.C_SOURCES (paths from the repository root; tests/test_batch.py checks the built hash).
BATCH_C_SOURCES = ("sim/_cbatch.c", "sim/c/abs_batch_loop.c", "sim/c/abs_batch_loop.h",
                   "sim/c/abs_batch_noise.c", "sim/c/abs_batch_noise.h", "sim/c/abs_batch_exp.c",
                   "plant_sim/c/abs_batch_plant.c", "plant_sim/c/abs_batch_plant.h",
                   "controller/core/c/abs_core.c", "controller/core/c/abs_core.h")
# GNU ld's --wrap (Linux): sim._cbatch's exp() calls go to sim/c/abs_batch_exp.c
BATCH_WRAP_EXP = sys.platform.startswith("linux")
WARNINGS = ["-Wall", "-Wextra"]
CORE_WARNINGS = [*WARNINGS, "-Wconversion", "-Wdouble-promotion"]


def sources_hash(pkg: Path, names: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode())
        h.update((pkg / name).read_bytes())
    return h.hexdigest()


CORE_HASH = sources_hash(ROOT / "controller" / "core", CORE_C_SOURCES)

# piezo_amp._camp: the amplifier node's safety logic (piezo_amp/c/amp_safety.c, double), for its parity tests.
# Same files and order as piezo_amp.backend.C_SOURCES, relative to the repository (they span three packages).
AMP_C_SOURCES = ("piezo_amp/_camp.c", "piezo_amp/c/amp_safety.c", "piezo_amp/c/amp_safety.h",
                 "dbc/c/abs_e2e.c", "dbc/c/abs_e2e.h", "common/c/abs_time.h")
AMP_EXTENSION = Extension(
    "piezo_amp._camp",
    sources=["piezo_amp/_camp.c", "piezo_amp/c/amp_safety.c", "dbc/c/abs_e2e.c"],
    include_dirs=["piezo_amp", "dbc/c", "common/c"],
    depends=[s for s in AMP_C_SOURCES if s.endswith(".h")],
    define_macros=[("ABS_CAMP_SOURCE_HASH", f'"{sources_hash(ROOT, AMP_C_SOURCES)}"')],
    extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math", *CORE_WARNINGS],
    optional=True,
)

# controller.safety._csafety: the ECU's safety logic in the board's C (controller/safety/c), real_t =
# double. Same files, order and hashing as controller.safety.backend.C_SOURCES (tests/test_safety_backends.py
# checks the built hash); the core's header is listed too: the safety code reads abs_core_inputs_t.
SAFETY_C_SOURCES = ("_csafety.c", "c/abs_rx.c", "c/abs_rx.h", "c/abs_dtc.c", "c/abs_dtc.h",
                    "c/abs_monitors.c", "c/abs_monitors.h", "c/abs_modes.c", "c/abs_modes.h",
                    "c/abs_supervisor.c", "c/abs_supervisor.h", "../core/c/abs_core.h",
                    "../c/_pyarg.h")
SAFETY_EXTENSION = Extension(
    "controller.safety._csafety",
    sources=["controller/safety/_csafety.c",
             *(f"controller/safety/{n}" for n in SAFETY_C_SOURCES
               if n.startswith("c/") and n.endswith(".c"))],
    include_dirs=["controller/safety", "controller/safety/c", "controller/core/c"],
    depends=[f"controller/safety/{n}" for n in SAFETY_C_SOURCES if n.endswith(".h")],
    define_macros=[("ABS_CSAFETY_SOURCE_HASH",
                    f'"{sources_hash(ROOT / "controller" / "safety", SAFETY_C_SOURCES)}"')],
    # bit-identical to the Python reference: no FMA contraction, IEEE comparisons (NaN guards)
    extra_compile_args=["-std=c11", "-O2", "-ffp-contract=off", "-fno-fast-math", *CORE_WARNINGS],
    optional=True,
)


# controller._cnode: the whole ECU node in the board's C (controller/c/abs_node.c + abs_shell.c over the
# safety, core and codec C), real_t = double. Same files and order as controller.ecu_backend.C_SOURCES (paths
# from the repository root; tests/test_cnode.py checks the built hash).
CNODE_C_SOURCES = ("controller/c/_cnode.c", "controller/c/_pyarg.h", "controller/c/abs_node.c",
                   "controller/c/abs_node.h",
                   "controller/c/abs_shell.c", "controller/c/abs_shell.h",
                   *(f"controller/safety/{n}" for n in SAFETY_C_SOURCES if n.startswith("c/")),
                   "controller/core/c/abs_core.c", "controller/core/c/abs_core.h",
                   "dbc/c/abs_codec.c", "dbc/c/abs_codec.h", "dbc/c/abs_piezo_tables.c",
                   "dbc/c/abs_piezo_tables.h",
                   "dbc/c/abs_e2e.c", "dbc/c/abs_e2e.h", "controller/core/c/abs_expf.c",
                   "controller/core/c/abs_expf.h")


def cnode_extension(name: str, real_float: bool) -> Extension:
    """``controller._cnode`` (real_t = double) or ``controller._cnode_f32`` (float, the board's)."""
    macros = [("ABS_CNODE_SOURCE_HASH", f'"{sources_hash(ROOT, CNODE_C_SOURCES)}"')]
    sources = [s for s in CNODE_C_SOURCES if s.endswith(".c") and not s.endswith("abs_expf.c")]
    if real_float:
        macros += [("ABS_CORE_REAL_FLOAT", "1"), ("ABS_CODEC_REAL_FLOAT", "1")]
        sources.append("controller/core/c/abs_expf.c")
    return Extension(
        name,
        sources=sources,
        include_dirs=["controller/c", "controller/safety/c", "controller/core/c", "dbc/c", "common/c"],
        depends=[s for s in CNODE_C_SOURCES if s.endswith(".h")],
        define_macros=macros,
        # double: bit-identical to the Python node (no FMA contraction, IEEE comparisons, glibc exp() as
        # math.exp); float: the project's own expf, no libm in the node
        extra_compile_args=["-std=c11", "-O2", "-ffp-contract=off", "-fno-fast-math", *CORE_WARNINGS],
        libraries=["m"],
        optional=True,
    )


def core_extension(name: str, real_float: bool) -> Extension:
    macros = [("ABS_CCORE_SOURCE_HASH", f'"{CORE_HASH}"')]
    sources = ["controller/core/_ccore.c", "controller/core/c/abs_core.c"]
    if real_float:
        macros.append(("ABS_CORE_REAL_FLOAT", "1"))
        sources.append("controller/core/c/abs_expf.c")
    return Extension(
        name,
        sources=sources,
        include_dirs=["controller/core"],
        depends=["controller/core/c/abs_core.h", "controller/core/c/abs_expf.h"],
        define_macros=macros,
        # glibc exp() is what CPython's math.exp calls: the double build rounds exactly like the reference.
        extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math", *CORE_WARNINGS],
        libraries=["m"],
        optional=True,
    )


# abs-ecu-c: its sources, hashed in this order into the binary; controller.ecu_c reads the list from here
# (parsed, not run) to recompute the hash and refuse a stale build (tests/test_ecu_c.py checks the hash).
ECU_C_SOURCES = (
    # the executable, the POSIX board and the adapter onto the board node
    "controller/c/posix/abs_ecu_main.c", "controller/c/posix/abs_ecu_node.c",
    "controller/c/posix/abs_ecu_node.h",
    "controller/c/posix/abs_hal_posix.c", "controller/c/posix/abs_hal_posix.h",
    "controller/c/posix/abs_safety_params.h", "controller/c/posix/abs_ecu_calibration.h",
    "controller/c/abs_hal.h",
    # the node, with its board entry points (abs_node_board.c: abs_hal.h's and abs_node_board.h's)
    "controller/c/abs_node_board.c", "controller/c/abs_node_board.h", "controller/c/abs_node.c",
    "controller/c/abs_node.h",
    "controller/c/abs_shell.c", "controller/c/abs_shell.h",
    "controller/safety/c/abs_rx.c", "controller/safety/c/abs_rx.h", "controller/safety/c/abs_dtc.c",
    "controller/safety/c/abs_dtc.h", "controller/safety/c/abs_monitors.c",
    "controller/safety/c/abs_monitors.h",
    "controller/safety/c/abs_modes.c", "controller/safety/c/abs_modes.h",
    "controller/safety/c/abs_supervisor.c",
    "controller/safety/c/abs_supervisor.h",
    "controller/core/c/abs_core.c", "controller/core/c/abs_core.h",
    "controller/core/c/abs_core_params.h", "controller/core/c/abs_expf.h",
    "dbc/c/abs_codec.c", "dbc/c/abs_codec.h", "dbc/c/abs_piezo_tables.c", "dbc/c/abs_piezo_tables.h",
    "dbc/c/abs_e2e.c", "dbc/c/abs_e2e.h",
    "common/c/abs_rx_ring.c", "common/c/abs_rx_ring.h", "common/c/abs_time.h",
)
# controller/c/posix: abs_safety_params.h, abs-ecu's default calibration of the monitors (tools.board.node)
ECU_C_INCLUDES = ("controller/c/posix", "controller/c", "controller/safety/c", "controller/core/c", "dbc/c",
                  "common/c")
# compiled: every .c (abs_node_board.c as a board links it)
ECU_C_COMPILED = [s for s in ECU_C_SOURCES if s.endswith(".c")]
# C99 + POSIX, warnings as errors (a warning in the executable is a failed build, said by pip -v), no FMA
# contraction and IEEE comparisons as in the extensions: the node is the same double build.
ECU_C_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra", "-Wconversion",
               "-Wdouble-promotion", "-pedantic", "-Werror"]


#: What runs instead when an optional extension fails to build (the warning says it).
FALLBACKS = {
    "dbc._ccodec": "the CAN codec runs in Python (dbc.codec BACKEND = python): same frames, slower",
    "controller.core._ccore": "the controller core runs the Python reference (controller.core.step): "
                              "bit-identical, several times slower; the C core's parity tests are skipped",
    "controller.core._ccore_f32": "no float32 build of the core: the float32 tests and bench.c_core's host "
                                  "figures are skipped",
    "sim._cbatch": "the Monte Carlo batch runs on numpy (sim.batch BACKEND = numpy): same results, slower",
    "piezo_amp._camp": "the amplifier node's safety runs its Python reference only; its C parity tests are "
                       "skipped",
    "controller.safety._csafety": "the ECU's supervision runs in Python (controller.safety BACKEND = "
                                  "python); its C parity tests are skipped",
    "controller._cnode": "EcuNode() is the Python node (controller.node), not the board's C node: the same "
                         "frames, a slower cycle; the C node's tests are skipped",
    "controller._cnode_f32": "no float32 build of the node: its float32 tests are skipped",
}
_BUILD_ERRORS = (CCompilerError, CompileError, LinkError, PlatformError)


def build_failure_warning(name: str, error: BaseException) -> str:
    """The warning for optional extension ``name`` that failed to build with ``error``: what failed, why,
    what runs instead and how to see the compiler's messages."""
    instead = FALLBACKS.get(name, "its pure-Python fallback runs instead")
    return (f"WARNING: C extension {name} was NOT built ({type(error).__name__}: {error}).\n"
            f"WARNING:   consequence: {instead}.\n"
            "WARNING:   to build it: a C compiler and the Python headers (Debian: gcc python3-dev), then "
            "`pip install -v -e .` (-v shows the compiler's errors)")


class BuildExtWithEcuC(build_ext):
    """build_ext, then the ``abs-ecu-c`` executable with the same compiler, where one exists.

    Optional like the extensions: a machine without a compiler or without the SocketCAN headers (not
    Linux) still installs; ``abs-ecu-c`` then says how to build it.
    """

    def build_extension(self, ext: Extension) -> None:
        """Build one extension; an optional one that fails is reported (:func:`build_failure_warning`) and
        the build goes on (``failed``), where setuptools would only log a one-line warning."""
        try:
            super().build_extension(ext)
        except _BUILD_ERRORS as exc:
            if not ext.optional:
                raise
            self.failed.append(ext.name)
            print(build_failure_warning(ext.name, exc), file=sys.stderr, flush=True)

    @property
    def failed(self) -> list[str]:
        """Names of the optional extensions that failed to build in this run."""
        if not hasattr(self, "_failed"):
            self._failed: list[str] = []
        return self._failed

    def run(self) -> None:
        super().run()
        if self.failed:
            print(f"WARNING: {len(self.failed)} of {len(self.extensions)} C extensions were not built "
                  f"({', '.join(self.failed)}); the install goes on with their Python fallbacks "
                  "(see the warnings above)", file=sys.stderr, flush=True)
        if not sys.platform.startswith("linux"):
            print("abs-ecu-c: not built (SocketCAN is Linux only)")
            return
        try:
            self._build_ecu_c()
        except Exception as exc:  # CompileError, LinkError, a missing compiler: the install goes on
            print(f"abs-ecu-c: not built ({type(exc).__name__}: {exc}); abs-ecu-c will say so")

    def _build_ecu_c(self) -> None:
        digest = sources_hash(ROOT, ECU_C_SOURCES)
        if self.inplace or getattr(self, "editable_mode", False):  # pip install -e: into the source tree
            dest = ROOT / "controller" / "_bin"
        else:
            dest = Path(self.build_lib) / "controller" / "_bin"
        dest.mkdir(parents=True, exist_ok=True)
        cc = self.compiler
        objects = cc.compile(ECU_C_COMPILED,
                             output_dir=str(Path(self.build_temp) / "abs-ecu-c"),
                             macros=[("ABS_ECU_C_SOURCE_HASH", f'"{digest}"')],
                             include_dirs=list(ECU_C_INCLUDES), extra_postargs=ECU_C_FLAGS)
        # link_executable uses the compiler driver (gcc), not the shared-object linker of the extensions
        cc.link_executable(objects, "abs-ecu-c", output_dir=str(dest), libraries=["m"])
        print(f"abs-ecu-c: built {dest / 'abs-ecu-c'}")


#: Every compiled extension (all optional: FALLBACKS says what runs without each).
EXTENSIONS = [
    Extension(
        "dbc._ccodec",
        sources=["dbc/_ccodec.c", "dbc/c/abs_e2e.c"],
        include_dirs=["dbc"],
        depends=["dbc/c/abs_e2e.h"],
        define_macros=[("ABS_CCODEC_SOURCE_HASH", f'"{sources_hash(ROOT / "dbc", C_SOURCES)}"')],
        # Bit-identical to the Python backend: no FMA contraction of raw * scale + offset.
        extra_compile_args=["-O2", "-ffp-contract=off", *WARNINGS],
        optional=True,
    ),
    core_extension("controller.core._ccore", real_float=False),
    core_extension("controller.core._ccore_f32", real_float=True),
    Extension(
        "sim._cbatch",
        sources=["sim/_cbatch.c", "sim/c/abs_batch_loop.c", "sim/c/abs_batch_noise.c",
                 "plant_sim/c/abs_batch_plant.c", "controller/core/c/abs_core.c",
                 *(["sim/c/abs_batch_exp.c"] if BATCH_WRAP_EXP else [])],
        include_dirs=["."],
        depends=["sim/c/abs_batch_loop.h", "sim/c/abs_batch_noise.h", "plant_sim/c/abs_batch_plant.h",
                 "controller/core/c/abs_core.h"],
        define_macros=[("ABS_CBATCH_SOURCE_HASH", f'"{sources_hash(ROOT, BATCH_C_SOURCES)}"')],
        # bit-identical to plant_sim.batch / sim.batch and to the scalar core: no FMA, libm exp().
        # -O3 and no semantic interposition (the loop's calls into the plant and the curve are direct,
        # inlinable): about 5 % off the period (min of 5 runs each); neither changes a rounding.
        extra_compile_args=["-O3", "-fno-semantic-interposition", "-fvisibility=hidden", "-fno-plt",
                            "-ffp-contract=off", "-fno-fast-math", *CORE_WARNINGS],
        # exp() without glibc's errno wrapper, the same function (sim/c/abs_batch_exp.c): about 5 %
        extra_link_args=["-Wl,--wrap=exp"] if BATCH_WRAP_EXP else [],
        libraries=["m"],
        optional=True,
    ),
    AMP_EXTENSION,
    SAFETY_EXTENSION,
    cnode_extension("controller._cnode", real_float=False),
    cnode_extension("controller._cnode_f32", real_float=True),
]

# Under pip (setuptools.build_meta) and ``python setup.py`` this runs as __main__; tests import the module
# for its helpers and lists without building anything.
if __name__ == "__main__":
    setup(cmdclass={"build_ext": BuildExtWithEcuC}, ext_modules=EXTENSIONS)
