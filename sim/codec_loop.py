"""In-process closed loop through the CAN codec: the reference for lockstep runs over a bus.

Like :mod:`sim.offline`, but every value crosses the wire format: the plant side
(:class:`plant_sim.runtime.PlantRun`) encodes its frames with the shared codec, the bytes are handed to
the ECU node (:class:`controller.node.EcuNode`, the same shell + core the ``abs-ecu`` process runs),
whose ``ABS_PiezoCmd`` bytes go back to the plant's decoder.  Per period k (T = 1 ms):

    plant.sample -> encode frames(k) -> ECU on_frame (set complete) -> ECU cycle -> encode
    ABS_PiezoCmd -> plant decode (E2E) -> plant.step

This is exactly what a lockstep run over CAN does, minus the bus, so both give bit-identical stopping
distance, stopping time and slip RMS (tests/test_processes.py compares them with ``==``).
"""

from __future__ import annotations

from collections.abc import Callable

from controller.node import EcuConfig, EcuNode
from dbc.codec import Codec
from plant_sim.runtime import PlantResult, PlantRun, Scenario

ECU_TIMEOUT_PERIODS = 50  # as PlantRuntime's default ecu_timeout_s = 50 ms at 1 ms


def run(scenario: Scenario, ecu: EcuConfig | None = None, trace: list[bytes] | None = None,
        observer: Callable[[int, EcuNode, PlantRun], None] | None = None,
        shadow: EcuNode | None = None) -> PlantResult:
    """Run ``scenario`` through the codec in one process; optional ``trace`` gets every ABS_PiezoCmd.

    ``observer(k, node, plant_run)`` is called after each period (fault benchmark, tests).
    ``shadow``: a second node (e.g. another build) that gets every frame the loop's node gets, at the same
    time, and runs its cycle whenever that node does; what it sends goes nowhere (open loop). It shows what
    that build decides on exactly the inputs of this run, apart from the closed loop's trajectory (the
    float32 build's fault table, tests/test_cnode.py).
    """
    # Separate codec instances: each side has its own E2E sender/receiver state, as on a real bus.
    plant_run = PlantRun(scenario, Codec.from_path())
    node = EcuNode(ecu or EcuConfig(period_s=scenario.period_s), Codec.from_path())
    period_ns = round(scenario.period_s * 1e9)
    io = plant_run.io
    controlled = scenario.controller
    faulty = plant_run.faults is not None
    last_cmd_k = 0
    while True:
        n = plant_run.begin_period()
        if n == 0 and plant_run.done:
            break
        now = node.k * period_ns
        triggered = False
        for fid, data, dlc in plant_run.outgoing():
            if shadow is not None:
                shadow.on_frame(fid, data, dlc, now)
            if node.on_frame(fid, data, dlc, now) == 0:
                triggered = True
        if faulty:
            # A real ECU runs on its own clock: with injected faults it steps every period whatever
            # arrived (the trigger frame may be the one that was lost).
            triggered = True
        if triggered:
            node.cycle(now)
            if shadow is not None:
                shadow.cycle(now)
            sh = node.shell
            if trace is not None:
                trace.append(bytes(sh.cmd.buf))
            if not plant_run.ecu_silent():
                for j in range(node.n_tx):
                    m = node.tx[j]
                    if io.on_frame(m.frame_id, bytes(m.buf), m.length):
                        last_cmd_k = plant_run.k
        if controlled and (not triggered or plant_run.k - last_cmd_k > ECU_TIMEOUT_PERIODS):
            plant_run.fall_back()
        plant_run.end_period()
        if observer is not None:
            observer(plant_run.k, node, plant_run)
    return plant_run.result("codec_loop")
