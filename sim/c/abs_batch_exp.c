/*
 * abs_batch_exp.c - exp() for the Monte Carlo batch extension (sim._cbatch) without glibc's errno wrapper, C99
 * (host only; the board's code never links this file).
 *
 * The batch loop calls exp() about 12 times per vehicle and period (the plant's tyre curve, 8; the core's
 * nominal curve, 4). On glibc, exp() is a wrapper that calls the implementation (__ieee754_exp, chosen at load
 * time for the processor) and then checks the result to set errno; the same implementation is exported as
 * __exp_finite, a compatibility symbol kept for programs linked before glibc 2.31. Same function, same result
 * for every argument, bit for bit: the wrapper only reads its result (tests/test_batch.py compares the loop
 * with the numpy reference and the scalar core word for word). Skipping the wrapper takes about 5 % off the
 * CPU time of a stop (A/B in one process over the same chunks, identical tables).
 *
 * setup.py links sim._cbatch with -Wl,--wrap=exp on Linux: every exp() call of its objects (the plant's
 * abs_batch_plant.c, the core's abs_core.c, the noise's slow path) becomes a call of __wrap_exp below, and
 * __real_exp is libm's exp(). Anywhere else than glibc on x86-64 (the one measured here) the wrapper calls
 * libm's exp() itself: slower by a jump, the same results.
 */
#include <math.h>

double __wrap_exp(double x);
double __real_exp(double x);

#if defined(__GLIBC__) && defined(__x86_64__)
extern double __exp_finite(double x);
__asm__(".symver __exp_finite,__exp_finite@GLIBC_2.15");

double __wrap_exp(double x)
{
    return __exp_finite(x);
}
#else
double __wrap_exp(double x)
{
    return __real_exp(x);
}
#endif
