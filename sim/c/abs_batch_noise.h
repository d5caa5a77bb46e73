/*
 * abs_batch_noise.h - counter-based standard normals for the Monte Carlo batch's sensor noise, C99 (host only).
 *
 * C port of sim/batch_noise.py (the readable reference, with the construction and its rationale): SplitMix64
 * outputs of a per-vehicle key indexed by (period, word), turned into normals by a 256-layer ziggurat
 * (Marsaglia & Tsang 2000; 8 bits layer, 1 bit sign, 23 bits abscissa; wedge test and exact tail, libm's exp
 * and log on that slow path). A draw is a pure function of (key, period, row), so the C loop draws in the
 * period loop, only for the periods a vehicle runs, and equals the reference's block draws bit for bit
 * (tests/test_batch.py).
 *
 * Who calls it: sim/c/abs_batch_loop.c once per period of a vehicle with noise; sim/_cbatch.c (normals())
 * for the tests. The tables are computed once by sim.batch_noise (one place) and passed in.
 * Memory: nothing allocated, no globals. Arithmetic: double, -ffp-contract=off.
 */
#ifndef ABS_BATCH_NOISE_H
#define ABS_BATCH_NOISE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_BATCH_NOISE_LAYERS 256
#define ABS_BATCH_NOISE_ROWS 10      /* 0-3 wheel speeds, 4-7 brake pressures, 8 accelerometer, 9 master */
#define ABS_BATCH_NOISE_WORDS 8u     /* SplitMix64 outputs reserved per period (5 used) */
#define ABS_BATCH_NOISE_MAX_ATTEMPTS 255u

/* sim.batch_noise.TABLES and R. */
typedef struct {
    uint32_t ki[ABS_BATCH_NOISE_LAYERS]; /* fast acceptance: abscissa bits below ki[layer] */
    double wi[ABS_BATCH_NOISE_LAYERS];   /* abscissa per unit of the 23 bits */
    double fi[ABS_BATCH_NOISE_LAYERS];   /* density exp(-x^2/2) at the layer's edge */
    double r;                            /* right edge of the base layer, R */
    double inv_r;                        /* 1/R */
} abs_batch_noise_tables_t;

/* sim.batch_noise.splitmix64(seed, i). */
uint64_t abs_batch_noise_splitmix64(uint64_t seed, uint64_t i);

/* sim.batch_noise.normal_slow(key, period, row, word): the normal of one 32-bit word, slow path included. */
double abs_batch_noise_normal(const abs_batch_noise_tables_t *t, uint64_t key, uint32_t period, uint32_t row,
                              uint32_t word);

/* The ABS_BATCH_NOISE_ROWS normals of vehicle `key` in `period` (sim.batch_noise.normals, one row of it). */
void abs_batch_noise_period(const abs_batch_noise_tables_t *t, uint64_t key, uint32_t period,
                            double out[ABS_BATCH_NOISE_ROWS]);

#ifdef __cplusplus
}
#endif

#endif /* ABS_BATCH_NOISE_H */
