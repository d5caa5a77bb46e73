"""Controller calibration: SMC gains, limits, activation thresholds and the nominal model.

These are the ECU's own calibration data, as flashed on a real ECU: the nominal ("hat") values
of the plant that the sliding-mode law uses for its model terms f and g (paper eqs. 25, 30-32).
They are deliberately *not* imported from ``plant_sim`` (the ECU never sees the simulator); a
test checks that they equal the simulator's nominal parameters.

Everything is SI with unit suffixes.  ``ControllerParams`` is frozen: the runtime builds it once
at start-up and the core only reads it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum


class Road(IntEnum):
    """Road surfaces the ECU has a calibration for: the DBC's ``SimSurface`` value table.

    Written out rather than imported from :mod:`dbc.codes` because the core is the board's code and
    imports nothing outside itself (tests/test_core_alloc.py); tests/test_codes.py checks it against the
    DBC's enum member by member.
    """

    DRY_ASPHALT = 0
    WET_ASPHALT = 1
    WET_JENNITE = 2
    CUSTOM = 3


@dataclass(frozen=True, slots=True)
class RoadCalibration:
    """Target slip (the paper's lambda_d, eq. 23) and the nominal mu curve (Burckhardt c1..c3).

    The curve is only used for its slope mu'(lambda) in the nominal term f (eq. 25).
    """

    # Deliberate duplicate: mu and dmu_dslip are plant_sim.tyre.Burckhardt's formulas, written again because
    # the ECU's calibration must not import the plant (tests/test_architecture.py); tests/test_calibration.py
    # checks that the two curves agree.
    target_slip: float
    c1: float
    c2: float
    c3: float

    def mu(self, slip: float) -> float:
        if slip >= 0.0:
            return self.c1 * (1.0 - math.exp(-self.c2 * slip)) - self.c3 * slip
        return -(self.c1 * (1.0 - math.exp(self.c2 * slip)) + self.c3 * slip)

    def dmu_dslip(self, slip: float) -> float:
        a = slip if slip >= 0.0 else -slip
        return self.c1 * self.c2 * math.exp(-self.c2 * a) - self.c3


# Burckhardt curves through (slip_peak, mu_peak, mu_lock) of plant_sim/surfaces/*.toml.
ROAD_CALIBRATIONS: dict[Road, RoadCalibration] = {
    Road.DRY_ASPHALT: RoadCalibration(0.20, 1.058796477301608, 22.613930962207903, 0.2599964771417604),
    Road.WET_ASPHALT: RoadCalibration(0.10, 0.8301062231967153, 55.350523461925846, 0.1813062231967153),
    Road.WET_JENNITE: RoadCalibration(0.05, 0.3635713697040558, 117.66511284318341, 0.11917136970405583),
}


@dataclass(frozen=True, slots=True)
class NominalPlant:
    """Nominal vehicle, brake and valve values (docs/model.md, Table 1 substitute)."""

    mass_kg: float = 1500.0
    l_front_m: float = 1.2
    l_rear_m: float = 1.4
    h_cg_m: float = 0.55
    wheel_radius_m: float = 0.30
    wheel_inertia_kgm2: float = 0.8
    g_mps2: float = 9.81
    brake_gain_nm_per_pa: float = 1.1907e-4  # K_B = r_r*A_wc*eta_m*B_F
    valve_gain_pa_per_v: float = 22500.0  # K_v = (A1/A2)*(C2/C1)*(l2/l1)*a-hat
    valve_offset_pa: float = 0.0  # (A1/A2)*(C2/C1)*(l2/l1)*b-hat
    eta_b: float = 0.5  # master-cylinder share of the modulator output
    valve_tau_s: float = 0.022  # tau of the reduced model, eq. 12
    gain_uncertainty: float = 0.2  # phi1/a-hat: |Delta g| bound used by the robustness check (eq. 33)
    offset_uncertainty_pa: float = 4.5e5  # (A1/A2)*(C2/C1)*(l2/l1)*phi2


@dataclass(frozen=True, slots=True)
class Derived:
    """Constants folded once from a :class:`ControllerParams` (a C port keeps them in the const calibration).

    The core reads these instead of recomputing products and quotients of calibration values every
    period; they carry no information of their own.
    """

    load_k: float  # m/(2L): normal load per unit of (g*l - a_x*h), eqs. 16-17
    gain_num: float  # R*K_B*K_v/(I*tau): g = gain_num/V (eq. 25)
    f_pressure: float  # R*K_B/(I*tau): pressure term of f (eq. 25)
    f_load: float  # R^2/I: tyre-slope term of f (eq. 25)
    reach_scale: float  # 1/(1 + alpha*C*T) (discrete realisation), 1 for the continuous law
    max_step_v: float  # slew limit per period
    w_max_radps: float  # plausible wheel-speed maximum
    decay: float  # exp(-T/tau) of the reduced valve model over one period
    inv_one_minus_decay: float
    valve_k: float  # T/valve_error_filter_s (0 when the estimate is off)
    ref_k: float  # T/reference_filter_s
    obs_l1: float  # observer gain on the speed error, 1/s
    obs_l2_i: float  # observer gain on the torque, N*m/(rad/s)/s: l2*I
    inv_inertia: float
    age_angle_rad: float  # tone-ring age compensation angle (0: off or ideal sensing)
    underbrake_timeout_ticks: int  # under-braked periods after which the watchdog hands a wheel back
    adaptive: int  # 1: target_mode "adaptive" (the slip target follows the peak search), 0: "paper"
    mu_k: float  # T/mu_filter_s
    search_k: float  # T*search_rate_per_s: relative target move per period
    search_hold_ticks: int  # periods after a reversal before the next one may happen
    inv_road_mu_peak: float  # 1/road.mu(road.target_slip): scales the nominal curve to the estimated peak
    lowspeed_ramp_k: float  # T*lowspeed_ramp_per_s: the re-apply's rise per period, share of lock pressure
    pitch_rad: float  # tone-ring tooth pitch 2*pi/teeth (0: no teeth; estimator.tone_ring_now)
    now_max_radps: float  # the model of now runs below this reading: pitch/(2T), at most one edge per report
    now_max_ticks: int  # the time since the last edge is counted up to 1 s (the sensor reads 0 long before)
    now_bound_tol_s: float  # a fall is the bound pitch/(t - t_edge) within this of the known edge time (s)
    now_res_radps: float  # wss_resolution_radps: the bound test's allowance for two rounded readings
    now_torque_k: float  # now_bound_gain*I/T: torque correction per rad/s of excess over the bound (N m s)
    now_on: int  # 1: slip from the tone-ring model of now below lowspeed_max_speed_mps (adaptive, realistic)

    @classmethod
    def of(cls, p: ControllerParams) -> Derived:
        n = p.plant
        wn = p.observer_bandwidth_radps
        age = 0.0
        if p.wss_teeth > 0 and not p.ideal_sensing:
            age = p.wss_age_intervals * 2.0 * math.pi / p.wss_teeth
        decay = math.exp(-p.period_s / n.valve_tau_s)
        reach = (
            1.0 / (1.0 + p.reaching_delay_factor * p.c_lambda_per_s * p.period_s)
            if p.discrete_reaching
            else 1.0
        )
        return cls(
            load_k=n.mass_kg / (2.0 * (n.l_front_m + n.l_rear_m)),
            gain_num=n.wheel_radius_m
            * n.brake_gain_nm_per_pa
            * n.valve_gain_pa_per_v
            / (n.wheel_inertia_kgm2 * n.valve_tau_s),
            f_pressure=n.wheel_radius_m * n.brake_gain_nm_per_pa / (n.wheel_inertia_kgm2 * n.valve_tau_s),
            f_load=n.wheel_radius_m * n.wheel_radius_m / n.wheel_inertia_kgm2,
            reach_scale=reach,
            max_step_v=p.slew_rate_vps * p.period_s,
            w_max_radps=p.max_speed_mps / n.wheel_radius_m,
            decay=decay,
            inv_one_minus_decay=1.0 / (1.0 - decay),
            valve_k=p.period_s / p.valve_error_filter_s if p.valve_error_filter_s > 0.0 else 0.0,
            ref_k=p.period_s / p.reference_filter_s,
            obs_l1=2.0 * p.observer_damping * wn,
            obs_l2_i=wn * wn * n.wheel_inertia_kgm2,
            inv_inertia=1.0 / n.wheel_inertia_kgm2,
            age_angle_rad=age,
            # The timeout in whole periods (at least one).  Counting integer periods instead of adding
            # period_s up keeps the trip time exact on a float32 board; for the default 0.25 s at 1 ms it
            # trips on the same (250th) period as the former float accumulation did.
            underbrake_timeout_ticks=max(1, round(p.underbrake_timeout_s / p.period_s)),
            adaptive=1 if p.target_mode == "adaptive" else 0,
            mu_k=p.period_s / p.mu_filter_s,
            search_k=p.period_s * p.search_rate_per_s,
            search_hold_ticks=max(1, round(p.search_hold_s / p.period_s)),
            inv_road_mu_peak=1.0 / p.road.mu(p.road.target_slip),
            lowspeed_ramp_k=p.period_s * p.lowspeed_ramp_per_s,
            pitch_rad=2.0 * math.pi / p.wss_teeth if p.wss_teeth > 0 else 0.0,
            now_max_radps=math.pi / p.wss_teeth / p.period_s if p.wss_teeth > 0 else 0.0,
            now_max_ticks=max(1, round(1.0 / p.period_s)),
            now_bound_tol_s=2.0e-6,
            now_res_radps=p.wss_resolution_radps,
            now_torque_k=p.now_bound_gain * n.wheel_inertia_kgm2 / p.period_s,
            now_on=1 if (p.now_estimate and p.target_mode == "adaptive" and p.wss_teeth > 0
                         and not p.ideal_sensing) else 0,
        )


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Everything the core ``step`` reads.  Default sample time 1 ms (1 kHz)."""

    period_s: float = 1.0e-3
    # --- sliding-mode law (paper Sec. 4)
    c_lambda_per_s: float = 8.0e3  # C_lambda, slope of the sliding surface s = C*e1 + e2 (eq. 26)
    k_lambda_per_s2: float = 2.0e4  # K_lambda, reaching gain (eqs. 28, 32)
    boundary_layer_per_s: float = 200.0  # Phi of sat(s/Phi) (eq. 32); T*K/Phi = 0.1 per step
    boundary_layer_knee_mps: float = 14.0  # below this speed Phi grows as knee/V (0 = constant Phi)
    discrete_reaching: bool = True  # realise eq. 32 at the sample rate (docs/model.md, section 7)
    # alpha of 1/(1 + alpha*C*T): 0.5 = Euler-consistent without delay; 2 tolerates 3 ms of delay
    reaching_delay_factor: float = 2.0
    voltage_min_v: float = -350.0
    voltage_max_v: float = 350.0
    slew_rate_vps: float = 2.0e5  # command slew limit, = amplifier capability
    # --- target and nominal model
    road: RoadCalibration = field(default_factory=lambda: ROAD_CALIBRATIONS[Road.DRY_ASPHALT])
    plant: NominalPlant = field(default_factory=NominalPlant)
    # --- activation (docs/model.md, section 7 "Activation")
    brake_on_pressure_pa: float = 5.0e5  # master-cylinder pressure that counts as braking
    abs_on_speed_mps: float = 3.0  # ABS engages only above this speed
    adaptive_on_speed_mps: float = 2.5  # ... in adaptive mode (docs/model.md section 7, "low speed")
    abs_off_speed_mps: float = 1.0  # ... and hands back to conventional braking below this
    underbrake_slip_ratio: float = 0.25  # slip below this share of the target counts as under-braked
    underbrake_timeout_s: float = 0.25  # ... for this long: hand the wheel back to conventional braking
    boundary_layer_max_factor: float = 4.0  # cap of the low-speed widening of Phi
    max_pressure_pa: float = 400.0e5  # sensor full scale; beyond it a reading is implausible
    max_accel_mps2: float = 30.0  # |a_x| beyond 3 g is implausible for a car: reading ignored
    max_speed_mps: float = 90.0  # readings above this (324 km/h) are implausible and ignored
    min_model_speed_mps: float = 0.5  # floor of V in 1/V terms (slip is undefined at standstill)
    # --- sensing
    ideal_sensing: bool = False  # True: use the harness's true speed and slip rate (paper's case)
    reference_filter_s: float = 0.02  # time constant of the free-rolling reference-speed filter
    valve_error_filter_s: float = 0.03  # filter of the valve-model error estimate (0: off)
    valve_error_max_pa: float = 30.0e5  # bound of one error sample (sensor glitches)
    wss_teeth: int = 48  # tone-ring teeth, for the measurement-age compensation (0: none)
    wss_age_intervals: float = 1.0  # age of a tone-ring speed in tooth intervals (mean + hold)
    observer_bandwidth_radps: float = 45.0  # wheel-acceleration observer natural frequency
    observer_damping: float = 0.9
    # --- slip target (docs/model.md, section 7, "Adaptive target"): "paper" = road.target_slip (road told);
    # "adaptive" = the friction-peak search of estimator.peak_search, per wheel, from the tyre-force estimate
    target_mode: str = "paper"
    search_initial_slip: float = 0.12  # where the search starts each stop (between the surfaces' peaks)
    search_min_slip: float = 0.01
    search_max_slip: float = 0.35
    search_rate_per_s: float = 4.0  # relative speed of the target, d(lambda_d)/dt = +-rate*lambda_d
    search_drop_ratio: float = 0.01  # mu below its maximum by this share (at least search_drop_min): reverse
    search_drop_min: float = 0.003
    search_hold_s: float = 0.08  # after a start or reversal: no maximum taken, no reversal (loop lag)
    search_track_ratio: float = 0.25  # search only while |lambda - lambda_d| <= ratio*lambda_d + 0.01
    mu_filter_s: float = 0.005  # low-pass of the friction estimate the search compares
    search_min_speed_mps: float = 6.0  # below it the search holds its best target (low-speed locks)
    search_mu_min: float = 0.02  # below this estimate the nominal curve keeps its calibrated level
    # going down, mu above its level at the end of the last hold by this share (at least search_jump_min):
    # the road got grippier under the wheel (the curve's own rise beyond its peak is below 12 %): search up
    search_jump_ratio: float = 0.2
    search_jump_min: float = 0.05
    # adaptive mode: a wheel whose slip estimate is this far above its target gets the full release command
    # (voltage_min_v) instead of the sliding-mode voltage (step.py, "lock release")
    release_slip_margin: float = 0.2
    # adaptive mode below this speed: after a lock release the wheel is re-applied by pressure, not slip
    # (step.lock_release, "low-speed pressure mode"): from the first tone-ring edge of the release the
    # pressure goes to lowspeed_reapply_ratio x the pressure measured when the release began and rises by
    # lowspeed_ramp_per_s x that pressure per second until the next release
    lowspeed_max_speed_mps: float = 4.5
    lowspeed_reapply_ratio: float = 0.9
    lowspeed_ramp_per_s: float = 0.5
    lowspeed_floor_ratio: float = 0.3
    lowspeed_pressure_gain: float = 4.0  # pressure loop: eq. 12 steady state at P + gain*(P_cmd - P)
    # ... and the first apply of a stop armed below lowspeed_max_speed_mps enters that pressure mode when the
    # slip estimate first reaches its target: P_cmd = lowspeed_entry_ratio x the measured pressure (then the
    # ramp), instead of the sliding-mode law's +350 V on to 145 bar and a lock seen a tooth interval late
    # (share of the measured pressure, dimensionless; docs/model.md section 7, "low-speed entry")
    lowspeed_entry_ratio: float = 0.95
    # adaptive mode, realistic sensing, below lowspeed_max_speed_mps: the slip is that of a model of the wheel
    # speed now (eq. 19 run on the measured pressure, corrected by the tone-ring reading as the sensor forms
    # it: a mean over the last tooth interval at an edge, an upper bound between edges), not of the reading,
    # which is a tooth interval old (estimator.tone_ring_now; docs/model.md section 7)
    now_estimate: bool = True
    # share of the model's excess over the tone-ring bound (per period) taken into its tyre-torque correction
    now_bound_gain: float = 0.2
    # quantum of a wheel-speed reading: the bus signal WhlSpd_* has 0.005 rad/s steps (dbc/abs_piezo.dbc);
    # tone_ring_now tells the sensor's bound from an edge by pitch/reading, which a quantum moves
    wss_resolution_radps: float = 0.005
    # rear-axle select-low (step.py): both rear wheels get the lower of their two commands while both are
    # under ABS (split-mu: the high-mu rear wheel brakes like the low-mu one; less yaw moment, more distance)
    rear_select_low: bool = False
    derived: Derived = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.validate()  # a calibration the core cannot run with is refused when it is built
        object.__setattr__(self, "derived", Derived.of(self))

    def for_road(self, road: Road | RoadCalibration) -> ControllerParams:
        """Copy with another road calibration (``Road`` member or a custom calibration)."""
        cal = ROAD_CALIBRATIONS[road] if isinstance(road, Road) else road
        return replace(self, road=cal)

    def validate(self) -> None:
        """Raise ``ValueError`` on a calibration the core cannot run with."""
        if not 0.0 < self.period_s <= 0.02:
            raise ValueError(f"period_s must be within (0, 20 ms], got {self.period_s}")
        if not self.voltage_min_v <= 0.0 <= self.voltage_max_v or self.voltage_min_v >= self.voltage_max_v:
            raise ValueError("the voltage range must contain 0 V (the safe command) and be non-empty")
        if not 0.0 <= self.underbrake_timeout_s <= 3600.0:
            raise ValueError(f"underbrake_timeout_s must be in [0, 3600], got {self.underbrake_timeout_s}")
        if self.boundary_layer_per_s <= 0.0:
            raise ValueError("boundary layer must be positive")
        if not 0.0 < self.road.target_slip < 1.0:
            raise ValueError("target slip must be within (0, 1)")
        if self.target_mode not in ("paper", "adaptive"):
            raise ValueError(f"target_mode must be 'paper' or 'adaptive', got {self.target_mode!r}")
        if not 0.0 < self.search_min_slip <= self.search_initial_slip <= self.search_max_slip < 1.0:
            raise ValueError("need 0 < search_min_slip <= search_initial_slip <= search_max_slip < 1")
        for name in ("search_rate_per_s", "mu_filter_s", "search_hold_s", "search_drop_min",
                     "release_slip_margin", "search_jump_ratio", "search_jump_min", "lowspeed_entry_ratio"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive")
        if self.abs_off_speed_mps >= min(self.abs_on_speed_mps, self.adaptive_on_speed_mps):
            raise ValueError("abs_off_speed_mps must be below abs_on_speed_mps and adaptive_on_speed_mps "
                             "(hysteresis)")
        if self.min_model_speed_mps <= 0.0:
            raise ValueError("min_model_speed_mps must be positive")
        for name in ("reference_filter_s", "observer_bandwidth_radps", "slew_rate_vps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive")
        if self.plant.valve_tau_s <= 0.0 or self.plant.wheel_inertia_kgm2 <= 0.0:
            raise ValueError("nominal valve tau and wheel inertia must be positive")
