/*
 * board_hal.c - the board side of controller/c/abs_hal.h for the integrated board (controller and
 * amplifier on one MCU, docs/porting.md "Node roles"), on the emulated Cortex-M4F's "registers".
 *
 * What it shows: the piezo outputs of the HAL are not a DAC written blindly. abs_hal_piezo_write() hands
 * the node's command to the amplifier's own safety logic (piezo_amp/c/amp_safety.h) exactly as a received
 * ABS_PiezoCmd would be (status ABS_E2E_OK: the command did not cross a bus), and board_hal_amp_tick(),
 * the board's own 1 kHz output timer, applies it: a node that stops writing for more than 50 ms (hung
 * task, overrun, crashed in a way the watchdog has not caught yet) gets PASS_THROUGH and discharged
 * stacks, the same fallback as the split deployment's PIEZO_AMP node on a silent bus.
 *
 * Linked into the emulated integrated ECU board (board_node.c, tools/board/node.py, tests/test_board_node.py),
 * checked with MISRA (tests/test_board.py) and driven on the host through ctypes (tests/test_board_utils.py).
 */
#include <stdbool.h>
#include <stdint.h>

#include "board_hal.h"

#define BOARD_HAL_RAIL_V (350.0f)

/* --- "registers" of the emulated board */
volatile uint32_t board_hal_time_us;                  /* 32-bit timer at 1 MHz */
abs_hal_can_status_t board_hal_can;                   /* CAN controller error state (PSR, ECR) */
abs_can_frame_t board_hal_mailbox[BOARD_HAL_MAILBOXES]; /* transmit mailboxes */
uint32_t board_hal_mailbox_used;                      /* mailboxes holding a frame (the bus empties them) */
uint32_t board_hal_recover_requests;
uint32_t board_hal_watchdog_kicks;
/* RCC_CSR's reset flags (BOARD_HAL_RESET_*), cleared when read; kept out of .bss (board_hal.h) */
__attribute__((section(".noinit"))) uint32_t board_hal_reset_flags;
float board_hal_dac_v[ABS_HAL_N_WHEELS];
bool board_hal_modulate[ABS_HAL_N_WHEELS];
bool board_hal_enable;

/* --- the amplifier side's state */
static const amp_safety_params_t board_hal_amp_params = {.command_timeout_us = 50000u,
                                                           .status_timeout_cmds = 30u};
amp_safety_state_t board_hal_amp_state;
amp_safety_inputs_t board_hal_amp_inputs;
amp_safety_outputs_t board_hal_amp_outputs;
static bool board_hal_discharge;

uint32_t abs_hal_time_us(void)
{
    return board_hal_time_us;
}

abs_hal_tx_status_t abs_hal_can_send(const abs_can_frame_t *frame)
{
    abs_hal_tx_status_t status = ABS_HAL_TX_OK;
    if ((board_hal_can.state == ABS_HAL_CAN_BUS_OFF) || (board_hal_can.state == ABS_HAL_CAN_RECOVERING)) {
        status = ABS_HAL_TX_BUS_OFF;
    } else if (board_hal_mailbox_used >= BOARD_HAL_MAILBOXES) {
        status = ABS_HAL_TX_FULL;
    } else {
        board_hal_mailbox[board_hal_mailbox_used] = *frame;
        board_hal_mailbox_used++;
    }
    return status;
}

void abs_hal_can_status(abs_hal_can_status_t *status)
{
    *status = board_hal_can;
}

void abs_hal_can_recover(void)
{
    if (board_hal_can.state == ABS_HAL_CAN_BUS_OFF) {
        board_hal_can.state = ABS_HAL_CAN_RECOVERING; /* FDCAN: clear CCCR.INIT */
        board_hal_recover_requests++;
    }
}

void abs_hal_piezo_write(const abs_hal_piezo_cmd_t *cmd)
{
    amp_real_t volt[ABS_HAL_N_WHEELS];
    bool modulate[ABS_HAL_N_WHEELS];
    uint32_t i;
    for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
        volt[i] = cmd->voltage_v[i];
        modulate[i] = cmd->mode[i] == ABS_HAL_VALVE_MODULATE;
    }
    board_hal_discharge = cmd->discharge;
    (void)amp_safety_on_command(&board_hal_amp_params, &board_hal_amp_state, ABS_E2E_OK, volt, modulate,
                                abs_hal_time_us());
}

void abs_hal_piezo_safe_state(void)
{
    uint32_t i;
    board_hal_enable = false;
    for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
        board_hal_modulate[i] = false;
    }
}

void abs_hal_watchdog_kick(void)
{
    board_hal_watchdog_kicks++; /* IWDG_KR = 0xAAAA */
}

abs_hal_reset_cause_t abs_hal_reset_cause(void)
{
    const uint32_t flags = board_hal_reset_flags;
    abs_hal_reset_cause_t cause = ABS_HAL_RESET_OTHER;
    if ((flags & BOARD_HAL_RESET_WATCHDOG) != 0u) { /* before PIN: a watchdog reset sets PINRSTF too */
        cause = ABS_HAL_RESET_WATCHDOG;
    } else if ((flags & BOARD_HAL_RESET_POWER_ON) != 0u) {
        cause = ABS_HAL_RESET_POWER_ON;
    } else {
        /* pin, software or low-power reset */
    }
    board_hal_reset_flags = 0u; /* RCC_CSR |= RMVF */
    return cause;
}

void board_hal_init(void)
{
    uint32_t i;
    amp_safety_init(&board_hal_amp_state, abs_hal_time_us());
    for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
        board_hal_amp_inputs.stage_fault[i] = (uint8_t)AMP_FAULT_OK;
        board_hal_amp_inputs.stage_limit_v[i] = BOARD_HAL_RAIL_V;
        board_hal_dac_v[i] = 0.0f;
    }
    board_hal_discharge = false;
    abs_hal_piezo_safe_state();
}

void board_hal_amp_tick(void)
{
    board_hal_amp_inputs.now_us = abs_hal_time_us();
    amp_safety_step(&board_hal_amp_params, &board_hal_amp_state, &board_hal_amp_inputs,
                    &board_hal_amp_outputs);
    if (board_hal_amp_outputs.enable && (!board_hal_discharge)) {
        uint32_t i;
        for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
            board_hal_dac_v[i] = amp_safety_limit_command(board_hal_amp_outputs.voltage_v[i], board_hal_dac_v[i],
                                                          -BOARD_HAL_RAIL_V, BOARD_HAL_RAIL_V,
                                                          board_hal_amp_inputs.stage_limit_v[i]);
            board_hal_modulate[i] = board_hal_amp_outputs.modulate[i];
        }
        board_hal_enable = true;
    } else {
        abs_hal_piezo_safe_state();
    }
}
