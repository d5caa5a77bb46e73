/*
 * board_amp.c - a PIEZO_AMP board application (the split deployment, docs/porting.md "Node roles"): the
 * amplifier node receives ABS_PiezoCmd over CAN, runs its own safety logic and drives its output stages.
 *
 *   CAN RX ISR  board_can_rx_isr(): the frame the controller received (board_amp_rx_frame) into the
 *               SPSC ring (common/c/abs_rx_ring.h; this ISR is its only producer)
 *   1 kHz tick  board_tick_isr(): drain the ring; per ABS_PiezoCmd: E2E check (dbc/c/abs_e2e.c),
 *               decode (dbc/c/abs_codec.c), amp_safety_on_command(); per ABS_Status: E2E check, decode,
 *               amp_safety_on_status() (PzDischReq, the heartbeat); then amp_safety_step() (command
 *               timeout, discharge, outputs, status), the output stages through amp_safety_limit_command(),
 *               and every 10 ms PIEZO_AmpStatus + PIEZO_AmpFault packed and protected for transmission.
 *
 * The registers of a real board (timer, DAC, valve drivers, ADC, stage fault flags, CAN mailboxes) are
 * plain globals here; the emulator (tests/test_board.py) writes and reads them. Everything is statically
 * allocated once, by the application; no module below has state of its own.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "abs_codec.h"
#include "abs_e2e.h"
#include "abs_piezo_tables.h"
#include "abs_rx_ring.h"
#include "amp_safety.h"
#include "board.h"

#define BOARD_AMP_N (AMP_SAFETY_N_CHANNELS)
#define BOARD_AMP_STATUS_PERIOD_TICKS (10u) /* PIEZO_AmpStatus / PIEZO_AmpFault GenMsgCycleTime 10 ms */
#define BOARD_AMP_RAIL_V (350.0f)           /* output stage rails, +-V */
#define BOARD_AMP_HV_RAIL_V (400.0f)        /* PzHvRailVolt */
#define BOARD_AMP_TEMP_DEGC (40.0f)         /* PzAmpTemp */

static const amp_safety_params_t board_amp_params = {.command_timeout_us = 50000u,
                                                       .status_timeout_cmds = 30u};

/* --- "registers" */
volatile uint32_t board_amp_time_us;                /* free-running 1 MHz timer */
abs_can_frame_t board_amp_rx_frame;                 /* the CAN controller's receive FIFO head */
float board_amp_dac_v[BOARD_AMP_N];                 /* output stage set points */
bool board_amp_modulate[BOARD_AMP_N];               /* valve drivers: true = MODULATE */
bool board_amp_enable;                              /* output stages enabled (false: bleed) */
bool board_amp_discharge;                           /* discharge path on (stages ignore the set point) */
float board_amp_measured_v[BOARD_AMP_N];            /* ADC of the stack voltages */
uint8_t board_amp_stage_fault[BOARD_AMP_N];         /* stage fault flags as PzFault codes */
float board_amp_stage_limit_v[BOARD_AMP_N];         /* present output limit of each stage */
abs_can_frame_t board_amp_tx[2];                    /* transmit mailboxes */
uint8_t board_amp_tx_count;                         /* frames queued by the last tick */

/* --- application state */
abs_rx_ring_t board_amp_rx;
abs_e2e_rx_t board_amp_cmd_rx;
abs_e2e_rx_t board_amp_status_rx;
amp_safety_state_t board_amp_state;
amp_safety_inputs_t board_amp_inputs;
amp_safety_outputs_t board_amp_outputs;
static uint32_t board_amp_ticks;
static uint8_t board_amp_status_counter;
static uint8_t board_amp_fault_counter;

void board_can_rx_isr(void);

/* The CAN receive interrupt's entry in the vector table of a real part (IRQ 21 on an STM32G4: FDCAN1_IT0);
 * here kept through the linker script's .board_meta section, which the emulator calls it from. */
typedef void (*board_amp_isr_t)(void);
__attribute__((section(".board_meta"), used)) const board_amp_isr_t board_amp_can_rx_vector = board_can_rx_isr;

void board_main(void)
{
    uint32_t i;
    abs_rx_ring_init(&board_amp_rx);
    abs_e2e_rx_init(&board_amp_cmd_rx, abs_piezo_abs_piezocmd.e2e_data_id, abs_piezo_abs_piezocmd.length,
                    ABS_E2E_DEFAULT_MAX_DELTA_COUNTER);
    abs_e2e_rx_init(&board_amp_status_rx, abs_piezo_abs_status.e2e_data_id, abs_piezo_abs_status.length,
                    ABS_E2E_DEFAULT_MAX_DELTA_COUNTER);
    amp_safety_init(&board_amp_state, board_amp_time_us);
    for (i = 0u; i < BOARD_AMP_N; i++) {
        board_amp_stage_limit_v[i] = BOARD_AMP_RAIL_V;
    }
    board_safe_state();
    board_idle();
}

void board_can_rx_isr(void)
{
    (void)abs_rx_ring_push(&board_amp_rx, &board_amp_rx_frame); /* a full ring counts the drop itself */
}

static void on_piezo_cmd(const abs_can_frame_t *frame, uint32_t now_us)
{
    abs_codec_real_t v[ABS_PIEZO_ABS_PIEZOCMD_N_SIGNALS];
    amp_real_t volt[BOARD_AMP_N] = {0.0f, 0.0f, 0.0f, 0.0f}; /* a refused command changes nothing */
    bool modulate[BOARD_AMP_N] = {false, false, false, false};
    uint32_t i;
    const abs_e2e_status_t status = abs_e2e_p11_check(&board_amp_cmd_rx, frame->data, (size_t)frame->dlc);
    if (abs_e2e_accepted(status) != 0) {
        abs_codec_unpack(&abs_piezo_abs_piezocmd, frame->data, v);
        for (i = 0u; i < BOARD_AMP_N; i++) {
            volt[i] = v[ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_FL + i];
            modulate[i] = v[ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_FL + i] >= 0.5f;
        }
    }
    (void)amp_safety_on_command(&board_amp_params, &board_amp_state, status, volt, modulate, now_us);
}

static void on_abs_status(const abs_can_frame_t *frame)
{
    abs_codec_real_t v[ABS_PIEZO_ABS_STATUS_N_SIGNALS];
    bool request = false; /* a refused frame changes nothing */
    const abs_e2e_status_t status = abs_e2e_p11_check(&board_amp_status_rx, frame->data, (size_t)frame->dlc);
    if (abs_e2e_accepted(status) != 0) {
        abs_codec_unpack(&abs_piezo_abs_status, frame->data, v);
        request = v[ABS_PIEZO_ABS_STATUS_PZDISCHREQ] >= 0.5f;
    }
    (void)amp_safety_on_status(&board_amp_state, status, request);
}

static void queue_status(void)
{
    /* every element assigned below (an "= {0}" initialiser would compile to a call of memset) */
    abs_codec_real_t s[ABS_PIEZO_PIEZO_AMPSTATUS_N_SIGNALS];
    abs_codec_real_t f[ABS_PIEZO_PIEZO_AMPFAULT_N_SIGNALS];
    uint32_t i;
    for (i = 0u; i < ABS_CODEC_E2E_SIGNALS; i++) {
        s[i] = 0.0f; /* CRC, CNT, DataIDNib: written by abs_codec_pack_protected() */
        f[i] = 0.0f;
    }
    for (i = 0u; i < BOARD_AMP_N; i++) {
        s[ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_FL + i] = board_amp_measured_v[i];
        f[ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_FL + i] = (abs_codec_real_t)board_amp_outputs.fault[i];
    }
    s[ABS_PIEZO_PIEZO_AMPSTATUS_PZAMPSTATE] = (abs_codec_real_t)board_amp_outputs.amp_state;
    f[ABS_PIEZO_PIEZO_AMPFAULT_PZHVRAILVOLT] = BOARD_AMP_HV_RAIL_V;
    f[ABS_PIEZO_PIEZO_AMPFAULT_PZAMPTEMP] = BOARD_AMP_TEMP_DEGC;
    board_amp_tx[0].id = abs_piezo_piezo_ampstatus.frame_id;
    board_amp_tx[0].dlc = abs_piezo_piezo_ampstatus.length;
    abs_codec_pack_protected(&abs_piezo_piezo_ampstatus, s, board_amp_tx[0].data, board_amp_status_counter);
    board_amp_status_counter = abs_e2e_next_counter(board_amp_status_counter);
    board_amp_tx[1].id = abs_piezo_piezo_ampfault.frame_id;
    board_amp_tx[1].dlc = abs_piezo_piezo_ampfault.length;
    abs_codec_pack_protected(&abs_piezo_piezo_ampfault, f, board_amp_tx[1].data, board_amp_fault_counter);
    board_amp_fault_counter = abs_e2e_next_counter(board_amp_fault_counter);
    board_amp_tx_count = 2u;
}

void board_tick_isr(void)
{
    abs_can_frame_t frame;
    uint32_t i;
    const uint32_t now_us = board_amp_time_us;
    board_amp_tx_count = 0u;
    while (abs_rx_ring_pop(&board_amp_rx, &frame)) {
        if (frame.id == abs_piezo_abs_piezocmd.frame_id) {
            on_piezo_cmd(&frame, now_us);
        } else if (frame.id == abs_piezo_abs_status.frame_id) {
            on_abs_status(&frame);
        } else {
            /* not for the amplifier */
        }
    }
    board_amp_inputs.now_us = now_us;
    for (i = 0u; i < BOARD_AMP_N; i++) {
        board_amp_inputs.stage_fault[i] = board_amp_stage_fault[i];
        board_amp_inputs.stage_limit_v[i] = board_amp_stage_limit_v[i];
    }
    amp_safety_step(&board_amp_params, &board_amp_state, &board_amp_inputs, &board_amp_outputs);
    for (i = 0u; i < BOARD_AMP_N; i++) {
        board_amp_dac_v[i] = amp_safety_limit_command(board_amp_outputs.voltage_v[i], board_amp_dac_v[i],
                                                      -BOARD_AMP_RAIL_V, BOARD_AMP_RAIL_V,
                                                      board_amp_stage_limit_v[i]);
        board_amp_modulate[i] = board_amp_outputs.modulate[i];
    }
    board_amp_enable = board_amp_outputs.enable;
    board_amp_discharge = board_amp_outputs.discharge;
    if ((board_amp_ticks % BOARD_AMP_STATUS_PERIOD_TICKS) == 0u) {
        queue_status();
    }
    board_amp_ticks++;
}

void board_safe_state(void)
{
    uint32_t i;
    board_amp_enable = false;
    board_amp_discharge = false;
    for (i = 0u; i < BOARD_AMP_N; i++) {
        board_amp_modulate[i] = false;
        board_amp_dac_v[i] = 0.0f;
    }
}
