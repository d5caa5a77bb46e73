"""Board tooling: the Cortex-M4F build of the board's C, its checks, and an emulated run.

* :mod:`tools.board.toolchain`: compiler, binutils, newlib, cppcheck; the flags every board build uses.
* :mod:`tools.board.build`: compile + link an image (``firmware/``: start-up code, linker script, the board
  application around the library), read back its symbols, flash and RAM bytes, disassembly, worst stack.
* :mod:`tools.board.stack`: worst-case stack along the call graph (``-fstack-usage``, ``-fcallgraph-info``).
* :mod:`tools.board.emulator`: an image in the Unicorn emulator, instructions counted per call.
* :mod:`tools.board.record`: the per-period core inputs of a closed-loop stop (``sim.offline``'s loop).
* :mod:`tools.board.core`: the controller core's image (calibration from ``controller.core.gen_params``)
  and the replay of a recorded stop through it.
* :mod:`tools.board.misra`: cppcheck's MISRA C:2012 addon against ``misra_suppressions.txt``.

``python -m tools.board {build,emulate,misra}`` runs the checks; ``python -m bench.c_core`` reports them.
docs/porting.md section 6 describes the build and lists the MISRA deviations with their reasons.
"""
