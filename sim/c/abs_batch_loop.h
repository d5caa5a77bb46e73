/*
 * abs_batch_loop.h - the Monte Carlo closed loop for a group of vehicles over a block of periods, C99 (host only).
 *
 * C port of the period of sim/batch.py (the readable reference, sim.batch._period): sample the plant
 * (ideal sensors plus white noise, abs_batch_noise.c), step the controller core (controller/core/c/abs_core.c,
 * the board's C, unchanged), accumulate the figures of the stop (slip error, eq. 33 margin, peak command,
 * longest lock) and step the plant (plant_sim/c/abs_batch_plant.c). Vehicles are independent, so the
 * loop runs a group of ABS_BATCH_LANES vehicles through all the periods of a block before the next group,
 * in lockstep so that their plant steps interleave (abs_batch_plant_step_lanes); the results are the
 * reference's period-major ones, every word (tests/test_batch.py).
 *
 * Who calls it: sim/_cbatch.c (run_block), with the GIL released, once per block and group of running vehicles.
 * Sample time: plant->period_s. Memory: nothing allocated; all state is in the structs passed in.
 */
#ifndef ABS_BATCH_LOOP_H
#define ABS_BATCH_LOOP_H

#include <stddef.h>
#include <stdint.h>

#include "controller/core/c/abs_core.h"
#include "plant_sim/c/abs_batch_plant.h"
#include "sim/c/abs_batch_noise.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Figures constants shared by the batch (sim.batch.run_batch). */
typedef struct {
    double target_slip;          /* the road's peak slip, the slip RMS reference */
    double window_start_s;       /* brake onset + SLIP_RMS_START_S */
    double window_min_speed_mps; /* SLIP_RMS_MIN_SPEED_MPS: window while speed >= it, locks while > it */
    double c_lambda_per_s;       /* eq. 33: f' = C e2 */
    double eta_per_s2;           /* eq. 33: 1 % of K */
    double k_eff_per_s2;         /* K/(1 + alpha C T) */
    double pedal_on_pa;          /* pedal pressed while P_mc > this (2 bar) */
    double wheel_noise_radps;    /* standard deviations at noise_scale 1 */
    double pressure_noise_pa;
    double accel_noise_mps2;
} abs_batch_loop_params_t;

/* Per-vehicle figures and constants (sim.batch._Figures, one column). */
typedef struct {
    double sq_err[ABS_BATCH_N_WHEELS];   /* sum of (slip - target)^2 over the window */
    double count;                        /* periods in the window */
    double margin_per_s2;                /* min over checked instants of K_eff - eq. 33 bound (inf: none) */
    double peak_voltage_v;
    double lock_run[ABS_BATCH_N_WHEELS]; /* periods each wheel has stood still so far */
    double lock_max[ABS_BATCH_N_WHEELS];
    double dg[ABS_BATCH_N_WHEELS];       /* |Delta g| */
    double df_v[ABS_BATCH_N_WHEELS];     /* |Delta f| * V */
    double inv_1_dg[ABS_BATCH_N_WHEELS]; /* 1/(1 - |Delta g|) */
    double noise_scale;
    uint32_t noise_key[2];               /* the vehicle's noise key, low and high 32 bits (sim.batch_noise) */
    uint8_t modulated;                   /* the ABS modulated some wheel inside the window */
} abs_batch_figures_t;

/* Run the vehicles v[0..lanes-1] (1 <= lanes <= ABS_BATCH_LANES, each with its figures, core state, inputs and
 * outputs at the same index) in lockstep for up to `periods` periods from t0_s (period index k0 of the batch);
 * each vehicle leaves the group after the period in which it stops. noise: the ziggurat's tables (NULL:
 * noise-free); the normals of period k are drawn for fig[l]->noise_key at period index k0 + k
 * (abs_batch_noise_period). A vehicle's results are those of running it alone: the lanes share only the
 * clock. Returns the number of periods run. */
/* deliberate duplicate: the prototype of the definition in abs_batch_loop.c (a C header's nature) */
uint32_t abs_batch_loop_run(const abs_batch_loop_params_t *lp, const abs_batch_plant_params_t *pp,
                            const abs_core_params_t *cp, abs_batch_vehicle_t *const v[ABS_BATCH_LANES],
                            abs_batch_figures_t *const fig[ABS_BATCH_LANES],
                            abs_core_state_t *const state[ABS_BATCH_LANES],
                            abs_core_inputs_t *const in[ABS_BATCH_LANES],
                            abs_core_outputs_t *const out[ABS_BATCH_LANES],
                            uint32_t lanes, const abs_batch_noise_tables_t *noise, uint32_t k0, uint32_t periods,
                            double t0_s);

#ifdef __cplusplus
}
#endif

#endif /* ABS_BATCH_LOOP_H */
