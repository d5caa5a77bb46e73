"""Piezostack amplifier emulation: limits, slew rate, bandwidth, discharge.

Per channel, every integrator sub-step ``h``:

1. the command is clamped to [voltage_min_v, voltage_max_v] (the amplifier's rails);
2. a first-order lag with the small-signal bandwidth moves the output toward it;
3. the change is limited to ``slew_rate_vps*h`` (current limit into the stack capacitance).

With the output disabled (or a requested discharge) the stack bleeds to 0 V through the discharge
resistor, ``V(t) = V0*exp(-t/discharge_tau_s)``, still slew-limited: a stack is never shorted.
Fault injection (open load, short, saturation) is applied on top by the plant runtime.
"""

from __future__ import annotations

import math

from plant_sim.params import AmplifierParams


class Amplifier:
    """Four-channel piezo amplifier (FL, FR, RL, RR); output voltages in ``voltage_v``."""

    __slots__ = ("_alpha", "_discharge", "params", "voltage_v")

    def __init__(self, params: AmplifierParams, h_s: float) -> None:
        self.params = params
        self.voltage_v = [0.0, 0.0, 0.0, 0.0]
        self._alpha = 1.0 - math.exp(-h_s / params.lag_tau_s)
        self._discharge = math.exp(-h_s / params.discharge_tau_s)

    def step(self, command_v: list[float], enabled: bool, h_s: float) -> None:
        p = self.params
        max_dv = p.slew_rate_vps * h_s
        out = self.voltage_v
        for i in range(4):
            v = out[i]
            if enabled:
                cmd = command_v[i]
                if cmd != cmd:  # NaN from a broken command: hold the output
                    cmd = v
                cmd = min(max(cmd, p.voltage_min_v), p.voltage_max_v)
                target = v + (cmd - v) * self._alpha
            else:
                target = v * self._discharge
            dv = target - v
            if dv > max_dv:
                dv = max_dv
            elif dv < -max_dv:
                dv = -max_dv
            out[i] = v + dv
