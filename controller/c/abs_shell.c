/*
 * abs_shell.c - the ECU's I/O shell, C port of controller/io/shell.py (see abs_shell.h).
 */
#include "abs_shell.h"

#include <math.h>
#include <stddef.h>

#include "abs_piezo_tables.h"

/* Receive slots in controller.io.shell.RX_MESSAGES order (= ABS_RX_SLOT_*). */
static const abs_codec_message_t *const RX_MESSAGES[ABS_SHELL_N_RX] = {
    &abs_piezo_piezo_brakepressure, &abs_piezo_wss_whlspdfront, &abs_piezo_wss_whlspdrear,
    &abs_piezo_veh_sensors,         &abs_piezo_piezo_ampstatus, &abs_piezo_piezo_ampfault,
    &abs_piezo_sim_control,         &abs_piezo_sim_truthspeed,  &abs_piezo_sim_truthsliprate,
};

/* Transmitted messages in ABS_SHELL_TX_* order (controller.io.shell.TX_MESSAGES). */
static const abs_codec_message_t *const TX_MESSAGES[ABS_SHELL_N_TX] = {
    &abs_piezo_abs_piezocmd, &abs_piezo_abs_status, &abs_piezo_abs_statusdtc, &abs_piezo_abs_diag,
};


/* DBC codes (dbc.codes) as the reals the codec's values hold */
#define PEDAL_PRESSED ((abs_codec_real_t)1.0)  /* PedalSwitch.PRESSED */
#define VALVE_MODULATE ((abs_codec_real_t)1.0) /* ValveMode.MODULATE */
#define VALVE_PASS_THROUGH ((abs_codec_real_t)0.0)
#define NOT_A_NUMBER ((abs_codec_real_t)NAN) /* -> the signal's SNA code */

static int8_t is_nan(abs_codec_real_t x)
{
    return (x != x) ? (int8_t)1 : (int8_t)0;
}

/* A decoded integer code (finite, within the signal's 32-bit raw range) as int32_t; NaN (SNA) -> -1. The
 * Python reference's int(NaN) raises there (a decoder exception: internal error in the runtime); the
 * signals read through this have no SNA code in the DBC, so the case does not arise on the wire. */
static int32_t code_of(abs_codec_real_t x)
{
    return (x != x) ? -1 : (int32_t)x;
}

const abs_codec_message_t *abs_shell_tx_message(uint32_t tx)
{
    return (tx < ABS_SHELL_N_TX) ? TX_MESSAGES[tx] : NULL;
}

const abs_codec_message_t *abs_shell_rx_message(uint32_t slot)
{
    return (slot < ABS_SHELL_N_RX) ? RX_MESSAGES[slot] : NULL;
}

int32_t abs_shell_init(abs_shell_t *sh, const int64_t timeout_ns[ABS_SHELL_N_RX])
{
    uint32_t i;
    uint32_t k;
    const abs_core_inputs_t zero_in = {0};
    sh->inputs = zero_in;
    (void)abs_rx_check_init(&sh->rx_check, timeout_ns, ABS_SHELL_N_RX);
    abs_rx_status_init(&sh->rx);
    for (i = 0u; i < ABS_SHELL_N_RX; i++) {
        const abs_codec_message_t *m = RX_MESSAGES[i];
        abs_e2e_rx_init(&sh->e2e[i], m->e2e_data_id, m->length, (uint8_t)ABS_E2E_DEFAULT_MAX_DELTA_COUNTER);
    }
    for (i = 0u; i < ABS_SHELL_N_TX; i++) {
        sh->tx_counter[i] = 0u;
        for (k = 0u; k < ABS_SHELL_FRAME_BYTES; k++) {
            sh->frame[i][k] = 0u;
        }
    }
    for (i = 0u; i < ABS_SHELL_MAX_SIGNALS; i++) {
        sh->values[i] = (abs_codec_real_t)0.0;
    }
    for (i = 0u; i < 4u; i++) {
        sh->sent_v[i] = (real_t)0.0;
        sh->sent_mod[i] = 0;
    }
    sh->pedal_pressed = 0u;
    sh->sim_road = -1;
    sh->sim_sensing = -1;
    sh->sim_run_state = -1;
    sh->alive_counter = 0u;
    sh->frames_rejected = 0;
    sh->frames_unknown = 0;
    sh->error_frames = 0;
    return 0;
}

int32_t abs_shell_slot_of(uint32_t frame_id)
{
    int32_t slot = -1;
    uint32_t i;
    for (i = 0u; (slot < 0) && (i < ABS_SHELL_N_RX); i++) {
        if (RX_MESSAGES[i]->frame_id == frame_id) {
            slot = (int32_t)i;
        }
    }
    return slot;
}

/* dbc.codec MessageCodec.unpack: DLC (and E2E P11) check, then every signal into sh->values. */
static int32_t unpack(abs_shell_t *sh, uint32_t slot, const uint8_t data[], uint32_t dlc)
{
    const abs_codec_message_t *m = RX_MESSAGES[slot];
    int32_t status;
    uint8_t accepted;
    if (m->protected_e2e) {
        status = (int32_t)abs_e2e_p11_check(&sh->e2e[slot], data, (size_t)dlc);
        accepted = (abs_e2e_accepted((abs_e2e_status_t)status) != 0) ? 1u : 0u;
    } else if (dlc != (uint32_t)m->length) {
        status = (int32_t)ABS_E2E_WRONG_DLC;
        accepted = 0u;
    } else {
        status = (int32_t)ABS_E2E_OK;
        accepted = 1u;
    }
    if (accepted != 0u) {
        abs_codec_unpack(m, data, sh->values);
    }
    return status;
}

/* An accepted frame of receive slot `slot`, unpacked into sh->values: its signals into the inputs. */
static void apply_frame(abs_shell_t *sh, abs_monitors_t *mon, uint32_t slot, int64_t now_ns)
{
    static const uint32_t I_PRS[4] = {
        ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_FL, ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_FR,
        ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_RL, ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_RR,
    };
    static const uint32_t I_MEAS[4] = {
        ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_FL, ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_FR,
        ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_RL, ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_RR,
    };
    static const uint32_t I_FAULT[4] = {
        ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_FL, ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_FR,
        ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_RL, ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_RR,
    };
    static const uint32_t I_TSLIP[4] = {
        ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_FL, ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_FR,
        ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_RL, ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_RR,
    };
    uint32_t i;
    const abs_codec_real_t *v = sh->values;
    abs_core_inputs_t *inp = &sh->inputs;
    abs_rx_status_t *rx = &sh->rx;
    switch (slot) {
    case ABS_RX_SLOT_PRESSURE:
        for (i = 0u; i < 4u; i++) {
            const abs_codec_real_t x = v[I_PRS[i]];
            rx->prs_sna[i] = is_nan(x);
            if (rx->prs_sna[i] == 0) {
                inp->brake_pressure_pa[i] = (real_t)x * ABS_SHELL_BAR_TO_PA;
            }
        }
        break;
    case ABS_RX_SLOT_WSS_FRONT:
    case ABS_RX_SLOT_WSS_REAR: {
        uint32_t base = 2u; /* rear: RL, RR */
        uint32_t j0 = ABS_PIEZO_WSS_WHLSPDREAR_WHLSPD_RL;
        uint32_t j1 = ABS_PIEZO_WSS_WHLSPDREAR_WHLSPD_RR;
        if (slot == ABS_RX_SLOT_WSS_FRONT) {
            base = 0u;
            j0 = ABS_PIEZO_WSS_WHLSPDFRONT_WHLSPD_FL;
            j1 = ABS_PIEZO_WSS_WHLSPDFRONT_WHLSPD_FR;
        }
        for (i = 0u; i < 2u; i++) {
            const abs_codec_real_t x = v[(i == 0u) ? j0 : j1];
            rx->wss_sna[base + i] = is_nan(x);
            if (rx->wss_sna[base + i] == 0) {
                inp->wheel_speed_radps[base + i] = (real_t)x;
                abs_monitors_wheel_sample(mon, base + i, (real_t)x, now_ns);
            }
        }
        break;
    }
    case ABS_RX_SLOT_VEH:
        rx->acc_sna = is_nan(v[ABS_PIEZO_VEH_SENSORS_VEHACCLONG]);
        rx->mc_sna = is_nan(v[ABS_PIEZO_VEH_SENSORS_MSTCYLPRS]);
        if (rx->acc_sna == 0) {
            inp->accel_mps2 = (real_t)v[ABS_PIEZO_VEH_SENSORS_VEHACCLONG];
        }
        if (rx->mc_sna == 0) {
            inp->master_pressure_pa = (real_t)v[ABS_PIEZO_VEH_SENSORS_MSTCYLPRS] * ABS_SHELL_BAR_TO_PA;
        }
        /* SNA or an undefined code: not pressed */
        sh->pedal_pressed = (v[ABS_PIEZO_VEH_SENSORS_BRKPEDALSW] == PEDAL_PRESSED) ? 1u : 0u;
        break;
    case ABS_RX_SLOT_AMP_STATUS:
        for (i = 0u; i < 4u; i++) {
            const abs_codec_real_t x = v[I_MEAS[i]];
            if (is_nan(x) == 0) {
                inp->stack_voltage_v[i] = (real_t)x;
            }
            abs_monitors_amp_sample(mon, i, (real_t)x);
        }
        break;
    case ABS_RX_SLOT_AMP_FAULT:
        for (i = 0u; i < 4u; i++) {
            const abs_codec_real_t x = v[I_FAULT[i]];
            rx->amp_fault_code[i] = (is_nan(x) != 0) ? (int8_t)ABS_AMP_CODE_SNA : (int8_t)x;
        }
        break;
    case ABS_RX_SLOT_SIM_CONTROL:
        sh->sim_run_state = code_of(v[ABS_PIEZO_SIM_CONTROL_SIMRUNSTATE]);
        sh->sim_road = code_of(v[ABS_PIEZO_SIM_CONTROL_SIMSURFACE]);
        sh->sim_sensing = code_of(v[ABS_PIEZO_SIM_CONTROL_SIMSENSINGMODE]);
        break;
    case ABS_RX_SLOT_TRUTH_SPEED:
        inp->true_speed_mps = (real_t)v[ABS_PIEZO_SIM_TRUTHSPEED_SIMVEHSPD];
        break;
    default: /* ABS_RX_SLOT_TRUTH_SLIP */
        for (i = 0u; i < 4u; i++) {
            inp->true_slip_rate_per_s[i] = (real_t)v[I_TSLIP[i]];
        }
        break;
    }
}

int32_t abs_shell_on_frame(abs_shell_t *sh, abs_monitors_t *mon, uint32_t frame_id, const uint8_t data[],
                           uint32_t dlc, int64_t now_ns)
{
    const int32_t s = abs_shell_slot_of(frame_id);
    if (s < 0) {
        sh->frames_unknown++;
    } else {
        const uint32_t slot = (uint32_t)s;
        const int32_t status = unpack(sh, slot, data, dlc);
        if (abs_rx_check_on_status(&sh->rx_check, slot, status, now_ns) == 0u) { /* not OK / SOME_LOST / INITIAL */
            sh->frames_rejected++;
        } else {
            apply_frame(sh, mon, slot, now_ns);
        }
    }
    return s;
}

uint8_t abs_shell_refresh(abs_shell_t *sh, int64_t now_ns)
{
    const abs_rx_checker_t *sup = &sh->rx_check;
    const abs_rx_status_t *rx = &sh->rx;
    abs_core_inputs_t *inp = &sh->inputs;
    const uint8_t ok_p = abs_rx_check_usable(sup, ABS_RX_SLOT_PRESSURE, now_ns);
    const uint8_t ok_f = abs_rx_check_usable(sup, ABS_RX_SLOT_WSS_FRONT, now_ns);
    const uint8_t ok_r = abs_rx_check_usable(sup, ABS_RX_SLOT_WSS_REAR, now_ns);
    const uint8_t ok_v = abs_rx_check_usable(sup, ABS_RX_SLOT_VEH, now_ns);
    uint8_t all_ok = ((ok_v != 0u) && (rx->mc_sna == 0)) ? 1u : 0u;
    uint32_t i;
    for (i = 0u; i < 4u; i++) {
        const uint8_t ok_w = (i < 2u) ? ok_f : ok_r;
        const uint8_t ws = ((ok_w != 0u) && (rx->wss_sna[i] == 0)) ? 1u : 0u;
        const uint8_t ps = ((ok_p != 0u) && (rx->prs_sna[i] == 0)) ? 1u : 0u;
        inp->wheel_speed_valid[i] = ws;
        inp->pressure_valid[i] = ps;
        all_ok = ((all_ok != 0u) && (ws != 0u) && (ps != 0u)) ? 1u : 0u;
    }
    inp->accel_valid = ((ok_v != 0u) && (rx->acc_sna == 0)) ? 1u : 0u;
    inp->master_valid = ((ok_v != 0u) && (rx->mc_sna == 0)) ? 1u : 0u;
    inp->pedal_pressed = (ok_v != 0u) ? sh->pedal_pressed : 0u;
    inp->truth_valid = ((abs_rx_check_fresh(sup, ABS_RX_SLOT_TRUTH_SPEED, now_ns) != 0u) &&
                        (abs_rx_check_fresh(sup, ABS_RX_SLOT_TRUTH_SLIP, now_ns) != 0u))
                           ? 1u
                           : 0u;
    return all_ok;
}

/* MessageCodec.pack_protected with the shell's sender counter of tx */
static void pack_protected(abs_shell_t *sh, uint32_t tx)
{
    abs_codec_pack_protected(TX_MESSAGES[tx], sh->values, sh->frame[tx], sh->tx_counter[tx]);
    sh->tx_counter[tx] = abs_e2e_next_counter(sh->tx_counter[tx]);
}

void abs_shell_encode_cmd(abs_shell_t *sh, abs_monitors_t *mon, const abs_core_outputs_t *out, uint8_t safe,
                          real_t max_step_v, real_t limit_v)
{
    static const uint32_t I_VOLT[4] = {
        ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_FL, ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_FR,
        ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_RL, ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_RR,
    };
    static const uint32_t I_MODE[4] = {
        ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_FL, ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_FR,
        ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_RL, ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_RR,
    };
    abs_codec_real_t *v = sh->values;
    uint32_t i;
    for (i = 0u; i < 4u; i++) {
        const real_t prev = sh->sent_v[i];
        real_t target;
        int8_t mod;
        if (safe != 0u) {
            target = (real_t)0.0;
            mod = 0;
        } else {
            target = out->voltage_v[i];
            mod = (out->modulate[i] != 0u) ? (int8_t)1 : (int8_t)0;
            if (target != target) {
                target = (real_t)0.0;
                mod = 0;
            }
        }
        if (target > limit_v) {
            target = limit_v;
        } else if (target < -limit_v) {
            target = -limit_v;
        } else {
            /* within the limits */
        }
        const real_t slew_hi_v = prev + max_step_v;
        const real_t slew_lo_v = prev - max_step_v;
        if (target > slew_hi_v) {
            target = slew_hi_v;
        } else if (target < slew_lo_v) {
            target = slew_lo_v;
        } else {
            /* within the slew limit */
        }
        sh->sent_v[i] = target;
        sh->sent_mod[i] = mod;
        v[I_VOLT[i]] = (abs_codec_real_t)target;
        v[I_MODE[i]] = (mod != 0) ? VALVE_MODULATE : VALVE_PASS_THROUGH;
    }
    pack_protected(sh, ABS_SHELL_TX_CMD);
    abs_monitors_command_sent(mon, sh->sent_v, sh->sent_mod);
}

static abs_codec_real_t saturated_count(int64_t n)
{
    return (abs_codec_real_t)((n < (int64_t)ABS_SHELL_COUNTER_12BIT_MAX) ? (int32_t)n
                                                                         : ABS_SHELL_COUNTER_12BIT_MAX);
}

void abs_shell_encode_status(abs_shell_t *sh, int32_t mode, const abs_core_outputs_t *out, uint8_t discharge,
                             int64_t deadline_misses, int64_t overruns, int32_t lamp)
{
    static const uint32_t I_ABSACT[4] = {
        ABS_PIEZO_ABS_STATUS_ABSACTIVE_FL, ABS_PIEZO_ABS_STATUS_ABSACTIVE_FR,
        ABS_PIEZO_ABS_STATUS_ABSACTIVE_RL, ABS_PIEZO_ABS_STATUS_ABSACTIVE_RR,
    };
    abs_codec_real_t *v = sh->values;
    uint32_t i;
    int32_t l = lamp;
    v[ABS_PIEZO_ABS_STATUS_ECUMODE] = (abs_codec_real_t)mode;
    for (i = 0u; i < 4u; i++) {
        v[I_ABSACT[i]] = ((mode != ABS_MODE_INIT) && (out->abs_active[i] != 0u)) ? (abs_codec_real_t)1.0
                                                                                   : (abs_codec_real_t)0.0;
    }
    if (l < 0) {
        if (mode == ABS_MODE_ACTIVE) {
            l = ABS_LAMP_OFF;
        } else {
            l = ABS_LAMP_ON;
        }
    }
    v[ABS_PIEZO_ABS_STATUS_WARNLAMP] = (abs_codec_real_t)l;
    v[ABS_PIEZO_ABS_STATUS_PZDISCHREQ] = (discharge != 0u) ? (abs_codec_real_t)1.0 : (abs_codec_real_t)0.0;
    /* 12-bit counters saturate (the codec clamps to the DBC maximum as well) */
    v[ABS_PIEZO_ABS_STATUS_DLMISSCNT] = saturated_count(deadline_misses);
    v[ABS_PIEZO_ABS_STATUS_OVERRUNCNT] = saturated_count(overruns);
    v[ABS_PIEZO_ABS_STATUS_ECUALIVECNT] = (abs_codec_real_t)sh->alive_counter;
    sh->alive_counter = (sh->alive_counter + 1u) & 0xFFu;
    pack_protected(sh, ABS_SHELL_TX_STATUS);
}

void abs_shell_encode_dtc(abs_shell_t *sh, const abs_safety_outputs_t *safety)
{
    abs_codec_real_t *v = sh->values;
    v[ABS_PIEZO_ABS_STATUSDTC_NUMDTCACTIVE] = (abs_codec_real_t)safety->active_dtcs;
    v[ABS_PIEZO_ABS_STATUSDTC_LASTDTC] = (abs_codec_real_t)safety->last_dtc;
    v[ABS_PIEZO_ABS_STATUSDTC_LASTDTCSTATUS] = (abs_codec_real_t)safety->last_dtc_status;
    pack_protected(sh, ABS_SHELL_TX_DTC);
}

void abs_shell_encode_diag(abs_shell_t *sh, const abs_core_outputs_t *out, uint8_t valid)
{
    static const uint32_t I_SLIP[4] = {
        ABS_PIEZO_ABS_DIAG_SLIP_FL, ABS_PIEZO_ABS_DIAG_SLIP_FR, ABS_PIEZO_ABS_DIAG_SLIP_RL,
        ABS_PIEZO_ABS_DIAG_SLIP_RR,
    };
    abs_codec_real_t *v = sh->values;
    uint32_t i;
    v[ABS_PIEZO_ABS_DIAG_VEHSPDEST] = (valid != 0u) ? (abs_codec_real_t)out->speed_estimate_mps : NOT_A_NUMBER;
    for (i = 0u; i < 4u; i++) {
        v[I_SLIP[i]] = (valid != 0u) ? (abs_codec_real_t)out->slip[i] : NOT_A_NUMBER;
    }
    abs_codec_pack(TX_MESSAGES[ABS_SHELL_TX_DIAG], v, sh->frame[ABS_SHELL_TX_DIAG]);
}
