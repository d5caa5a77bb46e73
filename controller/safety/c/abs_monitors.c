/*
 * abs_monitors.c - plausibility monitors (see abs_monitors.h); port of controller/safety/monitors.py,
 * line by line (same operations in the same order: the double build rounds exactly like the reference).
 */
#include "abs_monitors.h"

#ifdef ABS_CORE_REAL_FLOAT
#define ABS_R(x) (x##f)
#else
#define ABS_R(x) (x)
#endif

#define N_WHEELS (4u)
/* Wheel-speed jump: physical bound (brake + peak tyre torque over inertia) plus a sensor margin. */
#define WSS_JUMP_MARGIN_RADPS ABS_R(3.0)
/* GM "erratic": >= 20 km/h within 10 ms (folded at compile time, as Python folds it at import) */
#define WSS_ERRATIC_MPS2 ((real_t)((20.0 / 3.6) / 0.010))
#define WSS_GAP_S ABS_R(0.05)
#define TWO_PI ABS_R(6.283185307179586) /* the reference's literal */
#define WSS_SPREAD_MPS ABS_R(2.0)
#define WSS_SPREAD_RATIO ABS_R(0.3)
#define WSS_ZERO_MPS ABS_R(0.1)
#define WSS_DROPOUT_OTHERS_MPS ((real_t)(8.0 / 3.6))
#define WSS_DROPOUT_SPREAD_MPS ((real_t)(11.0 / 3.6))
#define PRS_RESIDUAL_PA ABS_R(40.0e5)
#define PRS_RESIDUAL_GAIN ABS_R(0.3)
#define PASS_THROUGH_TAU_S ABS_R(0.005)
/* Stuck reading: band of 10 x the sensor noise / 5 quanta; swing 3.3 x the largest fault-free one */
#define PRS_STUCK_BAND_PA ABS_R(0.5e5)
#define PRS_STUCK_SWING_PA ABS_R(20.0e5)
#define AMP_TRACK_V ABS_R(40.0)
#define ERRATIC_COUNT_CAP (100)

void abs_monitors_init(abs_monitors_t *mon, const abs_safety_params_t *p)
{
    uint32_t i;
    abs_monitors_set_params(mon, p);
    for (i = 0u; i < N_WHEELS; i++) {
        mon->ws_prev[i] = ABS_R(0.0);
        mon->ws_prev_ns[i] = -1;
        mon->erratic_n[i] = 0;
        mon->erratic_last_ns[i] = 0;
        mon->erratic_hit[i] = 0;
        mon->zero_since_ns[i] = -1;
        mon->fast_since_ns[i] = -1;
        mon->prs_bad_since_ns[i] = -1;
        mon->p_hat[i] = ABS_R(0.0);
        mon->p_cmd[i] = ABS_R(0.0);
        mon->stk_ref_pa[i] = ABS_R(0.0);
        mon->stk_lo_pa[i] = ABS_R(0.0);
        mon->stk_hi_pa[i] = ABS_R(0.0);
        mon->stk_since_ns[i] = -1;
        mon->track_bad[i] = 0;
        mon->track_fail[i] = 0;
        mon->cmd_mod[i] = 0;
    }
    for (i = 0u; i < (N_WHEELS * ABS_MON_CMD_HISTORY); i++) {
        mon->cmd_hist[i] = ABS_R(0.0);
    }
    mon->p_init = 0;
    mon->cmd_idx = 0;
    mon->dl_prev = 0;
    mon->dl_run = 0;
    mon->stalls_prev = 0;
}

void abs_monitors_set_params(abs_monitors_t *mon, const abs_safety_params_t *p)
{
    /* wheel angular acceleration bound: full-scale brake torque + peak tyre torque (mu 1.2, front load
     * at 1 g deceleration), over the wheel inertia */
    const real_t fn_max = ((p->mass_kg / (ABS_R(2.0) * (p->l_front_m + p->l_rear_m))) * p->g_mps2) *
                          (p->l_rear_m + p->h_cg_m);
    const real_t torque = (p->brake_gain_nm_per_pa * p->max_pressure_pa) + ((ABS_R(1.2) * fn_max) * p->wheel_radius_m);
    const real_t dt = p->period_s;
    mon->params = *p;
    mon->wheel_accel_max_radps2 = torque / p->wheel_inertia_kgm2;
    mon->wheel_erratic_radps2 = WSS_ERRATIC_MPS2 / p->wheel_radius_m;
    mon->w_max_radps = p->max_speed_mps / p->wheel_radius_m;
    mon->pitch_rad = (p->wss_teeth > ABS_R(0.0)) ? (TWO_PI / p->wss_teeth) : ABS_R(0.0);
    mon->a_mod = dt / (p->valve_tau_s + dt);
    mon->a_pt = dt / (PASS_THROUGH_TAU_S + dt);
}

void abs_monitors_wheel_sample(abs_monitors_t *mon, uint32_t wheel, real_t w_radps, int64_t now_ns)
{
    const int64_t prev_ns = mon->ws_prev_ns[wheel];
    /* dt_ns beyond INT32_MAX (2.1 s) is far beyond WSS_GAP_S: the reference skips the check there too, and
     * the int32_t conversion is one instruction on the FPU (an int64_t one is a libgcc call) */
    if ((prev_ns >= 0) && (now_ns > prev_ns) && ((now_ns - prev_ns) <= (int64_t)INT32_MAX)) {
        const int32_t dt_ns = (int32_t)(now_ns - prev_ns);
        const real_t dt = (real_t)dt_ns * ABS_R(1e-9);
        if (dt < WSS_GAP_S) {
            const real_t prev = mon->ws_prev[wheel];
            /* how old the information of the previous reading can be: a tooth interval once that is longer
             * than two sample spacings (held / decaying tone-ring reading), at most WSS_GAP_S */
            real_t age = dt;
            real_t limit;
            real_t jump;
            if ((prev * (dt + dt)) < mon->pitch_rad) {
                age = ((prev * WSS_GAP_S) <= mon->pitch_rad) ? WSS_GAP_S : (mon->pitch_rad / prev);
            }
            limit = (mon->wheel_erratic_radps2 * age) + WSS_JUMP_MARGIN_RADPS;
            jump = w_radps - prev;
            if (jump < ABS_R(0.0)) {
                jump = -jump;
            }
            if (jump > limit) {
                uint8_t big;
                if ((now_ns - mon->erratic_last_ns[wheel]) > ABS_MON_WSS_ERRATIC_WINDOW_NS) {
                    mon->erratic_n[wheel] = 0;
                }
                mon->erratic_last_ns[wheel] = now_ns;
                if (mon->erratic_n[wheel] < ERRATIC_COUNT_CAP) {
                    mon->erratic_n[wheel] = (int8_t)(mon->erratic_n[wheel] + 1);
                }
                big = (jump > ((mon->wheel_accel_max_radps2 * age) + WSS_JUMP_MARGIN_RADPS)) ? 1u : 0u;
                if ((big != 0u) || (mon->erratic_n[wheel] >= ABS_MON_WSS_ERRATIC_COUNT)) {
                    mon->erratic_hit[wheel] = 1;
                }
            }
        }
    }
    mon->ws_prev[wheel] = w_radps;
    mon->ws_prev_ns[wheel] = now_ns;
}

void abs_monitors_amp_sample(abs_monitors_t *mon, uint32_t wheel, real_t meas_v)
{
    /* SNA (NaN): a bad frame, debounced like a far reading (3 frames, docs/reliability.md) */
    real_t best = ABS_R(1.0e9);
    if (meas_v == meas_v) {
        uint32_t k;
        for (k = 0u; k < ABS_MON_CMD_HISTORY; k++) {
            real_t d = meas_v - mon->cmd_hist[(N_WHEELS * k) + wheel];
            if (d < ABS_R(0.0)) {
                d = -d;
            }
            if (d < best) {
                best = d;
            }
        }
    }
    if (best > AMP_TRACK_V) {
        if (mon->track_bad[wheel] < ABS_MON_AMP_TRACK_FRAMES) {
            mon->track_bad[wheel] = (int8_t)(mon->track_bad[wheel] + 1);
        }
    } else {
        mon->track_bad[wheel] = 0;
    }
    mon->track_fail[wheel] = (mon->track_bad[wheel] >= ABS_MON_AMP_TRACK_FRAMES) ? (int8_t)1 : (int8_t)0;
}

void abs_monitors_command_sent(abs_monitors_t *mon, const real_t voltage_v[4], const int8_t modulate[4])
{
    const uint32_t base = N_WHEELS * (uint32_t)mon->cmd_idx;
    uint32_t i;
    for (i = 0u; i < N_WHEELS; i++) {
        mon->cmd_hist[base + i] = voltage_v[i];
        mon->cmd_mod[i] = modulate[i];
    }
    uint32_t next = (uint32_t)mon->cmd_idx + 1u;
    next %= ABS_MON_CMD_HISTORY;
    mon->cmd_idx = (int32_t)next;
}

void abs_monitors_check_communication(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t now_ns,
                                      const abs_rx_checker_t *rx)
{
    const uint32_t b_to = dtcs->base[ABS_FK_COM_TIMEOUT];
    const uint32_t b_e2e = dtcs->base[ABS_FK_COM_E2E];
    const uint32_t b_cnt = dtcs->base[ABS_FK_COM_COUNTER];
    uint32_t slot;
    (void)mon;
    for (slot = 0u; slot < ABS_RX_N_COM_SLOTS; slot++) {
        int8_t st;
        if (slot >= (uint32_t)rx->n_slots) {
            break; /* a checker with fewer slots than the supervised messages (tests only) */
        }
        if (rx->seen[slot] != 0) {
            dtcs->raw[b_to + slot] = (abs_rx_check_fresh(rx, slot, now_ns) != 0u) ? (int8_t)-1 : (int8_t)1;
        }
        st = rx->sm[slot];
        if (st != ABS_RX_SM_NODATA) {
            dtcs->raw[b_e2e + slot] = (st == ABS_RX_SM_INVALID) ? (int8_t)1 : (int8_t)-1;
            dtcs->raw[b_cnt + slot] = (rx->bucket[slot] >= ABS_RX_MAX_WRONG_COUNTERS) ? (int8_t)1 : (int8_t)-1;
        }
    }
}

uint8_t abs_monitors_check_wheel_and_pressure_signals(abs_monitors_t *mon, abs_dtc_memory_t *dtcs,
                                                      const abs_rx_status_t *status,
                                                      const abs_core_inputs_t *signals, uint8_t ok_front,
                                                      uint8_t ok_rear, uint8_t ok_pressure)
{
    const uint32_t b_wss = dtcs->base[ABS_FK_WSS_SIGNAL];
    const uint32_t b_err = dtcs->base[ABS_FK_WSS_ERRATIC];
    const uint32_t b_prs = dtcs->base[ABS_FK_PRS_SIGNAL];
    const real_t w_max = mon->w_max_radps;
    const real_t p_max = mon->params.max_pressure_pa;
    uint8_t all_ws = ((ok_front != 0u) && (ok_rear != 0u)) ? 1u : 0u;
    uint32_t i;
    for (i = 0u; i < N_WHEELS; i++) {
        const uint8_t ok_wheel = (i < 2u) ? ok_front : ok_rear;
        if (ok_wheel != 0u) {
            const real_t w = signals->wheel_speed_radps[i];
            if ((status->wss_sna[i] != 0) || (!((ABS_R(0.0) <= w) && (w <= w_max)))) {
                dtcs->raw[b_wss + i] = 1;
                all_ws = 0u;
            } else {
                dtcs->raw[b_wss + i] = -1;
            }
            dtcs->raw[b_err + i] = (mon->erratic_hit[i] != 0) ? (int8_t)1 : (int8_t)-1;
            mon->erratic_hit[i] = 0;
        }
        if (ok_pressure != 0u) {
            const real_t x = signals->brake_pressure_pa[i];
            dtcs->raw[b_prs + i] = ((status->prs_sna[i] != 0) || (!((ABS_R(0.0) <= x) && (x <= p_max))))
                                       ? (int8_t)1 : (int8_t)-1;
        }
    }
    return all_ws;
}

void abs_monitors_check_wheel_speeds(abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t now_ns,
                                     const real_t ws[4])
{
    const uint32_t b_spread = dtcs->base[ABS_FK_WSS_SPREAD];
    const uint32_t b_dropout = dtcs->base[ABS_FK_WSS_DROPOUT];
    const real_t r_m = mon->params.wheel_radius_m;
    uint32_t i;
    for (i = 0u; i < N_WHEELS; i++) {
        /* spread: faster than every other wheel beyond what braking slip explains */
        real_t hi_other = ABS_R(0.0);
        uint32_t j;
        for (j = 0u; j < N_WHEELS; j++) {
            if ((j != i) && (ws[j] > hi_other)) {
                hi_other = ws[j];
            }
        }
        if (((ws[i] - hi_other) * r_m) > (WSS_SPREAD_MPS + ((WSS_SPREAD_RATIO * hi_other) * r_m))) {
            if (mon->fast_since_ns[i] < 0) {
                mon->fast_since_ns[i] = now_ns;
            }
            dtcs->raw[b_spread + i] = ((now_ns - mon->fast_since_ns[i]) >= ABS_MON_WSS_SPREAD_NS) ? (int8_t)1
                                                                                                  : (int8_t)-1;
        } else {
            mon->fast_since_ns[i] = -1;
            dtcs->raw[b_spread + i] = -1;
        }
        if ((ws[i] * r_m) >= WSS_ZERO_MPS) {
            mon->zero_since_ns[i] = -1;
            dtcs->raw[b_dropout + i] = -1;
        } else {
            real_t lo = ABS_R(1.0e9);
            real_t hi = ABS_R(-1.0);
            for (j = 0u; j < N_WHEELS; j++) {
                if (j != i) {
                    const real_t v = ws[j] * r_m;
                    if (v < lo) {
                        lo = v;
                    }
                    if (v > hi) {
                        hi = v;
                    }
                }
            }
            if ((lo > WSS_DROPOUT_OTHERS_MPS) && ((hi - lo) < WSS_DROPOUT_SPREAD_MPS)) {
                if (mon->zero_since_ns[i] < 0) {
                    mon->zero_since_ns[i] = now_ns;
                }
                dtcs->raw[b_dropout + i] = ((now_ns - mon->zero_since_ns[i]) >= ABS_MON_WSS_DROPOUT_NS)
                                               ? (int8_t)1 : (int8_t)-1;
            } else {
                mon->zero_since_ns[i] = -1; /* premise not met: not tested */
            }
        }
    }
}

uint8_t abs_monitors_check_vehicle_signals(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs,
                                           const abs_rx_status_t *status, const abs_core_inputs_t *signals)
{
    const real_t mc = signals->master_pressure_pa;
    const real_t a = signals->accel_mps2;
    const real_t a_max = mon->params.max_accel_mps2;
    const uint8_t mc_bad = ((status->mc_sna != 0) || (!((ABS_R(0.0) <= mc) && (mc <= mon->params.max_pressure_pa))))
                               ? 1u : 0u;
    const uint8_t acc_bad = ((status->acc_sna != 0) || (!(((-a_max) <= a) && (a <= a_max)))) ? 1u : 0u;
    dtcs->raw[dtcs->base[ABS_FK_MC_SIGNAL]] = (mc_bad != 0u) ? (int8_t)1 : (int8_t)-1;
    dtcs->raw[dtcs->base[ABS_FK_ACC_SIGNAL]] = (acc_bad != 0u) ? (int8_t)1 : (int8_t)-1;
    return (mc_bad == 0u) ? 1u : 0u;
}

void abs_monitors_check_pressure_model(abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t now_ns,
                                       const abs_core_inputs_t *signals)
{
    const abs_safety_params_t *n = &mon->params;
    const uint32_t b_prs = dtcs->base[ABS_FK_PRS_PLAUSIBILITY];
    const uint32_t b_stk = dtcs->base[ABS_FK_PRS_STUCK];
    const uint32_t newest = N_WHEELS * (((uint32_t)mon->cmd_idx + ABS_MON_CMD_HISTORY - 1u) % ABS_MON_CMD_HISTORY);
    const real_t pmc = signals->master_pressure_pa;
    const real_t level = n->valve_offset_pa + (n->eta_b * pmc);
    uint32_t i;
    for (i = 0u; i < N_WHEELS; i++) {
        const real_t pm = signals->brake_pressure_pa[i];
        const real_t vc = mon->cmd_hist[newest + i];
        const int8_t mod = mon->cmd_mod[i];
        real_t v = signals->stack_voltage_v[i];
        real_t kv;
        real_t r;
        real_t pc;
        real_t d;
        if (mon->p_init == 0) {
            mon->p_hat[i] = pm;
            mon->p_cmd[i] = pm;
        }
        if (v != v) { /* SNA: the last command instead */
            v = vc;
        }
        kv = n->valve_gain_pa_per_v * v;
        if (mod != 0) {
            real_t target = kv + level;
            if (target < ABS_R(0.0)) {
                target = ABS_R(0.0);
            }
            mon->p_hat[i] += mon->a_mod * (target - mon->p_hat[i]);
            target = (n->valve_gain_pa_per_v * vc) + level;
            if (target < ABS_R(0.0)) {
                target = ABS_R(0.0);
            }
            mon->p_cmd[i] += mon->a_mod * (target - mon->p_cmd[i]);
        } else {
            mon->p_hat[i] += mon->a_pt * (pmc - mon->p_hat[i]);
            mon->p_cmd[i] += mon->a_pt * (pmc - mon->p_cmd[i]);
        }
        r = pm - mon->p_hat[i];
        if (r < ABS_R(0.0)) {
            r = -r;
        }
        if (kv < ABS_R(0.0)) {
            kv = -kv;
        }
        if (r > (PRS_RESIDUAL_PA + (PRS_RESIDUAL_GAIN * kv))) {
            if (mon->prs_bad_since_ns[i] < 0) {
                mon->prs_bad_since_ns[i] = now_ns;
            }
            dtcs->raw[b_prs + i] = ((now_ns - mon->prs_bad_since_ns[i]) >= ABS_MON_PRS_RESIDUAL_NS) ? (int8_t)1
                                                                                                    : (int8_t)-1;
        } else {
            mon->prs_bad_since_ns[i] = -1;
            dtcs->raw[b_prs + i] = -1;
        }
        pc = mon->p_cmd[i];
        d = pm - mon->stk_ref_pa[i];
        if (d < ABS_R(0.0)) {
            d = -d;
        }
        if ((mod == 0) || (mon->p_init == 0) || (d > PRS_STUCK_BAND_PA)) {
            /* a new band around the reading: it moved, the model restarted, or pass-through (not tested) */
            mon->stk_ref_pa[i] = pm;
            mon->stk_lo_pa[i] = pc;
            mon->stk_hi_pa[i] = pc;
            mon->stk_since_ns[i] = -1;
            if (mod != 0) {
                dtcs->raw[b_stk + i] = -1;
            }
        } else {
            if (pc < mon->stk_lo_pa[i]) {
                mon->stk_lo_pa[i] = pc;
            }
            if (pc > mon->stk_hi_pa[i]) {
                mon->stk_hi_pa[i] = pc;
            }
            if ((mon->stk_hi_pa[i] - mon->stk_lo_pa[i]) > PRS_STUCK_SWING_PA) {
                if (mon->stk_since_ns[i] < 0) {
                    mon->stk_since_ns[i] = now_ns;
                }
                dtcs->raw[b_stk + i] = ((now_ns - mon->stk_since_ns[i]) >= ABS_MON_PRS_STUCK_NS) ? (int8_t)1
                                                                                                 : (int8_t)-1;
            } else {
                dtcs->raw[b_stk + i] = -1;
            }
        }
    }
    mon->p_init = 1;
}

void abs_monitors_reset_pressure_model(abs_monitors_t *mon)
{
    uint32_t i;
    mon->p_init = 0;
    for (i = 0u; i < N_WHEELS; i++) {
        mon->prs_bad_since_ns[i] = -1;
        mon->stk_since_ns[i] = -1;
    }
}

void abs_monitors_check_amplifier_tracking(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs)
{
    const uint32_t b_trk = dtcs->base[ABS_FK_AMP_TRACKING];
    uint32_t i;
    for (i = 0u; i < N_WHEELS; i++) {
        dtcs->raw[b_trk + i] = (mon->track_fail[i] != 0) ? (int8_t)1 : (int8_t)-1;
    }
}

void abs_monitors_check_amplifier_faults(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs,
                                         const abs_rx_status_t *status)
{
    const uint32_t b_open = dtcs->base[ABS_FK_AMP_OPEN_LOAD];
    const uint32_t b_short = dtcs->base[ABS_FK_AMP_SHORT];
    const uint32_t b_deg = dtcs->base[ABS_FK_AMP_DEGRADED];
    uint32_t i;
    (void)mon;
    for (i = 0u; i < N_WHEELS; i++) {
        const int32_t c = (int32_t)status->amp_fault_code[i];
        dtcs->raw[b_open + i] = (c == ABS_AMP_CODE_OPEN) ? (int8_t)1 : (int8_t)-1;
        dtcs->raw[b_short + i] = ((c == ABS_AMP_CODE_SHORT) || (c == ABS_AMP_CODE_OVER_CURRENT)) ? (int8_t)1
                                                                                                 : (int8_t)-1;
        dtcs->raw[b_deg + i] = (c > ABS_AMP_CODE_OVER_CURRENT) ? (int8_t)1 : (int8_t)-1;
    }
}

void abs_monitors_check_timing(abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t deadline_misses,
                               int64_t stalls, uint8_t stall_armed, uint8_t internal_error)
{
    uint8_t stalled;
    if (deadline_misses > mon->dl_prev) {
        mon->dl_run += 1;
    } else {
        mon->dl_run = 0;
    }
    mon->dl_prev = deadline_misses;
    stalled = ((stall_armed != 0u) && (stalls > mon->stalls_prev)) ? 1u : 0u;
    mon->stalls_prev = stalls;
    dtcs->raw[dtcs->base[ABS_FK_DEADLINE]] =
        ((mon->dl_run >= ABS_MON_DEADLINE_MISSES_IN_A_ROW) || (stalled != 0u)) ? (int8_t)1 : (int8_t)-1;
    dtcs->raw[dtcs->base[ABS_FK_INTERNAL]] = (internal_error != 0u) ? (int8_t)1 : (int8_t)-1;
}

void abs_monitors_check_can(abs_dtc_memory_t *dtcs, uint8_t can_state)
{
    dtcs->raw[dtcs->base[ABS_FK_CAN_ERROR_PASSIVE]] = (can_state >= 2u) ? (int8_t)1 : (int8_t)-1;
    dtcs->raw[dtcs->base[ABS_FK_CAN_BUS_OFF]] = (can_state >= 3u) ? (int8_t)1 : (int8_t)-1;
}

void abs_monitors_check_reset(abs_dtc_memory_t *dtcs, uint8_t reset_cause)
{
    dtcs->raw[dtcs->base[ABS_FK_WATCHDOG_RESET]] = (reset_cause == 1u) ? (int8_t)1 : (int8_t)-1;
}
