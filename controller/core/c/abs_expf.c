/*
 * abs_expf.c - deterministic single-precision exp (see abs_expf.h for why and how accurate).
 *
 * Method: x = k*ln2 + r with k = round(x/ln2) and |r| <= ln2/2, r computed in two parts (Cody-Waite:
 * LN2_HI has 9 trailing zero bits, so k*LN2_HI is exact for |k| <= 150); exp(r) by its Taylor polynomial
 * of degree 7 in Horner form (truncation error below 6e-9 relative); the result scaled by 2^k built
 * from its IEEE bit pattern (in two steps where 2^k alone would be subnormal).
 */
#include "abs_expf.h"

#include <stdint.h>
#include <string.h>

#define EXPF_LOG2E (1.44269502f)
#define EXPF_LN2_HI (0.693359375f)      /* 0x3f318000 */
#define EXPF_LN2_LO (-2.12194440e-4f)   /* ln2 - LN2_HI */
#define EXPF_MAX_ARG (88.7228394f)      /* above: exp overflows float */
#define EXPF_MIN_ARG (-103.972084f)     /* below: exp underflows to 0 */
#define EXPF_SUBNORMAL_SHIFT (64)

#define EXPF_INF_BITS (0x7f800000u)

static float from_bits(uint32_t bits)
{
    float f;
    (void)memcpy(&f, &bits, sizeof f);
    return f;
}

/* 2^e for -126 <= e <= 127, from its bit pattern. */
static float pow2_normal(int32_t e)
{
    return from_bits(((uint32_t)(e + 127)) << 23);
}

float abs_core_expf(float x)
{
    float result;
    if (!(x == x)) { /* NaN */
        result = x;
    } else if (x > EXPF_MAX_ARG) {
        result = from_bits(EXPF_INF_BITS);
    } else if (x < EXPF_MIN_ARG) {
        result = 0.0f;
    } else {
        const float kf = x * EXPF_LOG2E;
        const int32_t k = (int32_t)((kf >= 0.0f) ? (kf + 0.5f) : (kf - 0.5f));
        const float kr = (float)k;
        const float r = (x - (kr * EXPF_LN2_HI)) - (kr * EXPF_LN2_LO);
        /* exp(r) = 1 + r + r^2/2! + ... + r^7/7!, Horner form */
        float poly = 1.98412701e-4f;          /* 1/7! */
        poly = 1.38888892e-3f + (r * poly); /* 1/6! */
        poly = 8.33333377e-3f + (r * poly); /* 1/5! */
        poly = 4.16666679e-2f + (r * poly); /* 1/4! */
        poly = 1.66666672e-1f + (r * poly); /* 1/3! */
        poly = 0.5f + (r * poly);
        poly = 1.0f + (r * poly);
        poly = 1.0f + (r * poly);
        if (k > 127) {
            result = (poly * pow2_normal(127)) * pow2_normal(k - 127);
        } else if (k < -126) {
            result = (poly * pow2_normal(k + EXPF_SUBNORMAL_SHIFT)) * pow2_normal(-EXPF_SUBNORMAL_SHIFT);
        } else {
            result = poly * pow2_normal(k);
        }
    }
    return result;
}
