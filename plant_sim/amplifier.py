"""Piezostack amplifier emulation: limits, slew rate, bandwidth, discharge.

Per channel, every integrator sub-step ``h``:

1. the command is clamped to [voltage_min_v, voltage_max_v] (the amplifier's rails);
2. a first-order lag with the small-signal bandwidth moves the output toward it;
3. the change is limited to ``slew_rate_vps*h`` (current limit into the stack capacitance).

With the output disabled (ECU lost: the plant's pass-through fallback) or a requested discharge (the ECU's
``ABS_Status.PzDischReq``, its safe state: INIT, PASSIVE, FAILSAFE, bus-off, stopping; or that frame
lost for more than 3 of its cycles, ``plant_sim.io.STATUS_LOSS_CYCLES``; with
``AmplifierParams.discharge_on_request``, the default, see there) the output stage ignores the command
and the stack bleeds to 0 V through the discharge resistor,
``V(t) = V0*exp(-t/discharge_tau_s)`` (default 10 ms: 1 kOhm across a 10 uF stack, 0.35 A from 350 V, well
inside the 2 A current limit), still slew-limited: a stack is never shorted (notes-reliability 2.3).  The
command is obeyed again once the request is withdrawn.
Fault injection (:mod:`plant_sim.faults`) per channel through ``fault`` / ``limit_v``: open load (the
stack is disconnected and keeps its charge, leakage only), short (stack voltage 0) and saturation
(output limited to +-``limit_v``).
"""

from __future__ import annotations

import math
from typing import Final

from dbc.codes import AmpFault
from piezo_amp.safety import limit_command
from plant_sim.params import AmplifierParams

OPEN_STACK_LEAK_TAU_S = 60.0  # self-discharge of a disconnected stack ("several minutes", PI)
# Plain ints for the per-sub-step loop (an enum member is an attribute load on its class).
_OPEN_LOAD: Final = int(AmpFault.OPEN_LOAD)
_SHORT: Final = int(AmpFault.SHORT)


class Amplifier:
    """Four-channel piezo amplifier (FL, FR, RL, RR); output voltages in ``voltage_v``."""

    __slots__ = ("_alpha", "_discharge", "_hold", "discharging", "fault", "limit_v", "params", "voltage_v")

    def __init__(self, params: AmplifierParams, h_s: float) -> None:
        self.params = params
        self.voltage_v = [0.0, 0.0, 0.0, 0.0]
        self._alpha = 1.0 - math.exp(-h_s / params.lag_tau_s)
        self._discharge = math.exp(-h_s / params.discharge_tau_s)
        self._hold = math.exp(-h_s / OPEN_STACK_LEAK_TAU_S)
        self.fault: list[AmpFault] = [AmpFault.OK] * 4  # OK, OPEN_LOAD, SHORT or SATURATION (see limit_v)
        self.limit_v = [math.inf] * 4
        self.discharging = False  # the discharge path is on at the ECU's request (PzAmpState DISCHARGING)

    def step(self, command_v: list[float], enabled: bool, h_s: float, discharge: bool = False) -> None:
        """One integrator sub-step ``h_s`` [s] with ``command_v`` [V] held; ``enabled`` False (output stage
        off) or ``discharge`` True (discharge requested, acted on with ``discharge_on_request``): the stacks
        bleed through the discharge resistor."""
        p = self.params
        self.discharging = discharge and enabled and p.discharge_on_request
        drive = enabled and not self.discharging
        max_dv = p.slew_rate_vps * h_s
        out = self.voltage_v
        for i in range(4):
            v = out[i]
            f = self.fault[i]
            if f == _SHORT:  # shorted output: no voltage across the stack
                out[i] = 0.0
                continue
            if f == _OPEN_LOAD:  # open load: the disconnected stack keeps its charge
                out[i] = v * self._hold
                continue
            if drive:  # the amplifier node's own command limiting (NaN holds the output)
                cmd = limit_command(command_v[i], v, p.voltage_min_v, p.voltage_max_v, self.limit_v[i])
                target = v + (cmd - v) * self._alpha
            else:
                target = v * self._discharge
            dv = target - v
            if dv > max_dv:
                dv = max_dv
            elif dv < -max_dv:
                dv = -max_dv
            out[i] = v + dv
