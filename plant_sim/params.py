"""Plant parameters: vehicle, brake, piezovalve + modulator, amplifier, sensors.

The paper's Table 1 is missing from its text; these values are the self-consistent substitute
of notes-physics.md section 9, checked in docs/model.md (every value with unit and rationale).
All values are SI; names carry the unit.  Objects are frozen so that a run's parameters cannot
change under it; use :func:`dataclasses.replace` to vary one.

Derived quantities (time constants, gains of the reduced model eq. 12) are properties so they
always follow the primary parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

G_MPS2 = 9.81


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Full-car longitudinal model (paper eqs. 13-17) and wheels (eqs. 18-19)."""

    mass_kg: float = 1500.0
    l_front_m: float = 1.2  # CG to front axle
    l_rear_m: float = 1.4  # CG to rear axle
    h_cg_m: float = 0.55
    wheel_radius_m: float = 0.30  # dynamic rolling radius R_w
    wheel_inertia_kgm2: float = 0.8  # wheel + tyre + disc, I_w
    track_m: float = 1.55  # lateral distance between the left and right tyre contacts (both axles)
    drag_coeff: float = 0.30  # C_d
    frontal_area_m2: float = 2.0  # A_f
    air_density_kgpm3: float = 1.2  # rho_air
    g_mps2: float = G_MPS2

    @property
    def wheelbase_m(self) -> float:
        return self.l_front_m + self.l_rear_m

    @property
    def drag_n_per_mps2(self) -> float:
        """0.5 * rho * C_d * A_f, so that F_a = drag * V^2 (eq. 14)."""
        return 0.5 * self.air_density_kgpm3 * self.drag_coeff * self.frontal_area_m2


@dataclass(frozen=True, slots=True)
class BrakeParams:
    """Disc brake: T_B = r_r * A_wc * eta_m * B_F * P_B (eq. 20)."""

    pad_radius_m: float = 0.105  # r_r, effective pad radius
    wheel_cyl_area_m2: float = 1.8e-3  # A_wc
    mech_efficiency: float = 0.9  # eta_m
    brake_factor: float = 0.7  # B_F = 2 * mu_pad for a disc with mu_pad = 0.35

    @property
    def torque_gain_nm_per_pa(self) -> float:
        """K_B = r_r * A_wc * eta_m * B_F in N*m/Pa (1.19e-4 = 11.9 N*m/bar)."""
        return self.pad_radius_m * self.wheel_cyl_area_m2 * self.mech_efficiency * self.brake_factor


@dataclass(frozen=True, slots=True)
class ValveParams:
    """Piezo flapper-nozzle valve (eqs. 1-9) and dual-cylinder pressure modulator (eqs. 10-12).

    ``model`` selects the pressure dynamics integrated by the plant:
    ``"first_order"`` (reduced model, eq. 12; the paper's simulation model),
    ``"second_order"`` (eq. 11: valve lag tau1 in series with brake-line lag tau2) or
    ``"nonlinear"`` (orifice/nozzle flows of eqs. 1-2 with the lever and stack, then eq. 10).
    """

    model: str = "first_order"
    supply_pressure_pa: float = 0.6e6  # P_s (gauge)
    nozzle_diameter_m: float = 0.5e-3  # D_n
    flapper_gap_m: float = 80e-6  # x_m, null gap (< D_n/4 keeps the curtain-area model valid)
    discharge_nozzle: float = 0.6  # C_qn
    discharge_orifice: float = 0.8  # C_qo
    chamber_volume_m3: float = 2.0e-6  # V_a = V_b
    bulk_modulus_pa: float = 0.56e6  # beta of air, isentropic at ~4 bar abs
    air_density_kgpm3: float = 1.2  # rho_air, constant (paper's incompressible-orifice form)
    lever_ratio: float = 2.0  # l2/l1, eq. 4
    stack_gain_m_per_v: float = 0.1e-6  # a-hat, eq. 5
    stack_offset_m: float = 0.0  # b-hat
    stack_gain_bound_m_per_v: float = 0.02e-6  # phi1: |a - a-hat| <= phi1 (eq. 6)
    stack_offset_bound_m: float = 2.0e-6  # phi2: |b - b-hat| <= phi2
    area_ratio: float = 15.0  # A1/A2 (air piston / oil piston)
    eta_b: float = 0.5  # influence of master-cylinder pressure during braking (paper: 0.5)
    brake_line_tau_s: float = 0.002  # tau2 = R_Br * C_Br, << tau1
    pass_through_tau_s: float = 0.002  # master cylinder -> wheel cylinder with the modulator bypassed

    @property
    def orifice_area_m2(self) -> float:
        """A_o chosen for the symmetric null P_0 = P_s/2: C_qo*A_o = C_qn*pi*D_n*x_m (Merritt)."""
        return (
            self.discharge_nozzle
            * math.pi
            * self.nozzle_diameter_m
            * self.flapper_gap_m
            / self.discharge_orifice
        )

    @property
    def null_pressure_pa(self) -> float:
        return 0.5 * self.supply_pressure_pa

    @property
    def null_flow_m3ps(self) -> float:
        """Q_0 = C_qn*pi*D_n*x_m*sqrt(2*P_0/rho) per side at the null."""
        return (
            self.discharge_nozzle
            * math.pi
            * self.nozzle_diameter_m
            * self.flapper_gap_m
            * math.sqrt(2.0 * self.null_pressure_pa / self.air_density_kgpm3)
        )

    @property
    def c1_per_s(self) -> float:
        """C1 = beta*K_c/V with K_c = Q_0/P_0 (eq. 3); tau1 = 1/C1."""
        k_c = self.null_flow_m3ps / self.null_pressure_pa
        return self.bulk_modulus_pa * k_c / self.chamber_volume_m3

    @property
    def c2_pa_per_m_s(self) -> float:
        """C2 = 2*beta*K_x/V with K_x = Q_0/x_m (eq. 3)."""
        return (
            2.0 * self.bulk_modulus_pa * self.null_flow_m3ps / (self.flapper_gap_m * self.chamber_volume_m3)
        )

    @property
    def valve_tau_s(self) -> float:
        """tau1 = 1/C1, the pneumatic valve's time constant (~20 ms)."""
        return 1.0 / self.c1_per_s

    @property
    def tau_s(self) -> float:
        """tau of the reduced first-order model (eq. 12): tau1 + tau2 keeps the first moment of eq. 11."""
        return self.valve_tau_s + self.brake_line_tau_s

    def gain_pa_per_v(self, stack_gain_m_per_v: float | None = None) -> float:
        """K_v = (A1/A2)*(C2/C1)*(l2/l1)*a: brake pressure per volt in steady state."""
        a = self.stack_gain_m_per_v if stack_gain_m_per_v is None else stack_gain_m_per_v
        return self.area_ratio * (self.c2_pa_per_m_s / self.c1_per_s) * self.lever_ratio * a

    def offset_pa(self, master_pressure_pa: float, stack_offset_m: float | None = None) -> float:
        """P_off = eta_B*P_mc + (A1/A2)*(C2/C1)*(l2/l1)*b (eq. 12)."""
        b = self.stack_offset_m if stack_offset_m is None else stack_offset_m
        return (
            self.eta_b * master_pressure_pa
            + self.area_ratio * (self.c2_pa_per_m_s / self.c1_per_s) * self.lever_ratio * b
        )


@dataclass(frozen=True, slots=True)
class AmplifierParams:
    """Piezostack amplifier: output limits, slew rate and small-signal bandwidth.

    A stack is a capacitor (I = C dV/dt), so the slew rate is the amplifier's current limit
    divided by the stack capacitance; bandwidth is modelled as a first-order lag.
    """

    voltage_min_v: float = -350.0
    voltage_max_v: float = 350.0
    slew_rate_vps: float = 2.0e5  # 0.2 V/us: 2 A into a 10 uF stack
    bandwidth_hz: float = 2000.0  # first-order small-signal bandwidth (ideal-ish at ABS time scales)
    discharge_tau_s: float = 0.010  # bleed-resistor discharge when the output is disabled
    # Act on the ECU's ABS_Status.PzDischReq (discharge through the resistor while it holds), as a real
    # amplifier does. The ECU node sends ABS_Status in the period its request changes (not only every
    # 10 ms), so after INIT / PASSIVE the stale request costs one command, not up to 10 ms of them
    # (docs/can.md section 1.1). False: the plant as before, the request ignored.
    discharge_on_request: bool = True

    @property
    def lag_tau_s(self) -> float:
        return 1.0 / (2.0 * math.pi * self.bandwidth_hz)


@dataclass(frozen=True, slots=True)
class WheelSpeedSensorParams:
    """Active wheel-speed sensor on a tone ring, read by edge-period measurement.

    The sensor interface timestamps tooth edges with ``timer_resolution_s`` and reports, once per
    control period (each :meth:`plant_sim.sensors.WheelSpeedSensors.sample`), the speed from the edges
    seen in that period (or the last valid period's speed when no new edge arrived).  ``latency_s``
    delays the report; tooth pitch error and timer jitter model the noise.
    """

    teeth: int = 48
    timer_resolution_s: float = 1.0e-6
    latency_s: float = 0.0
    pitch_error_rad: float = 0.0005  # std-dev of each tooth's position error (0.4 % of the 7.5 deg pitch)
    edge_jitter_s: float = 2.0e-6  # std-dev of edge timing noise (sensor switching + interface)
    min_speed_radps: float = 0.5  # below this, edges are too far apart: reported as 0


@dataclass(frozen=True, slots=True)
class PressureSensorParams:
    """Brake- and master-cylinder pressure sensors (piezoresistive, 0..250 bar class)."""

    noise_pa: float = 0.05e5  # std-dev of white noise (0.05 bar)
    resolution_pa: float = 1.0e4  # 0.1 bar ADC/CAN quantum
    range_max_pa: float = 250.0e5
    latency_s: float = 0.0


@dataclass(frozen=True, slots=True)
class AccelerometerParams:
    """Longitudinal accelerometer in the ECU/airbag cluster."""

    noise_mps2: float = 0.05  # std-dev of white noise
    bias_mps2: float = 0.0  # zero-point error after the ECU's standstill calibration
    resolution_mps2: float = 0.01
    latency_s: float = 0.0


@dataclass(frozen=True, slots=True)
class SensorParams:
    wss: WheelSpeedSensorParams = field(default_factory=WheelSpeedSensorParams)
    pressure: PressureSensorParams = field(default_factory=PressureSensorParams)
    accel: AccelerometerParams = field(default_factory=AccelerometerParams)


@dataclass(frozen=True, slots=True)
class StackUncertainty:
    """Actual stack coefficients of one run: a = a-hat + gamma1*phi1, b = b-hat + gamma2*phi2 (eq. 6).

    |gamma| <= 1 per wheel; the controller only knows a-hat and b-hat.
    """

    gamma1: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    gamma2: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for g in (*self.gamma1, *self.gamma2):
            if not -1.0 <= g <= 1.0:
                raise ValueError(f"stack uncertainty ratios must be within [-1, 1], got {g}")


@dataclass(frozen=True, slots=True)
class PlantParams:
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    brake: BrakeParams = field(default_factory=BrakeParams)
    valve: ValveParams = field(default_factory=ValveParams)
    amplifier: AmplifierParams = field(default_factory=AmplifierParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    uncertainty: StackUncertainty = field(default_factory=StackUncertainty)
    substeps: int = 2  # integrator sub-steps per control period (h = 0.5 ms; tests/test_dynamics.py)
