/*
 * abs_codec.h - the board's CAN signal codec (C99): pack and unpack DBC signals from const tables,
 * encoding exactly as the Python codec does (dbc/codec.py's generated pack / unpack).
 *
 * Why not cantools' generated C alone: its default encoders truncate instead of rounding (100.3 V ->
 * 100.0 V where dbc.codec gives 100.5 V), none clamps to the DBC range (400 V goes out as 400 V), and they
 * convert +-inf and NaN to an integer, which is undefined behaviour in C. This codec is the
 * same algorithm as dbc.codec and dbc/_ccodec.c, per signal:
 *     NaN          -> the SNA code if the signal has one, else its initial value
 *     x < minimum  -> the raw code of minimum;   x > maximum -> the raw code of maximum (+-inf included)
 *     otherwise    -> round half to even of (x - offset) / scale (x / scale without offset, x itself for
 *                     identity signals: the three cases of the Python code, so the bits are the same)
 * and decodes raw * scale + offset, NaN for the SNA code.
 *
 * Tables: dbc/c/abs_piezo_tables.{h,c}, generated from dbc/abs_piezo.dbc by python -m dbc.gen_c_tables
 * (nothing hand-typed; tests/test_board_codec.py checks they are up to date).
 *
 * abs_codec_real_t: double unless ABS_CODEC_REAL_FLOAT (the board). Double build: bit-identical to the
 * Python codec for every value (NaN, +-inf, out of range, rounding ties; tests/test_board_codec.py). Float
 * build: the same codes for NaN, infinities, out-of-range values and every value whose quotient is exact in
 * float; elsewhere the float quotient may round to the neighbouring code (at most 1 LSB, measured in the
 * test) because (x - offset) / scale is computed in float. No libm: rounding is done on the integer part.
 *
 * Limits (checked by the generator): classic CAN (<= 8 bytes), Intel byte order, integer signals of at most
 * 32 bits whose raw limits fit in +-2^30, so every conversion is defined.
 * No dynamic memory, no recursion, no globals but the const tables. Any context (pure functions).
 */
#ifndef ABS_CODEC_H
#define ABS_CODEC_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* deliberate duplicate: each board module selects its own precision (controller/core/c/abs_core.h too) */
#ifdef ABS_CODEC_REAL_FLOAT
typedef float abs_codec_real_t;
#define ABS_CODEC_REAL(d, f) (f)
#else
typedef double abs_codec_real_t;
#define ABS_CODEC_REAL(d, f) (d)
#endif

#define ABS_CODEC_E2E_SIGNALS (3u) /* CRC, CNT, DataIDNib open every protected message */

/* Conversion cases of dbc.codec.SignalSpec.phys_kind */
#define ABS_CODEC_IDENTITY (0u)
#define ABS_CODEC_SCALE (1u)
#define ABS_CODEC_AFFINE (2u)

typedef struct {
    abs_codec_real_t scale;
    abs_codec_real_t offset;
    abs_codec_real_t minimum; /* physical range; below / above it the limit code is sent */
    abs_codec_real_t maximum;
    uint32_t mask;     /* length ones */
    uint32_t sign;     /* 1 << (length - 1) for signed signals, 0 otherwise */
    uint32_t min_bits; /* raw code (masked) written for x < minimum */
    uint32_t max_bits; /* ... for x > maximum */
    uint32_t nan_bits; /* ... for NaN: SNA or the initial value */
    uint32_t sna_bits; /* SNA code (masked), valid if has_sna */
    uint8_t start;     /* bit position, Intel order */
    uint8_t kind;      /* ABS_CODEC_IDENTITY / _SCALE / _AFFINE */
    bool has_sna;
} abs_codec_signal_t;

typedef struct {
    uint32_t frame_id;
    uint8_t length;     /* DLC */
    uint8_t n_signals;
    bool protected_e2e; /* signals 0..2 are CRC, CNT, DataIDNib */
    uint16_t e2e_data_id;
    const abs_codec_signal_t *signals;
} abs_codec_message_t;

/* Raw code (masked to the signal's length) of the physical value x. */
uint32_t abs_codec_encode(const abs_codec_signal_t *signal, abs_codec_real_t x);
/* Physical value of the raw code bits (NaN for the SNA code). */
abs_codec_real_t abs_codec_decode(const abs_codec_signal_t *signal, uint32_t bits);

/* Every signal of values[0..n_signals-1] into frame[0..length-1] (dbc.codec MessageCodec.pack). */
void abs_codec_pack(const abs_codec_message_t *message, const abs_codec_real_t values[], uint8_t frame[]);
/* The payload signals (values[3..]) plus E2E P11 counter, Data-ID nibble and CRC (MessageCodec.pack_protected
 * with the sender's counter); the caller advances its counter with abs_e2e_next_counter(). */
void abs_codec_pack_protected(const abs_codec_message_t *message, const abs_codec_real_t values[],
                              uint8_t frame[], uint8_t counter);
/* Every signal of frame[0..length-1] into values[] (check DLC and E2E first: abs_e2e_p11_check()). */
void abs_codec_unpack(const abs_codec_message_t *message, const uint8_t frame[], abs_codec_real_t values[]);

#ifdef __cplusplus
}
#endif

#endif /* ABS_CODEC_H */
