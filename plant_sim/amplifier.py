"""Piezostack amplifier emulation: limits, slew rate, bandwidth, discharge.

Per channel, every integrator sub-step ``h``:

1. the command is clamped to [voltage_min_v, voltage_max_v] (the amplifier's rails);
2. a first-order lag with the small-signal bandwidth moves the output toward it;
3. the change is limited to ``slew_rate_vps*h`` (current limit into the stack capacitance).

With the output disabled (or a requested discharge) the stack bleeds to 0 V through the discharge
resistor, ``V(t) = V0*exp(-t/discharge_tau_s)``, still slew-limited: a stack is never shorted.
Fault injection (:mod:`plant_sim.faults`) per channel through ``fault`` / ``limit_v``: open load (the
stack is disconnected and keeps its charge, leakage only), short (stack voltage 0) and saturation
(output limited to +-``limit_v``).
"""

from __future__ import annotations

import math
from typing import Final

from dbc.codes import AmpFault
from plant_sim.params import AmplifierParams

OPEN_STACK_LEAK_TAU_S = 60.0  # self-discharge of a disconnected stack ("several minutes", PI)
# Plain ints for the per-sub-step loop (an enum member is an attribute load on its class).
_OPEN_LOAD: Final = int(AmpFault.OPEN_LOAD)
_SHORT: Final = int(AmpFault.SHORT)


class Amplifier:
    """Four-channel piezo amplifier (FL, FR, RL, RR); output voltages in ``voltage_v``."""

    __slots__ = ("_alpha", "_discharge", "_hold", "fault", "limit_v", "params", "voltage_v")

    def __init__(self, params: AmplifierParams, h_s: float) -> None:
        self.params = params
        self.voltage_v = [0.0, 0.0, 0.0, 0.0]
        self._alpha = 1.0 - math.exp(-h_s / params.lag_tau_s)
        self._discharge = math.exp(-h_s / params.discharge_tau_s)
        self._hold = math.exp(-h_s / OPEN_STACK_LEAK_TAU_S)
        self.fault: list[AmpFault] = [AmpFault.OK] * 4  # OK, OPEN_LOAD, SHORT or SATURATION (see limit_v)
        self.limit_v = [math.inf] * 4

    def step(self, command_v: list[float], enabled: bool, h_s: float) -> None:
        p = self.params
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
            if enabled:
                cmd = command_v[i]
                if cmd != cmd:  # NaN from a broken command: hold the output
                    cmd = v
                cmd = min(max(cmd, p.voltage_min_v, -self.limit_v[i]), p.voltage_max_v, self.limit_v[i])
                target = v + (cmd - v) * self._alpha
            else:
                target = v * self._discharge
            dv = target - v
            if dv > max_dv:
                dv = max_dv
            elif dv < -max_dv:
                dv = -max_dv
            out[i] = v + dv
