/*
 * abs_dtc.c - DTC memory (see abs_dtc.h); port of controller/safety/dtc.py, line by line.
 */
#include "abs_dtc.h"

#define LETTER_C (1u)
#define LETTER_U (3u)
#define WSS_CODES {0x0035u, 0x0040u, 0x0045u, 0x0050u} /* GM wheel-speed sensor codes FL, FR, RL, RR */
#define PRS_CODES {0x0131u, 0x0132u, 0x0133u, 0x0134u} /* brake-pressure sensors (project codes) */
#define AMP_CODES {0x1001u, 0x1002u, 0x1003u, 0x1004u} /* piezo channels (manufacturer range C1xxx) */
#define COM_CODES {0x1100u, 0u, 0u, 0u}                /* U1100 + receive slot */
#define ONE(code) {(code), 0u, 0u, 0u}

/* CONFIRM_S = 0.1 s: testFailed this long in the operation cycle -> confirmedDTC */
#define CONFIRM_S ABS_DTC_R(0.1)
#ifdef ABS_CORE_REAL_FLOAT
#define ABS_DTC_R(x) (x##f)
#else
#define ABS_DTC_R(x) (x)
#endif

const abs_fault_class_t ABS_FAULT_TABLE[ABS_FK_COUNT] = {
    {ABS_FK_COM_TIMEOUT, ABS_REACTION_PASSIVE, 0u, ABS_DTC_FDC_MAX, LETTER_U, 1u, COM_CODES, 0x87u, 1u},
    {ABS_FK_COM_E2E, ABS_REACTION_PASSIVE, 0u, ABS_DTC_FDC_MAX, LETTER_U, 1u, COM_CODES, 0x83u, 1u},
    {ABS_FK_COM_COUNTER, ABS_REACTION_PASSIVE, 0u, ABS_DTC_FDC_MAX, LETTER_U, 1u, COM_CODES, 0x82u, 1u},
    {ABS_FK_WSS_SIGNAL, ABS_REACTION_WHEEL, 0u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 4u, WSS_CODES, 0x29u, 0u},
    {ABS_FK_WSS_ERRATIC, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_MAX, LETTER_C, 4u, WSS_CODES, 0x0Fu, 0u},
    {ABS_FK_WSS_DROPOUT, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_MAX, LETTER_C, 4u, WSS_CODES, 0x18u, 0u},
    {ABS_FK_WSS_SPREAD, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_MAX, LETTER_C, 4u, WSS_CODES, 0x64u, 0u},
    {ABS_FK_PRS_SIGNAL, ABS_REACTION_WHEEL, 0u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 4u, PRS_CODES, 0x29u, 0u},
    {ABS_FK_PRS_PLAUSIBILITY, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_MAX, LETTER_C, 4u, PRS_CODES, 0x64u, 0u},
    /* SAE J2012 failure type 0x26: "signal rate of change below threshold" */
    {ABS_FK_PRS_STUCK, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_MAX, LETTER_C, 4u, PRS_CODES, 0x26u, 0u},
    {ABS_FK_MC_SIGNAL, ABS_REACTION_PASSIVE, 0u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 1u, ONE(0x0136u), 0x29u, 0u},
    {ABS_FK_ACC_SIGNAL, ABS_REACTION_SENSOR, 0u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 1u, ONE(0x0190u), 0x29u, 0u},
    {ABS_FK_AMP_TRACKING, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_MAX, LETTER_C, 4u, AMP_CODES, 0x92u, 0u},
    {ABS_FK_AMP_OPEN_LOAD, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 4u, AMP_CODES, 0x13u, 0u},
    {ABS_FK_AMP_SHORT, ABS_REACTION_FAILSAFE, 1u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 4u, AMP_CODES, 0x11u, 0u},
    {ABS_FK_AMP_DEGRADED, ABS_REACTION_WHEEL, 1u, ABS_DTC_FDC_STEP_SAMPLE, LETTER_C, 4u, AMP_CODES, 0x1Cu, 0u},
    {ABS_FK_DEADLINE, ABS_REACTION_FAILSAFE, 1u, ABS_DTC_FDC_MAX, LETTER_C, 1u, COM_CODES, 0x47u, 0u},
    {ABS_FK_INTERNAL, ABS_REACTION_FAILSAFE, 1u, ABS_DTC_FDC_MAX, LETTER_C, 1u, COM_CODES, 0x49u, 0u},
    /* U0001: the own CAN controller; 0x88 is SAE J2012's "bus off", 0x8F the project's error passive */
    {ABS_FK_CAN_ERROR_PASSIVE, ABS_REACTION_WARNING, 0u, ABS_DTC_FDC_MAX, LETTER_U, 1u, ONE(0x0001u), 0x8Fu, 0u},
    {ABS_FK_CAN_BUS_OFF, ABS_REACTION_PASSIVE, 0u, ABS_DTC_FDC_MAX, LETTER_U, 1u, ONE(0x0001u), 0x88u, 0u},
    /* C1101-47: J2012 0x47 "watchdog / safety uC failure", DEADLINE's failure type and reaction */
    {ABS_FK_WATCHDOG_RESET, ABS_REACTION_FAILSAFE, 1u, ABS_DTC_FDC_MAX, LETTER_C, 1u, ONE(0x1101u), 0x47u, 0u},
};

uint32_t abs_dtc_number(uint32_t letter, uint32_t code, uint32_t failure_type)
{
    return (((letter << 14u) | code) << 8u) | failure_type;
}

/* round() of a value in [0, 2^31) as Python does it (half to even), without libm (named apart from
 * dbc/c/abs_codec.c's round_half_even, which rounds abs_codec_real_t: MISRA 5.9); int32_t conversions
 * are single FPU instructions on the board (int64_t ones are libgcc calls through double). */
static int32_t dtc_round_half_even(real_t x)
{
    int32_t t = (int32_t)x;
    const real_t frac = x - (real_t)t;
    if (frac > ABS_DTC_R(0.5)) {
        t += 1;
    } else if ((frac == ABS_DTC_R(0.5)) && ((t % 2) != 0)) {
        t += 1;
    } else {
        /* rounds down */
    }
    return t;
}

int32_t abs_dtc_init(abs_dtc_memory_t *dtcs, uint32_t n_slots, real_t period_s)
{
    int32_t rc = -1;
    if (n_slots <= ABS_RX_MAX_SLOTS) {
        uint32_t m = 0u;
        uint32_t k;
        for (k = 0u; k <= ABS_FK_MAX; k++) {
            dtcs->base[k] = 0u;
        }
        for (k = 0u; k < ABS_FK_COUNT; k++) {
            const abs_fault_class_t *fc = &ABS_FAULT_TABLE[k];
            const uint32_t n = (fc->per_slot != 0u) ? n_slots : (uint32_t)fc->n_codes;
            uint32_t i;
            dtcs->base[fc->kind] = (uint8_t)m;
            for (i = 0u; i < n; i++) {
                const uint32_t code = (fc->per_slot != 0u) ? ((uint32_t)fc->codes[0] + i) : (uint32_t)fc->codes[i];
                dtcs->kind[m] = fc->kind;
                dtcs->index[m] = (int8_t)i;
                dtcs->number[m] = abs_dtc_number(fc->letter, code, fc->failure_type);
                dtcs->step[m] = fc->fdc_step_up;
                dtcs->reaction[m] = fc->reaction;
                dtcs->latch_cfg[m] = (int8_t)fc->latched;
                dtcs->wheel_of[m] = (fc->n_codes == 4u) ? (int8_t)i : (int8_t)-1;
                dtcs->fdc[m] = 0;
                dtcs->status[m] = (uint8_t)ABS_DTC_ST_INITIAL;
                dtcs->latched[m] = 0;
                dtcs->failed_periods[m] = 0;
                dtcs->first_failed_ns[m] = -1;
                dtcs->raw[m] = 0;
                m++;
            }
        }
        dtcs->n_entries = (uint8_t)m;
        const real_t confirm = CONFIRM_S / period_s;
        /* a period below 0.1 s / 2^31 (47 ps) confirms at once: never a real configuration */
        dtcs->confirm_periods = (confirm < ABS_DTC_R(2.0e9)) ? (int64_t)dtc_round_half_even(confirm) : (int64_t)1;
        dtcs->last_dtc = 0u;
        dtcs->last_dtc_status = 0;
        dtcs->last_e = -1;
        dtcs->active_dtcs = 0;
        rc = 0;
    }
    return rc;
}

void abs_dtc_clear_raw(abs_dtc_memory_t *dtcs)
{
    uint32_t e;
    for (e = 0u; e < (uint32_t)dtcs->n_entries; e++) {
        dtcs->raw[e] = 0;
    }
}

void abs_dtc_debounce(abs_dtc_memory_t *dtcs, int64_t now_ns)
{
    const uint32_t failed_or_lamp = ABS_DTC_ST_TEST_FAILED | ABS_DTC_ST_WARNING_INDICATOR;
    const uint32_t not_completed = ABS_DTC_ST_NOT_COMPLETED_SINCE_CLEAR | ABS_DTC_ST_NOT_COMPLETED_THIS_CYCLE;
    int32_t active = 0;
    uint32_t e;
    for (e = 0u; e < (uint32_t)dtcs->n_entries; e++) {
        const int32_t r = (int32_t)dtcs->raw[e];
        uint32_t st = (uint32_t)dtcs->status[e];
        /* Fast path: an entry passed and settled; nothing below would change it. */
        const uint8_t settled = ((r <= 0) && ((st & failed_or_lamp) == 0u) && (dtcs->latched[e] == 0) &&
                                 ((r == 0) || ((dtcs->fdc[e] == ABS_DTC_FDC_MIN) &&
                                               ((st & ABS_DTC_ST_INITIAL) == 0u)))) ? 1u : 0u;
        if (settled == 0u) {
            if (r > 0) {
                /* Dem counter-based debounce with "jump up": a failing sample restarts from 0 */
                int32_t f = (int32_t)dtcs->fdc[e];
                f = ((f > 0) ? f : 0) + (int32_t)dtcs->step[e];
                if (f >= ABS_DTC_FDC_MAX) {
                    f = ABS_DTC_FDC_MAX;
                    if ((st & ABS_DTC_ST_TEST_FAILED) == 0u) {
                        st |= ABS_DTC_ST_TEST_FAILED | ABS_DTC_ST_FAILED_THIS_CYCLE | ABS_DTC_ST_PENDING |
                              ABS_DTC_ST_FAILED_SINCE_CLEAR;
                        if (dtcs->first_failed_ns[e] < 0) {
                            dtcs->first_failed_ns[e] = now_ns;
                        }
                        if (dtcs->latch_cfg[e] != 0) {
                            dtcs->latched[e] = 1;
                        }
                        dtcs->last_dtc = dtcs->number[e];
                        dtcs->last_e = (int32_t)e;
                    }
                }
                dtcs->fdc[e] = (int16_t)f;
                st &= (~not_completed) & 0xFFu;
            } else if (r < 0) {
                int32_t f = (int32_t)dtcs->fdc[e] - ABS_DTC_FDC_STEP_DOWN;
                if (f <= ABS_DTC_FDC_MIN) {
                    f = ABS_DTC_FDC_MIN;
                    st &= (~ABS_DTC_ST_TEST_FAILED) & 0xFFu;
                }
                dtcs->fdc[e] = (int16_t)f;
                st &= (~not_completed) & 0xFFu;
            } else {
                /* not tested: FDC unchanged */
            }
            if ((st & ABS_DTC_ST_TEST_FAILED) != 0u) {
                dtcs->failed_periods[e] += 1;
                if (dtcs->failed_periods[e] >= dtcs->confirm_periods) {
                    st |= ABS_DTC_ST_CONFIRMED;
                }
            }
            if (((st & ABS_DTC_ST_TEST_FAILED) != 0u) || (dtcs->latched[e] != 0)) {
                st |= ABS_DTC_ST_WARNING_INDICATOR;
                active += 1;
            } else {
                st &= (~ABS_DTC_ST_WARNING_INDICATOR) & 0xFFu;
            }
            dtcs->status[e] = (uint8_t)st;
        }
    }
    dtcs->active_dtcs = active;
    if (dtcs->last_e >= 0) {
        dtcs->last_dtc_status = (int32_t)dtcs->status[dtcs->last_e];
    }
}
