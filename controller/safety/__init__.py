"""ECU safety: reception supervision, plausibility monitors, DTC memory and the mode manager.

Pure logic beside the controller core (PX4's failure detector beside its rate controller): no I/O, no
clock reads, fixed-size state built once, no containers created per frame or per period.  The I/O shell
(:mod:`controller.io.shell`) feeds it; the node (:mod:`controller.node`) runs it once per period before the
core step.  Layers (docs/reliability.md has the fault -> detection -> reaction -> DTC -> lamp table):

* :mod:`.rx`: per received frame, the AUTOSAR E2E_SM window, the counter bucket and deadline monitoring
  (:class:`~.rx.RxChecker`), and the record of the signals' SNA flags and amplifier codes the shell fills
  (:class:`~.rx.RxStatus`);
* :mod:`.monitors`: the plausibility monitors (per frame and per period);
* :mod:`.dtc`: fault kinds, their DTCs and reactions (:data:`~.dtc.FAULT_TABLE`), debouncing;
* :mod:`.modes`: worst reaction -> mode, lamp, discharge request, and the decision in the core's inputs;
* :mod:`.supervisor`: :meth:`~.supervisor.Supervisor.step`, the per-period composition of the above.

These modules are the readable reference; ``c/`` is their line-by-line C port for the board (one header per
module, docs/porting.md), compiled for the host as :mod:`controller.safety._csafety` and selected by
:mod:`.backend` (``ABS_SAFETY_BACKEND``); tests/test_safety_backends.py keeps the two bit-identical.
"""
