/*
 * abs_ecu_node.c - abs_ecu_node.h over the board node (controller/c/abs_node_board.c), for abs-ecu-c.
 *
 * The board file keeps its node instance static (as a board's should) and its tick never stops; the
 * executable needs that instance for the lockstep heartbeat and a stopping tick. Rather than copy the
 * board's tick, this file compiles abs_node_board.c into its own translation unit (the executable links
 * this file *instead of* abs_node_board.c) with one change: the tick's abs_node_cycle(..., 0u) call goes
 * through ecu_node_cycle(), which ORs in the stopping flag set by abs_ecu_node_safe_cycle(). Everything
 * else (clock, lateness, receive ring, CAN state, transmit order, piezo outputs, watchdog) is the board's
 * code as it is. Second change: the board's core calibration with the adaptive target (below). The day abs_node_board.c exports a heartbeat and a stopping tick, this file shrinks to
 * calls of them (docs/porting.md section 7).
 */
#include "abs_ecu_node.h"

#include "abs_core_params.h" /* first: the include guards keep the declarations below out of the renaming */
#include "abs_node.h"

/* The calibration: abs-ecu's default (adaptive target) is the board header's (controller/core/c, paper
 * target) with the friction-peak search on; nothing else differs (tests/test_ecu_c.py checks this against
 * controller.node.EcuConfig). abs_node_board.c reads ABS_CORE_PARAMS at run time only (abs_node_init). */
static abs_core_params_t ecu_node_core_params(void)
{
    abs_core_params_t p = ABS_CORE_PARAMS;
    p.derived.adaptive = 1u;
    return p;
}

static uint8_t ecu_node_stopping;

static int32_t ecu_node_cycle(abs_node_t *node, int64_t now_ns, uint8_t stopping)
{
    return abs_node_cycle(node, now_ns, (uint8_t)(stopping | ecu_node_stopping));
}

#define abs_node_cycle ecu_node_cycle
#define ABS_CORE_PARAMS (ecu_node_core_params())
#include "abs_node_board.c"
#undef ABS_CORE_PARAMS
#undef abs_node_cycle

static void ecu_node_send(uint32_t tx)
{
    const abs_node_t *node = &ABS_NODE_BOARD.node;
    const abs_codec_message_t *m = abs_shell_tx_message(tx);
    abs_can_frame_t f;
    uint32_t k;
    f.id = m->frame_id;
    f.timestamp_us = abs_hal_time_us();
    f.dlc = m->length;
    for (k = 0u; k < ABS_CAN_MAX_DLC; k++) {
        f.data[k] = (k < (uint32_t)m->length) ? node->shell.frame[tx][k] : 0u;
    }
    if (abs_hal_can_send(&f) == ABS_HAL_TX_FULL) {
        ABS_NODE_BOARD.tx_full++;
    }
}

uint32_t abs_ecu_node_set_trigger_id(void)
{
    return abs_shell_rx_message(ABS_RX_SLOT_PRESSURE)->frame_id;
}

void abs_ecu_node_heartbeat(void)
{
    ecu_node_send(abs_node_heartbeat(&ABS_NODE_BOARD.node));
}

bool abs_ecu_node_safe_cycle(void)
{
    const abs_node_t *node = &ABS_NODE_BOARD.node;
    uint32_t i;
    bool zero = true;
    ecu_node_stopping = 1u;
    abs_node_tick();
    ecu_node_stopping = 0u;
    for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
        zero = zero && (node->shell.sent_v[i] == 0.0);
    }
    return zero;
}
