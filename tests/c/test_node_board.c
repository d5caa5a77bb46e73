/*
 * test_node_board.c - the node's board entry points (controller/c/abs_node_board.c: abs_node_init,
 * abs_node_can_rx, abs_node_tick) on a fake HAL, for tests/test_cnode.py.
 *
 * The fake board: a settable microsecond clock (it may jump, and it starts just below the uint32_t wrap so
 * the run crosses it), a CAN controller whose state the scenario sets (error active, error passive,
 * bus-off: nothing received, every send refused; recovering), a transmit capture, the last piezo command
 * and a watchdog kick counter. The "plant" is this file: every tick it packs one frame of each message the
 * ECU reads (plausible values of a rolling car, the E2E counters advancing) and hands it to abs_node_can_rx
 * as the CAN RX ISR would, unless the controller is off the bus.
 *
 * Scenario (argv[1]): "bus_off" (ACTIVE, bus-off from tick 200 to 450, recovery, back on the bus) or
 * "starve" (ACTIVE, then one tick 20 ms late: the node's own watchdog of a starved tick) or "passive"
 * (error passive from tick 200 to 260) or "watchdog_reset" / "other_reset" (abs_hal_reset_cause() returns
 * WATCHDOG / OTHER at abs_node_init, the scenario otherwise undisturbed; POWER_ON in the others). One line per
 * tick on stdout:
 *   tick can_state mode lamp discharge n_dtc last_dtc v0 v1 v2 v3 m0 m1 m2 m3 piezo_discharge kicks
 *   recover_calls sent_frames deadline_misses overruns
 * with mode .. last_dtc decoded from the last ABS_Status / ABS_StatusDtc the node sent (-1 before any),
 * v / m / piezo_discharge the last abs_hal_piezo_write() (volts, valve modes, discharge).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "abs_codec.h"
#include "abs_e2e.h"
#include "abs_hal.h"
#include "abs_piezo_tables.h"

static uint32_t now_us = 0xFFFF0000u; /* 65 ms before the wrap */
static abs_hal_can_state_t can_state = ABS_HAL_CAN_ERROR_ACTIVE;
static abs_hal_piezo_cmd_t piezo;
static long kicks;
static long recover_calls;
static long safe_state_calls;
static long sent_frames;
static abs_codec_real_t status_values[16];
static abs_codec_real_t dtc_values[8];
static int have_status;
static abs_hal_reset_cause_t reset_cause = ABS_HAL_RESET_POWER_ON;
static long reset_cause_reads;

uint32_t abs_hal_time_us(void)
{
    return now_us;
}

abs_hal_tx_status_t abs_hal_can_send(const abs_can_frame_t *frame)
{
    if (can_state == ABS_HAL_CAN_BUS_OFF || can_state == ABS_HAL_CAN_RECOVERING) {
        return ABS_HAL_TX_BUS_OFF;
    }
    sent_frames++;
    if (frame->id == abs_piezo_abs_status.frame_id) {
        abs_codec_unpack(&abs_piezo_abs_status, frame->data, status_values);
        have_status = 1;
    } else if (frame->id == abs_piezo_abs_statusdtc.frame_id) {
        abs_codec_unpack(&abs_piezo_abs_statusdtc, frame->data, dtc_values);
    }
    return ABS_HAL_TX_OK;
}

void abs_hal_can_status(abs_hal_can_status_t *status)
{
    status->state = can_state;
    status->tx_error_count = (can_state == ABS_HAL_CAN_ERROR_PASSIVE) ? 130u : 0u;
    status->rx_error_count = 0u;
    status->bus_off_count = 0u;
    status->rx_overruns = 0u;
}

void abs_hal_can_recover(void)
{
    recover_calls++;
    if (can_state == ABS_HAL_CAN_BUS_OFF) {
        can_state = ABS_HAL_CAN_RECOVERING;
    }
}

void abs_hal_piezo_write(const abs_hal_piezo_cmd_t *cmd)
{
    piezo = *cmd;
}

void abs_hal_piezo_safe_state(void)
{
    safe_state_calls++;
}

void abs_hal_watchdog_kick(void)
{
    kicks++;
}

abs_hal_reset_cause_t abs_hal_reset_cause(void)
{
    reset_cause_reads++;
    return reset_cause;
}

/* ------------------------------------------------------------------------------------------ plant */

typedef struct {
    const abs_codec_message_t *m;
    abs_codec_real_t values[16];
    uint8_t counter;
} plant_msg_t;

static plant_msg_t plant[9];

static void plant_init(void)
{
    const abs_codec_message_t *msgs[9] = {
        &abs_piezo_piezo_brakepressure, &abs_piezo_wss_whlspdfront, &abs_piezo_wss_whlspdrear,
        &abs_piezo_veh_sensors,         &abs_piezo_piezo_ampstatus, &abs_piezo_piezo_ampfault,
        &abs_piezo_sim_control,         &abs_piezo_sim_truthspeed,  &abs_piezo_sim_truthsliprate,
    };
    memset(plant, 0, sizeof plant);
    for (int i = 0; i < 9; i++) {
        plant[i].m = msgs[i];
    }
    plant[1].values[ABS_PIEZO_WSS_WHLSPDFRONT_WHLSPD_FL] = (abs_codec_real_t)60.0;
    plant[1].values[ABS_PIEZO_WSS_WHLSPDFRONT_WHLSPD_FR] = (abs_codec_real_t)60.0;
    plant[2].values[ABS_PIEZO_WSS_WHLSPDREAR_WHLSPD_RL] = (abs_codec_real_t)60.0;
    plant[2].values[ABS_PIEZO_WSS_WHLSPDREAR_WHLSPD_RR] = (abs_codec_real_t)60.0;
    plant[4].values[ABS_PIEZO_PIEZO_AMPSTATUS_PZAMPSTATE] = (abs_codec_real_t)2.0;
    plant[5].values[ABS_PIEZO_PIEZO_AMPFAULT_PZHVRAILVOLT] = (abs_codec_real_t)400.0;
    plant[5].values[ABS_PIEZO_PIEZO_AMPFAULT_PZAMPTEMP] = (abs_codec_real_t)40.0;
    plant[6].values[ABS_PIEZO_SIM_CONTROL_SIMRUNSTATE] = (abs_codec_real_t)2.0;
    plant[6].values[ABS_PIEZO_SIM_CONTROL_SIMSENSINGMODE] = (abs_codec_real_t)1.0;
    plant[6].values[ABS_PIEZO_SIM_CONTROL_SIMINITSPEED] = (abs_codec_real_t)18.0;
    plant[6].values[ABS_PIEZO_SIM_CONTROL_SIMCUSTOMMU] = (abs_codec_real_t)1.0;
    plant[7].values[ABS_PIEZO_SIM_TRUTHSPEED_SIMVEHSPD] = (abs_codec_real_t)18.0;
}

/* One tick of plant traffic into the node's receive ring (the CAN RX ISR's role). */
static void plant_send(void)
{
    for (int i = 0; i < 9; i++) {
        plant_msg_t *p = &plant[i];
        abs_can_frame_t f;
        memset(&f, 0, sizeof f);
        f.id = p->m->frame_id;
        f.dlc = p->m->length;
        f.timestamp_us = now_us - 200u;
        for (uint32_t w = 0u; w < 4u; w++) { /* the amplifier echoes the commanded voltage */
            if (p->m == &abs_piezo_piezo_ampstatus) {
                p->values[ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_FL + w] = (abs_codec_real_t)piezo.voltage_v[w];
            }
        }
        if (p->m->protected_e2e) {
            abs_codec_pack_protected(p->m, p->values, f.data, p->counter);
            p->counter = abs_e2e_next_counter(p->counter);
        } else {
            abs_codec_pack(p->m, p->values, f.data);
        }
        (void)abs_node_can_rx(&f);
    }
}

static void report(long tick)
{
    printf("%ld %d %d %d %d %d %d %.6g %.6g %.6g %.6g %d %d %d %d %d %ld %ld %ld %d %d\n", tick, (int)can_state,
           have_status ? (int)status_values[ABS_PIEZO_ABS_STATUS_ECUMODE] : -1,
           have_status ? (int)status_values[ABS_PIEZO_ABS_STATUS_WARNLAMP] : -1,
           have_status ? (int)status_values[ABS_PIEZO_ABS_STATUS_PZDISCHREQ] : -1,
           have_status ? (int)dtc_values[ABS_PIEZO_ABS_STATUSDTC_NUMDTCACTIVE] : -1,
           have_status ? (int)dtc_values[ABS_PIEZO_ABS_STATUSDTC_LASTDTC] : -1, (double)piezo.voltage_v[0],
           (double)piezo.voltage_v[1], (double)piezo.voltage_v[2], (double)piezo.voltage_v[3], (int)piezo.mode[0],
           (int)piezo.mode[1], (int)piezo.mode[2], (int)piezo.mode[3], piezo.discharge ? 1 : 0, kicks,
           recover_calls, sent_frames, have_status ? (int)status_values[ABS_PIEZO_ABS_STATUS_DLMISSCNT] : -1,
           have_status ? (int)status_values[ABS_PIEZO_ABS_STATUS_OVERRUNCNT] : -1);
}

int main(int argc, char **argv)
{
    const char *scenario = argc > 1 ? argv[1] : "bus_off";
    const long ticks = 700;
    plant_init();
    if (strcmp(scenario, "watchdog_reset") == 0) {
        reset_cause = ABS_HAL_RESET_WATCHDOG;
    } else if (strcmp(scenario, "other_reset") == 0) {
        reset_cause = ABS_HAL_RESET_OTHER;
    } else {
        reset_cause = ABS_HAL_RESET_POWER_ON;
    }
    abs_node_init();
    if (safe_state_calls != 1) {
        fprintf(stderr, "abs_node_init did not put the outputs in the safe state\n");
        return 1;
    }
    if (reset_cause_reads != 1) {
        fprintf(stderr, "abs_node_init read the reset cause %ld times, not once\n", reset_cause_reads);
        return 1;
    }
    for (long t = 0; t < ticks; t++) {
        if (strcmp(scenario, "bus_off") == 0) {
            if (t == 200) {
                can_state = ABS_HAL_CAN_BUS_OFF;
            } else if (t == 450 && can_state == ABS_HAL_CAN_RECOVERING) {
                can_state = ABS_HAL_CAN_ERROR_ACTIVE; /* the controller saw 128 x 11 recessive bits */
            }
        } else if (strcmp(scenario, "passive") == 0) {
            can_state = (t >= 200 && t < 260) ? ABS_HAL_CAN_ERROR_PASSIVE : ABS_HAL_CAN_ERROR_ACTIVE;
        }
        now_us += (strcmp(scenario, "starve") == 0 && t == 300) ? 20000u : 1000u;
        if (can_state != ABS_HAL_CAN_BUS_OFF && can_state != ABS_HAL_CAN_RECOVERING) {
            plant_send();
        }
        abs_node_tick();
        report(t);
    }
    return 0;
}
