"""ECU and plant in ONE process over python-can's ``virtual`` bus (two bus objects, one channel).

The quick way to exercise the CAN path without a second process or a hub: the ECU runtime runs in a
thread, the plant runtime in the caller's thread, both exactly as in ``abs-ecu`` / ``abs-plant``.
Lockstep gives the same bit-identical result as :mod:`sim.codec_loop`.  Real time works too, but both
loops then share one GIL, so they sleep instead of spinning (``spin_s = 0``) and timing is coarser.

    from sim.bus_run import run_virtual
    result = run_virtual(Scenario(road="dry_asphalt", initial_speed_mps=10.0), mode="lockstep")
"""

from __future__ import annotations

import threading
import uuid
from pathlib import Path
from typing import Any

import can

from controller.runtime import EcuConfig, EcuNode, EcuRuntime, LoopStats
from plant_sim.params import PlantParams
from plant_sim.runtime import PlantResult, PlantRun, PlantRuntime, Scenario


def run_virtual(scenario: Scenario, mode: str = "lockstep", ecu: EcuConfig | None = None,
                ecu_log: str | Path | None = None, plant_log: str | Path | None = None,
                timeout_s: float = 120.0, plant_params: PlantParams | None = None) -> PlantResult:
    """Run one stop with ECU and plant on a private virtual channel; returns the plant's result.

    The ECU's loop statistics are attached as ``result.extra["ecu"]``.
    """
    if mode not in ("lockstep", "realtime"):
        raise ValueError(f"mode must be 'lockstep' or 'realtime', got '{mode}'")
    # private channel: parallel runs do not see each other.  No trailing digits: the BLF writer turns
    # them into a 16-bit channel number.
    channel = f"abs-{uuid.uuid4().hex[:12]}-virtual"
    bus_ecu = can.Bus(interface="virtual", channel=channel)
    bus_plant = can.Bus(interface="virtual", channel=channel)
    try:
        node = EcuNode(ecu or EcuConfig(period_s=scenario.period_s))
        rt_ecu = EcuRuntime(node, bus_ecu, log=can.Logger(str(ecu_log)) if ecu_log else None, spin_s=0.0)
        stats: dict[str, Any] = {}
        failed: list[BaseException] = []

        def ecu_main() -> None:
            try:
                s: LoopStats = rt_ecu.run_lockstep() if mode == "lockstep" else rt_ecu.run_realtime()
            except Exception as exc:  # re-raised below: an ECU that refused must not look like a result
                failed.append(exc)
                return
            stats.update(s.as_dict())

        th = threading.Thread(target=ecu_main, name="abs-ecu", daemon=True)
        th.start()
        run = PlantRun(scenario, params=plant_params)
        rt_plant = PlantRuntime(run, bus_plant, log=can.Logger(str(plant_log)) if plant_log else None,
                                spin_s=0.0, ecu_timeout_s=0.2)
        result = rt_plant.execute(mode)
        rt_ecu.request_stop()
        th.join(timeout_s)
        if failed:
            raise failed[0]
        result.extra["ecu"] = stats
        return result
    finally:
        bus_ecu.shutdown()
        bus_plant.shutdown()
