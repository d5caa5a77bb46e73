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
    """ECU operating mode: the DBC's ``EcuMode`` value table (``ABS_Status``).

    Written out rather than imported from :mod:`dbc.codes` because the core is the board's code and
    imports nothing outside itself (tests/test_core_alloc.py); tests/test_codes.py checks it against the
    DBC's enum member by member.
    """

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
        "apply_pressure_pa",
        "armed",
        "braking",
        "fastest_filt_mps",
        "force_omega_hat_radps",
        "force_torque_hat_nm",
        "handed_back",
        "initialised",
        "lock_pressure_pa",
        "lowspeed_entered",
        "master_prev_pa",
        "modulated_prev",
        "mu_filt",
        "mu_max",
        "mu_ref",
        "nominal_mu_scale",
        "nominal_slip_scale",
        "omega_hat_radps",
        "peak_slip",
        "pressure_prev_pa",
        "release_hold",
        "releasing",
        "search_dir",
        "search_hold_ticks",
        "speed_ref_mps",
        "target_slip",
        "torque_hat_nm",
        "underbrake_ticks",
        "valve_error_pa",
        "voltage_v",
        "wss_angle_rad",
        "wss_edge_offset_s",
        "wss_edge_state",
        "wss_edge_ticks",
        "wss_falling",
        "wss_now_radps",
        "wss_prev_radps",
        "wss_torque_nm",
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
        self.force_omega_hat_radps = _zeros()  # tyre-force observer without a nominal curve (slip_and_rate)
        self.force_torque_hat_nm = _zeros()  # its tyre torque R*F_t estimate
        # friction-peak search per wheel (estimator.peak_search); target_slip 0 = not started this stop
        self.target_slip = _zeros()  # slip target lambda_d the law tracks (adaptive mode)
        self.search_dir = _zeros()  # +1: target moving up the mu-slip curve, -1: down
        self.mu_filt = _zeros()  # low-passed friction estimate
        self.mu_max = _zeros()  # highest mu_filt since the last reversal
        self.mu_ref = _zeros()  # mu_filt at the last reversal (start: end of its hold): road-change reference
        self.peak_slip = _zeros()  # slip at which mu_max was seen: the peak-slip estimate
        self.search_hold_ticks = _ticks()  # periods since the last reversal
        self.nominal_slip_scale = _zeros()  # nominal curve moved to the estimate (estimator.nominal_mu)
        self.nominal_mu_scale = _zeros()
        # lock release ended by the first tone-ring edge (step.lock_release)
        self.wss_prev_radps = _zeros()  # last period's wheel-speed reading
        self.wss_falling = _flags()  # that reading had fallen: no edge, the sensor's pitch/age bound
        self.release_hold = _flags()  # an edge came after the fall: the wheel turns again, pressure held
        # low-speed pressure mode (step.lock_release, step.lowspeed_reapply)
        self.releasing = _flags()  # a lock release was under way in the last period
        self.lock_pressure_pa = _zeros()  # measured pressure when the last release began (Pa)
        self.apply_pressure_pa = _zeros()  # the re-apply's pressure command (Pa; 0: not re-applying)
        # this stop's first apply is over: released, entered the pressure mode, or active above its range
        self.lowspeed_entered = _flags()
        # wheel speed of now from a model of the tone-ring reading (estimator.tone_ring_now)
        self.wss_now_radps = _zeros()  # the estimate of the wheel speed now (rad/s)
        self.wss_angle_rad = _zeros()  # the estimate's angle turned since the last inferred edge (rad)
        self.wss_edge_ticks = _ticks()  # whole periods since the period whose report showed the last edge
        self.wss_edge_offset_s = _zeros()  # how long before that report the edge fell (s, in [0, T))
        self.wss_torque_nm = _zeros()  # the model's tyre-torque correction (N m)
        # 0 / 1: edge time unknown (1: a fall pending), 2: known, 3 / 4: no edge seen yet (4: a fall pending)
        self.wss_edge_state = _flags()


class Outputs:
    """What the core produces each period; the shell encodes it into ``ABS_PiezoCmd`` etc."""

    __slots__ = (
        "abs_active",
        "modulate",
        "mu_estimate",
        "peak_slip_estimate",
        "sliding_surface",
        "slip",
        "slip_rate_per_s",
        "speed_estimate_mps",
        "target_slip",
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
        self.mu_estimate = _zeros()  # tyre force / normal load from the wheel observer (eq. 19)
        self.peak_slip_estimate = _zeros()  # where the mu-slip peak lies (adaptive search)
        self.target_slip = _zeros()  # the slip target of this period (paper: the road's)
