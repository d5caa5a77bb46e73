/*
 * abs_time.h - wrap-safe arithmetic on the board's free-running uint32_t microsecond clock (C99).
 *
 * The clock (abs_hal_time_us() on the ECU node, the amplifier board's equivalent) counts microseconds
 * and wraps every 2^32 us = 4294.97 s = 71.6 min, which a car reaches on every longer drive: every
 * comparison of two clock readings must therefore be done on their difference modulo 2^32, never on the
 * readings themselves ("now >= deadline" is wrong for the 2^31 us after each wrap). Unsigned
 * subtraction in C is defined modulo 2^32, so these helpers have no undefined or implementation-defined
 * behaviour and no branch on the wrap.
 *
 * Validity (what the caller guarantees):
 *   - abs_time_elapsed_us(now, since): the true elapsed time is less than 2^32 us (71.6 min). A node
 *     that can leave a timestamp untouched for longer (a timeout that may never fire) must refresh it
 *     (e.g. saturate: once a timeout has fired, latch the verdict instead of comparing again later).
 *   - abs_time_reached(now, deadline): |now - deadline| < 2^31 us (35.8 min): deadlines are set at
 *     most 2^31 - 1 us ahead and checked at least every 2^31 us after they pass.
 *
 * Who calls them: anyone, any context (ISR or task): pure functions of their arguments, no state.
 * Python reference: the same modulo-2^32 arithmetic in piezo_amp/safety.py (elapsed_us, reached);
 * tests/test_board_utils.py checks both across the wrap.
 */
#ifndef ABS_TIME_H
#define ABS_TIME_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Half the clock range: differences at or beyond it read as "in the past" / "before". */
#define ABS_TIME_HALF_RANGE_US (0x80000000u)

/* Microseconds from since_us to now_us, modulo 2^32 (correct across one wrap of the clock). */
static inline uint32_t abs_time_elapsed_us(uint32_t now_us, uint32_t since_us)
{
    return now_us - since_us;
}

/* The clock reading delay_us after now_us (wraps like the clock); delay_us < 2^31. */
static inline uint32_t abs_time_deadline_us(uint32_t now_us, uint32_t delay_us)
{
    return now_us + delay_us;
}

/* True once now_us is at or after deadline_us (within half the clock range either side). */
static inline bool abs_time_reached(uint32_t now_us, uint32_t deadline_us)
{
    return (uint32_t)(now_us - deadline_us) < ABS_TIME_HALF_RANGE_US;
}

/* Microseconds left until deadline_us, 0 once it is reached (for a sleep or a timer compare value). */
static inline uint32_t abs_time_remaining_us(uint32_t now_us, uint32_t deadline_us)
{
    return abs_time_reached(now_us, deadline_us) ? 0u : (uint32_t)(deadline_us - now_us);
}

/* True when more than timeout_us have passed since since_us (strictly more: a frame exactly
 * timeout_us old is still in time, as the Python node's "now - last > timeout"). */
static inline bool abs_time_expired(uint32_t now_us, uint32_t since_us, uint32_t timeout_us)
{
    return abs_time_elapsed_us(now_us, since_us) > timeout_us;
}

#ifdef __cplusplus
}
#endif

#endif /* ABS_TIME_H */
