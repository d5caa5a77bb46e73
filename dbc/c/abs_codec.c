/*
 * abs_codec.c - table-driven CAN signal codec; the contract is in abs_codec.h.
 */
#include "abs_codec.h"

#include <math.h>

#include "abs_e2e.h"

/* Round half to even of q, |q| < 2^30 (guaranteed by the clamp and the generator's check): truncate toward
 * zero by conversion, then look at the fraction, which the subtraction gives exactly (q and its integer part
 * share the exponent range). Same result as Python's round() and as dbc/_ccodec.c's round_half_even(). */
static int32_t round_half_even(abs_codec_real_t q)
{
    int32_t t = (int32_t)q;
    const abs_codec_real_t frac = q - (abs_codec_real_t)t;
    const abs_codec_real_t half = (abs_codec_real_t)0.5f;
    if (frac > half) {
        t = t + 1;
    } else if (frac < -half) {
        t = t - 1;
    } else if ((frac == half) && ((t % 2) != 0)) {
        t = t + 1;
    } else if ((frac == -half) && ((t % 2) != 0)) {
        t = t - 1;
    } else {
        /* nearer to t, or a tie with t even */
    }
    return t;
}

uint32_t abs_codec_encode(const abs_codec_signal_t *signal, abs_codec_real_t x)
{
    uint32_t bits;
    if (x != x) {
        bits = signal->nan_bits;
    } else if (x < signal->minimum) {
        bits = signal->min_bits;
    } else if (x > signal->maximum) {
        bits = signal->max_bits;
    } else {
        int32_t r;
        /* deliberate duplicate: dbc/_ccodec.c's encode_signal() (host, double, tables built at import);
         * this is the board's (float or double, const tables, no CPython); docs/porting.md section 4 */
        if (signal->kind == ABS_CODEC_IDENTITY) {
            r = round_half_even(x);
        } else if (signal->kind == ABS_CODEC_SCALE) {
            r = round_half_even(x / signal->scale);
        } else {
            r = round_half_even((x - signal->offset) / signal->scale);
        }
        bits = (uint32_t)r & signal->mask; /* two's complement of a negative code, modulo 2^32 */
    }
    return bits;
}

abs_codec_real_t abs_codec_decode(const abs_codec_signal_t *signal, uint32_t bits)
{
    abs_codec_real_t v;
    if (signal->has_sna && (bits == signal->sna_bits)) {
        v = (abs_codec_real_t)NAN;
    } else {
        abs_codec_real_t raw;
        if ((bits & signal->sign) != 0u) {
            /* negative two's-complement code: bits - 2^length, as minus its magnitude 2^length - bits
             * (modulo 2^32, so a 32-bit signal works too); exact for codes below 2^24 in float, always in
             * double */
            const uint32_t magnitude = (signal->sign << 1u) - bits;
            raw = -(abs_codec_real_t)magnitude;
        } else {
            raw = (abs_codec_real_t)bits;
        }
        if (signal->kind == ABS_CODEC_IDENTITY) {
            v = raw;
        } else if (signal->kind == ABS_CODEC_SCALE) {
            v = raw * signal->scale;
        } else {
            v = (raw * signal->scale) + signal->offset;
        }
    }
    return v;
}

static uint64_t encode_from(const abs_codec_message_t *message, const abs_codec_real_t values[], uint8_t first)
{
    uint64_t u = 0u;
    uint8_t i;
    for (i = first; i < message->n_signals; i++) {
        const abs_codec_signal_t *s = &message->signals[i];
        const uint64_t bits = (uint64_t)abs_codec_encode(s, values[i]);
        u |= bits << s->start;
    }
    return u;
}

static void store(uint8_t frame[], uint8_t length, uint64_t u)
{
    uint8_t k;
    for (k = 0u; k < length; k++) {
        const uint32_t shift = 8u * (uint32_t)k;
        frame[k] = (uint8_t)((u >> shift) & 0xFFu);
    }
}

void abs_codec_pack(const abs_codec_message_t *message, const abs_codec_real_t values[], uint8_t frame[])
{
    store(frame, message->length, encode_from(message, values, 0u));
}

void abs_codec_pack_protected(const abs_codec_message_t *message, const abs_codec_real_t values[],
                              uint8_t frame[], uint8_t counter)
{
    store(frame, message->length, encode_from(message, values, (uint8_t)ABS_CODEC_E2E_SIGNALS));
    abs_e2e_p11_protect(frame, (size_t)message->length, message->e2e_data_id, counter);
}

void abs_codec_unpack(const abs_codec_message_t *message, const uint8_t frame[], abs_codec_real_t values[])
{
    uint64_t u = 0u;
    uint8_t i;
    uint8_t k = message->length;
    while (k > 0u) {
        k--;
        u = (u << 8u) | (uint64_t)frame[k];
    }
    for (i = 0u; i < message->n_signals; i++) {
        const abs_codec_signal_t *s = &message->signals[i];
        values[i] = abs_codec_decode(s, (uint32_t)((u >> s->start) & (uint64_t)s->mask));
    }
}
