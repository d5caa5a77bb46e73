/*
 * abs_expf.h - the project's own single-precision exp for the float build of the core.
 *
 * Why not libm expf: glibc (host) and newlib (arm-none-eabi) expf differ in the last bit for some
 * arguments, so a host float build and the board would not compute the same commands; newlib's also pulls
 * in errno (~1 KB). This one is plain C99 float arithmetic (no libm, no tables, no globals), so every
 * IEEE-754 single-precision target compiled with -ffp-contract=off gets the same bits.
 *
 * Accuracy: within 2 ulp of exp over the normal range (checked against the double exp in
 * tests/test_core_backends.py); exp(NaN) = NaN, exp(+inf) = +inf, exp(-inf) = +0, overflow -> +inf,
 * results below FLT_MIN are subnormal or 0.
 */
#ifndef ABS_EXPF_H
#define ABS_EXPF_H

#ifdef __cplusplus
extern "C" {
#endif

float abs_core_expf(float x);

#ifdef __cplusplus
}
#endif

#endif /* ABS_EXPF_H */
