/*
 * abs_batch_plant.h - one vehicle of the vectorised Monte Carlo plant, C99 (host only, not board code).
 *
 * C port of plant_sim/batch.py (the readable reference): abs_batch_plant_step() is BatchPlant.step() for
 * one vehicle, i.e. one column j of its (4, N) / (N,) arrays, operation for operation and in the same
 * order (amplifier clamp / lag / slew, eq. 12 pressures with the exact exponential update or
 * pass-through, Burckhardt friction, the exact load-transfer loop of plant_sim.dynamics, linearly implicit
 * Euler on the wheels with the analytic mu', static lock at zero wheel speed, trapezoidal distance and the
 * extrapolated stop at STOP_SPEED_MPS). abs_batch_burckhardt() is plant_sim.batch.burckhardt_mu_and_slope().
 * Any change to the model is made in both, in the same commit; tests/test_batch.py runs the same checks
 * against both (bit-identical in double when the reference's np.exp is libm's exp, see below).
 *
 * Who calls it: sim/c/abs_batch_loop.c, once per control period for a group of up to ABS_BATCH_LANES running
 * vehicles (abs_batch_plant_step_lanes; it owns the period loop); sim/_cbatch.c exposes abs_batch_plant_step()
 * (one vehicle: the same code with one lane) to the parity tests. Sample time: params->period_s, integrated in
 * params->substeps fixed sub-steps of h_s.
 *
 * Arithmetic: double, -ffp-contract=off, no -ffast-math; exp() is libm's (CPython's math.exp). numpy's
 * np.exp on x86 with AVX-512 is its own SIMD routine, which differs from libm in the last bit for a few
 * per cent of the arguments, so on such machines the C and numpy backends agree to rounding, not bit for
 * bit; with libm's exp in the reference they are bit-identical (tests/test_batch.py does that swap).
 *
 * Memory: nothing allocated, no globals; all state is in the abs_batch_vehicle_t passed in (the host keeps
 * the N structs in one numpy structured array laid out with sim._cbatch.layout()).
 * Units: SI with the unit in the name. Wheel order FL, FR, RL, RR.
 */
#ifndef ABS_BATCH_PLANT_H
#define ABS_BATCH_PLANT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_BATCH_N_WHEELS 4
#define ABS_BATCH_LANES 4 /* vehicles stepped in lockstep by abs_batch_plant_step_lanes() */

/* Shared by all vehicles of a batch (plant_sim.batch.BatchPlant's params, surface, maneuver, period). The
 * per-vehicle parameters (plant_sim.batch.VehicleSpread) are in abs_batch_vehicle_t. */
typedef struct {
    double period_s;          /* control period T */
    double h_s;               /* sub-step T / substeps */
    uint32_t substeps;
    /* amplifier (plant_sim.amplifier): clamp, first-order lag factor 1 - exp(-h/tau), slew per sub-step */
    double voltage_min_v;
    double voltage_max_v;
    double lag_alpha;
    double max_dv_v;
    /* valve, eq. 12: P_off = eta_b*P_mc + stack part (per wheel, in the vehicle) */
    double eta_b;
    double decay_pass_through;  /* exp(-h/tau_pt) per sub-step, modulator bypassed */
    /* wheel and brake */
    double wheel_radius_m;
    double wheel_inertia_kgm2;
    double brake_gain_nm_per_pa;
    /* Burckhardt curve mu = c1 (1 - exp(-c2 s)) - c3 s: c2 (c1, c3 per vehicle) */
    double c2;
    /* vehicle, eqs. 13-17 (plant_sim.dynamics; mass and geometry per vehicle) */
    double g_mps2;
    double drag_n_per_mps2;
    /* driver: BrakeManeuver.master_pressure */
    double master_pressure_pa;
    double onset_s;
    double rise_time_s;
    /* constants of the reference: dynamics.SLIP_SPEED_EPS_MPS, plant.STOP_SPEED_MPS */
    double slip_speed_eps_mps;
    double stop_speed_mps;
} abs_batch_plant_params_t;

/* One vehicle: the column j of BatchPlant's arrays (same names) and its own parameters. */
typedef struct {
    /* parameters of this vehicle: BatchPlant.vehicle (VehicleArrays), .curve (CurveArrays), .decay_modulate */
    double mass_kg;
    double h_cg_m;
    double l_front_m;
    double l_rear_m;
    double wheelbase_m;
    double c1;
    double c3;
    double c1c2;            /* c1 * c2 */
    double decay_modulate;  /* exp(-h/tau) per sub-step, first-order valve (tau depends on P_s) */
    /* state */
    double speed_mps;
    double distance_m;
    double ax_mps2;
    double stop_time_s;      /* NaN until stopped */
    double stop_distance_m;  /* NaN until stopped */
    double wheel_speed_radps[ABS_BATCH_N_WHEELS];
    double brake_pressure_pa[ABS_BATCH_N_WHEELS];
    double stack_voltage_v[ABS_BATCH_N_WHEELS];
    double wheel_accel_radps2[ABS_BATCH_N_WHEELS];
    double valve_gain_pa_per_v[ABS_BATCH_N_WHEELS];  /* K_v(a) with this vehicle's stack gain (eq. 6, 12) */
    double offset_pa[ABS_BATCH_N_WHEELS];            /* stack part of P_off with its stack offset */
    uint8_t stopped;
} abs_batch_vehicle_t;

/* BrakeManeuver.master_pressure(t_s), Pa. */
double abs_batch_master_pressure(const abs_batch_plant_params_t *p, double t_s);

/* burckhardt_mu_and_slope() for one slip of vehicle v: *mu = mu(slip) (odd in slip), *slope = mu'(|slip|). */
void abs_batch_burckhardt(const abs_batch_plant_params_t *p, const abs_batch_vehicle_t *v, double slip, double *mu,
                          double *slope);

/* BatchPlant.step() for one vehicle starting at t_s with the commands held over the period; returns the
 * time after the period (t_s plus substeps times h_s, summed as the reference does) and sets *newly to 1
 * if the vehicle stopped in it. */
double abs_batch_plant_step(const abs_batch_plant_params_t *p, abs_batch_vehicle_t *v, double t_s,
                            const double voltage_v[ABS_BATCH_N_WHEELS], const uint8_t modulate[ABS_BATCH_N_WHEELS],
                            uint8_t *newly);

/* BatchPlant.step() for `lanes` (1..ABS_BATCH_LANES) vehicles v[0..lanes-1] at once, all starting at t_s (the
 * batch's vehicles share the clock), each with its own commands voltage_v[l][0..3], modulate[l][0..3] held over
 * the period; newly[l] = 1 if vehicle l stopped in it. Each vehicle's arithmetic is abs_batch_plant_step()'s
 * (the same words whatever the grouping); returns the time after the period. */
double abs_batch_plant_step_lanes(const abs_batch_plant_params_t *p, abs_batch_vehicle_t *const v[ABS_BATCH_LANES],
                                  uint32_t lanes, double t_s, const double *const voltage_v[ABS_BATCH_LANES],
                                  const uint8_t *const modulate[ABS_BATCH_LANES], uint8_t newly[ABS_BATCH_LANES]);

/* numpy's maximum / minimum: NaN in either argument gives NaN (C's fmax/fmin would drop it). */
static inline double abs_batch_max(double a, double b)
{
    return (a >= b || a != a) ? a : b;
}

static inline double abs_batch_min(double a, double b)
{
    return (a <= b || a != a) ? a : b;
}

#ifdef __cplusplus
}
#endif

#endif /* ABS_BATCH_PLANT_H */
