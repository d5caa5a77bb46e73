"""Preallocated inputs, state and outputs of the controller core.

Per-wheel quantities are ``array('d')``/``array('b')`` of length 4 in the order FL, FR, RL, RR,
allocated once by the runtime; :func:`controller.core.step.step` only writes into them.  Each
class maps 1:1 onto a C struct for the board port (docs/porting.md).
"""

from __future__ import annotations

from array import array
from enum import IntEnum

N_WHEELS = 4


class Mode(IntEnum):
    """ECU operating mode (value table of ``ABS_Status``)."""

    INIT = 0  # lamp on, self-check, conventional braking
    ACTIVE = 1  # ABS available on all wheels
    DEGRADED = 2  # one wheel channel faulty: that wheel in pass-through
    PASSIVE = 3  # ABS off, conventional braking, lamp on (recoverable)
    FAILSAFE = 4  # latched until restart: valves pass-through, stacks discharged


def _zeros() -> array:
    return array("d", [0.0] * N_WHEELS)


def _flags() -> array:
    return array("b", [0] * N_WHEELS)


def _ticks() -> array:
    return array("I", [0] * N_WHEELS)  # uint32_t in the C struct


class Inputs:
    """What a real ECU gets each period (decoded and checked by the I/O shell).

    ``*_valid`` flags are 1 when the signal passed E2E, timeout, range and plausibility checks.
    ``true_*`` fields are only filled by the simulation harness in ideal-sensing runs.
    """

    __slots__ = (
        "accel_mps2",
        "accel_valid",
        "brake_pressure_pa",
        "master_pressure_pa",
        "master_valid",
        "pedal_pressed",
        "pressure_valid",
        "stack_voltage_v",
        "true_slip_rate_per_s",
        "true_speed_mps",
        "truth_valid",
        "wheel_speed_radps",
        "wheel_speed_valid",
    )

    def __init__(self) -> None:
        self.wheel_speed_radps = _zeros()
        self.wheel_speed_valid = _flags()
        self.brake_pressure_pa = _zeros()
        self.pressure_valid = _flags()
        self.stack_voltage_v = _zeros()
        self.accel_mps2 = 0.0
        self.accel_valid = 0
        self.master_pressure_pa = 0.0
        self.master_valid = 0
        self.pedal_pressed = 0
        self.true_speed_mps = 0.0
        self.true_slip_rate_per_s = _zeros()
        self.truth_valid = 0


class State:
    """Controller memory between steps."""

    __slots__ = (
        "abs_active",
        "armed",
        "braking",
        "fastest_filt_mps",
        "handed_back",
        "initialised",
        "master_prev_pa",
        "modulated_prev",
        "omega_hat_radps",
        "pressure_prev_pa",
        "speed_ref_mps",
        "torque_hat_nm",
        "underbrake_ticks",
        "valve_error_pa",
        "voltage_v",
    )

    def __init__(self) -> None:
        self.initialised = 0
        self.braking = 0
        self.armed = 0  # ABS armed for this stop
        self.handed_back = _flags()  # wheel returned to conventional braking by the watchdog
        # periods spent under-braked while active (integer, so no float time accumulates); bounded by
        # ``Derived.underbrake_timeout_ticks``: the watchdog resets it when it trips
        self.underbrake_ticks = _ticks()
        self.abs_active = _flags()
        self.speed_ref_mps = 0.0
        self.fastest_filt_mps = 0.0  # low-passed fastest wheel, lower bound of the reference
        self.omega_hat_radps = _zeros()  # wheel-speed observer
        self.torque_hat_nm = _zeros()  # tyre torque R*F_t estimate (observer disturbance state)
        self.voltage_v = _zeros()  # last command, for the slew limit
        self.valve_error_pa = _zeros()  # estimated valve steady-state error (stack uncertainty)
        self.pressure_prev_pa = _zeros()
        self.modulated_prev = _flags()
        self.master_prev_pa = 0.0


class Outputs:
    """What the core produces each period; the shell encodes it into ``ABS_PiezoCmd`` etc."""

    __slots__ = (
        "abs_active",
        "modulate",
        "sliding_surface",
        "slip",
        "slip_rate_per_s",
        "speed_estimate_mps",
        "voltage_v",
    )

    def __init__(self) -> None:
        self.voltage_v = _zeros()
        self.modulate = _flags()
        self.abs_active = _flags()
        self.speed_estimate_mps = 0.0
        self.slip = _zeros()
        self.slip_rate_per_s = _zeros()
        self.sliding_surface = _zeros()
