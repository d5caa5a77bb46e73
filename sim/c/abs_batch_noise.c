/*
 * abs_batch_noise.c - C port of sim/batch_noise.py (contract in abs_batch_noise.h).
 *
 * The expressions are the reference's, operation for operation (uint64_t arithmetic wraps as Python's
 * `& MASK64`; int-to-double conversions are exact below 2^53).
 */
#include "sim/c/abs_batch_noise.h"

#include <math.h>
#include <string.h>

#define GOLDEN 0x9E3779B97F4A7C15ull
#define RETRY_BASE 0x8000000000000000ull

static inline uint64_t mix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

uint64_t abs_batch_noise_splitmix64(uint64_t seed, uint64_t i)
{
    return mix64(seed + (i + 1u) * GOLDEN);
}

/* x with its sign bit flipped if `neg` (= -x, the reference's np.where(sign, -x, x)) without a branch: the sign
 * is a fair coin, a branch on it is mispredicted every other draw */
static inline double negate_if(double x, uint32_t neg)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    bits ^= (uint64_t)neg << 63;
    memcpy(&x, &bits, sizeof x);
    return x;
}

/* (w + 1/2) / 2^32: a uniform in (0, 1) */
static inline double uniform32(uint32_t w)
{
    return ((double)w + 0.5) * 0x1p-32;
}

double abs_batch_noise_normal(const abs_batch_noise_tables_t *t, uint64_t key, uint32_t period, uint32_t row,
                              uint32_t word)
{
    const uint64_t base = RETRY_BASE + ((uint64_t)period * 16u + row) * 256u;
    uint32_t attempt = 0u;
    for (;;) {
        const uint32_t idx = word & 0xFFu;
        const uint32_t rabs = word >> 9;
        const uint32_t neg = (word >> 8) & 1u;
        const double x = negate_if((double)rabs * t->wi[idx], neg);
        if (rabs < t->ki[idx] || attempt >= ABS_BATCH_NOISE_MAX_ATTEMPTS) {
            return x;
        }
        if (idx == 0u) { /* the tail beyond R (Marsaglia 1964): exact */
            while (attempt < ABS_BATCH_NOISE_MAX_ATTEMPTS) {
                attempt++;
                const uint64_t z = abs_batch_noise_splitmix64(key, base + attempt);
                const double xx = -log(uniform32((uint32_t)(z & 0xFFFFFFFFu))) * t->inv_r;
                const double yy = -log(uniform32((uint32_t)(z >> 32)));
                if (yy + yy > xx * xx) {
                    return (neg != 0u) ? -(t->r + xx) : t->r + xx;
                }
            }
            return x;
        }
        attempt++;
        const uint64_t z = abs_batch_noise_splitmix64(key, base + attempt);
        const double y = t->fi[idx] + uniform32((uint32_t)(z & 0xFFFFFFFFu)) * (t->fi[idx - 1u] - t->fi[idx]);
        if (y < exp(-0.5 * x * x)) {
            return x;
        }
        word = (uint32_t)(z >> 32); /* rejected in the wedge: a new candidate from the draw's other half */
    }
}

void abs_batch_noise_period(const abs_batch_noise_tables_t *t, uint64_t key, uint32_t period,
                            double out[ABS_BATCH_NOISE_ROWS])
{
    const uint64_t first = (uint64_t)period * ABS_BATCH_NOISE_WORDS;
    for (uint32_t j = 0u; j < (uint32_t)(ABS_BATCH_NOISE_ROWS / 2); j++) {
        const uint64_t z = abs_batch_noise_splitmix64(key, first + j);
        const uint32_t w[2] = {(uint32_t)(z & 0xFFFFFFFFu), (uint32_t)(z >> 32)};
        for (uint32_t h = 0u; h < 2u; h++) {
            const uint32_t row = 2u * j + h;
            const uint32_t word = w[h];
            const uint32_t idx = word & 0xFFu;
            const uint32_t rabs = word >> 9;
            if (rabs < t->ki[idx]) { /* the fast path, about 99 % of draws */
                out[row] = negate_if((double)rabs * t->wi[idx], (word >> 8) & 1u);
            } else {
                out[row] = abs_batch_noise_normal(t, key, period, row, word);
            }
        }
    }
}
