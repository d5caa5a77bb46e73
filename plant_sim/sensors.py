"""Sensor emulation: wheel-speed sensors on a tone ring, pressure sensors, accelerometer.

All noise comes from one seeded :class:`random.Random` per sensor group, so a run is reproducible
bit for bit from its seed.  ``ideal=True`` turns every sensor into the exact plant value (the
paper's assumption); ``ideal=False`` applies the models below.

Wheel-speed sensor (active Hall sensor on a ``teeth``-tooth ring): tooth edges are located by
interpolation inside the plant's integrator sub-steps, time-stamped with the interface timer's
resolution (plus optional jitter; teeth carry an optional fixed pitch error), and once per control
period (each sample) the interface reports ``n*2*pi/teeth / (t_last_edge - t_ref_edge)`` over the
``n`` tooth intervals completed since the previous report.  Without a new edge the report is the
last value, or the bound ``2*pi/teeth / (t_now - t_last_edge)`` when that is lower (so a decelerating
wheel is seen as slowing down), and 0 below ``min_speed_radps``.  A report can be delayed by
``latency_s``.
"""

from __future__ import annotations

import math
import random

from plant_sim.params import AccelerometerParams, PressureSensorParams, WheelSpeedSensorParams


class _DelayLine:
    """Fixed delay of whole sample periods (ring buffer)."""

    __slots__ = ("_buf", "_idx")

    def __init__(self, delay_samples: int, initial: float) -> None:
        self._buf = [initial] * (delay_samples + 1)
        self._idx = 0

    def push(self, value: float) -> float:
        n = len(self._buf)
        self._buf[self._idx] = value
        self._idx = (self._idx + 1) % n
        return self._buf[self._idx]


class WheelSpeedSensors:
    """Four tone-ring wheel-speed sensors; ``report_radps`` holds the latest outputs."""

    __slots__ = (
        "_angle_rad",
        "_count",
        "_delay",
        "_last_edge_s",
        "_next_index",
        "_pitch",
        "_ref_edge_s",
        "_rng",
        "ideal",
        "params",
        "report_radps",
    )

    def __init__(
        self,
        params: WheelSpeedSensorParams,
        seed: int,
        ideal: bool,
        initial_speed_radps: float,
        period_s: float,
    ) -> None:
        if params.teeth < 4:
            raise ValueError("a tone ring needs at least 4 teeth")
        self.params = params
        self.ideal = ideal
        self._rng = random.Random(seed)
        pitch = 2.0 * math.pi / params.teeth
        self._pitch = [
            k * pitch + (self._rng.gauss(0.0, params.pitch_error_rad) if params.pitch_error_rad > 0 else 0.0)
            for k in range(params.teeth)
        ]
        # Start each wheel at a random phase so the four sensors are not in lockstep.
        self._angle_rad = [self._rng.uniform(0.0, 2.0 * math.pi) for _ in range(4)]
        self._next_index = [0, 0, 0, 0]
        for i in range(4):
            self._next_index[i] = self._first_edge_after(self._angle_rad[i])
        # Pretend the wheel has been turning at its initial speed: a reference edge in the past.
        self._last_edge_s = [0.0] * 4
        self._ref_edge_s = [0.0] * 4
        for i in range(4):
            if initial_speed_radps > 0.0:
                self._last_edge_s[i] = -((self._angle_rad[i] % pitch) / initial_speed_radps)
            else:
                self._last_edge_s[i] = -1.0e9
            self._ref_edge_s[i] = self._last_edge_s[i]
        self._count = [0, 0, 0, 0]
        self.report_radps = [initial_speed_radps] * 4
        n_delay = max(0, round(params.latency_s / period_s))
        self._delay = [_DelayLine(n_delay, initial_speed_radps) for _ in range(4)]

    def _edge_angle(self, index: int) -> float:
        """Unwrapped angle of edge number ``index`` (teeth repeat each revolution)."""
        n = self.params.teeth
        rev, k = divmod(index, n)
        return rev * 2.0 * math.pi + self._pitch[k]

    def _first_edge_after(self, angle: float) -> int:
        idx = int(angle / (2.0 * math.pi) * self.params.teeth)
        while self._edge_angle(idx) <= angle:
            idx += 1
        return idx

    def advance(self, wheel: int, omega_start: float, omega_end: float, t_start_s: float, h_s: float) -> None:
        """Rotate ``wheel`` over one sub-step and time-stamp the tooth edges it passes."""
        if self.ideal:
            return
        a0 = self._angle_rad[wheel]
        a1 = a0 + 0.5 * (omega_start + omega_end) * h_s
        self._angle_rad[wheel] = a1
        p = self.params
        while True:
            edge = self._edge_angle(self._next_index[wheel])
            if edge > a1:
                break
            frac = (edge - a0) / (a1 - a0) if a1 > a0 else 1.0
            t = t_start_s + frac * h_s
            if p.edge_jitter_s > 0.0:
                t += self._rng.gauss(0.0, p.edge_jitter_s)
            t = math.floor(t / p.timer_resolution_s) * p.timer_resolution_s
            self._last_edge_s[wheel] = t
            self._count[wheel] += 1
            self._next_index[wheel] += 1

    def sample(self, wheel: int, omega_true: float, t_now_s: float) -> float:
        """The interface's report at ``t_now_s`` (rad/s), delayed by the configured latency."""
        if self.ideal:
            return omega_true
        p = self.params
        pitch = 2.0 * math.pi / p.teeth
        n = self._count[wheel]
        prev = self.report_radps[wheel]
        if n > 0:
            dt = self._last_edge_s[wheel] - self._ref_edge_s[wheel]
            speed = n * pitch / dt if dt > 0.0 else prev
            self._ref_edge_s[wheel] = self._last_edge_s[wheel]
            self._count[wheel] = 0
        else:
            since = t_now_s - self._last_edge_s[wheel]
            bound = pitch / since if since > 0.0 else prev
            speed = bound if bound < prev else prev
        if speed < p.min_speed_radps:
            speed = 0.0
        self.report_radps[wheel] = speed
        return self._delay[wheel].push(speed)


class PressureSensors:
    """Brake-pressure sensors (4) plus the master-cylinder sensor (index 4)."""

    __slots__ = ("_delay", "_rng", "ideal", "params")

    def __init__(self, params: PressureSensorParams, seed: int, ideal: bool, period_s: float) -> None:
        self.params = params
        self.ideal = ideal
        self._rng = random.Random(seed)
        n_delay = max(0, round(params.latency_s / period_s))
        self._delay = [_DelayLine(n_delay, 0.0) for _ in range(5)]

    def sample(self, channel: int, pressure_pa: float) -> float:
        if self.ideal:
            return pressure_pa
        p = self.params
        value = pressure_pa
        if p.noise_pa > 0.0:
            value += self._rng.gauss(0.0, p.noise_pa)
        value = round(value / p.resolution_pa) * p.resolution_pa
        value = min(max(value, 0.0), p.range_max_pa)
        return self._delay[channel].push(value)


class Accelerometer:
    """Longitudinal accelerometer: bias, white noise, quantisation, latency."""

    __slots__ = ("_delay", "_rng", "ideal", "params")

    def __init__(self, params: AccelerometerParams, seed: int, ideal: bool, period_s: float) -> None:
        self.params = params
        self.ideal = ideal
        self._rng = random.Random(seed)
        self._delay = _DelayLine(max(0, round(params.latency_s / period_s)), 0.0)

    def sample(self, ax_mps2: float) -> float:
        if self.ideal:
            return ax_mps2
        p = self.params
        value = ax_mps2 + p.bias_mps2
        if p.noise_mps2 > 0.0:
            value += self._rng.gauss(0.0, p.noise_mps2)
        value = round(value / p.resolution_mps2) * p.resolution_mps2
        return self._delay.push(value)
