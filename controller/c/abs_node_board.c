/*
 * abs_node_board.c - the node's board-facing entry points of abs_hal.h (abs_node_init, abs_node_can_rx,
 * abs_node_tick) around the one static node instance and its receive ring (C99).
 *
 * The only file of the node with static state: ABS_NODE_BOARD holds the abs_node_t, its const
 * configuration and calibration, the receive ring (its producer is the CAN RX ISR, its consumer the tick)
 * and the tick's time base. Everything else is in abs_node.c / abs_shell.c on the structs passed in.
 * Beyond abs_hal.h's three entry points it exports abs_node_board.h's: a start-up with a table of
 * calibrations (abs_node_board_init), the stopping tick, the heartbeat and the refused-cycle count, for a
 * harness around the same node (abs-ecu-c links this file as it is).
 *
 * Calibration: the generated const headers, as the other board images (docs/porting.md section 4):
 * abs_core_params.h (python -m controller.core.gen_params: ABS_CORE_PARAMS, the core's calibration of one
 * road) and abs_safety_params.h (tools.board.safety.render_params_header: ABS_SAFETY_PARAMS, the
 * monitors' calibration, and ABS_SAFETY_RX_TIMEOUT_NS, the receive timeouts from the DBC cycle times).
 * abs_node_init: a board has one calibrated road: every (road, sensing) entry of the table is that
 * calibration, and the road is fixed (SIM_Control, the simulation harness's frame, selects nothing on a
 * vehicle). abs_node_board_init: the caller's table and choice (abs-ecu-c: abs-ecu's 2 x 3 x 2 table,
 * --road / --sensing / --target, SIM_Control's road and sensing followed before the start).
 *
 * Start-up (abs_node_init, abs_node_board_init): the outputs to the safe state, abs_hal_reset_cause() once:
 * after a reset by the hardware watchdog the node records the latched DTC WATCHDOG_RESET (C1101-47,
 * FAILSAFE until the next power-on) in its first cycle (abs_node_config_t.reset_cause).
 *
 * The tick (abs_node_tick, 1 kHz, below the CAN RX ISR's priority), in this order:
 *   1. time: abs_hal_time_us() once; the node's int64_t ns clock advances by the wrap-safe elapsed time
 *      (abs_time.h). A tick that starts more than 1.5 periods after the previous one is a deadline miss,
 *      one ABS_NODE_BOARD_STALL_US or more after it a stall (the supervisor's DEADLINE monitor: FAILSAFE
 *      with DTC C-DEADLINE, the node's own watchdog of a starved tick); the periods skipped are overruns.
 *   2. the receive ring drained: every frame to abs_node_on_frame() with its own time (the ISR's
 *      timestamp_us, converted to the node's clock); frames the ring dropped are counted (rx_dropped).
 *   3. the CAN controller's state (abs_hal_can_status) to abs_node_can_status(): error passive -> lamp,
 *      bus-off -> the safe state; the node calls abs_hal_can_recover() when it decides.
 *   4. abs_node_cycle(): supervision, core step, transmit schedule; a refused calibration latches an
 *      internal error (FAILSAFE) and sends the safe command.
 *   5. the frames to abs_hal_can_send() in the schedule's order; a full mailbox is counted (tx_full).
 *   6. the piezo command to abs_hal_piezo_write() (the values just encoded into ABS_PiezoCmd).
 *   7. abs_hal_watchdog_kick() only if the cycle completed and passed (no refused calibration, no
 *      internal error latched): a node that stops passing stops kicking, and the watchdog resets the MCU
 *      into the hardware's safe state.
 */
#include <stddef.h>
#include <stdint.h>

#include "abs_core_params.h"
#include "abs_hal.h"
#include "abs_node.h"
#include "abs_node_board.h"
#include "abs_rx_ring.h"
#include "abs_safety_params.h"
#include "abs_time.h"

#define ABS_NODE_BOARD_STALL_US (10000u) /* controller.safety.supervisor STALL_MAX_S = 10 ms */
#define ABS_NODE_BOARD_DIV_STATUS (10u)  /* ABS_Status / ABS_StatusDtc: 10 ms DBC cycle at 1 ms */
#define ABS_NODE_BOARD_DIV_DIAG (20u)    /* ABS_Diag: 20 ms */

typedef struct {
    abs_node_t node;
    abs_rx_ring_t ring;
    abs_node_calibration_t calibration; /* abs_node_init's one calibration (the generated headers) */
    abs_node_config_t config;
    int64_t now_ns;       /* the node's clock */
    uint32_t last_us;     /* abs_hal_time_us() of the previous tick */
    uint32_t started;     /* 1 after the first tick */
    uint32_t rx_dropped;  /* frames the ring refused (its dropped count at the last tick) */
    uint32_t tx_full;     /* frames abs_hal_can_send() could not queue */
    uint32_t refused;     /* cycles refused by the calibration choice */
    uint32_t ready;       /* 1: the node was set up (0: a refused configuration, outputs held safe) */
} abs_node_board_t;

static abs_node_board_t ABS_NODE_BOARD;

static real_t max_real(real_t a, real_t b)
{
    return (a > b) ? a : b;
}

/* abs_node_init and abs_node_board_init: the configuration from the calibration choice, the node, the
 * receive ring and the time base. */
static int32_t board_setup(abs_node_board_t *b, const abs_node_board_calibration_t *cal)
{
    const abs_node_calibration_t *first;
    uint32_t r;
    uint32_t i;
    int32_t rc = -1;
    abs_hal_piezo_safe_state();
    for (r = 0u; r < ABS_NODE_N_ROADS; r++) {
        b->config.calibration[r][0] = cal->calibration[r][0];
        b->config.calibration[r][1] = cal->calibration[r][1];
    }
    b->config.road = cal->road;
    b->config.sensing = cal->sensing;
    b->config.paper_target = cal->paper_target;
    b->config.div_status = ABS_NODE_BOARD_DIV_STATUS;
    b->config.div_diag = ABS_NODE_BOARD_DIV_DIAG;
    /* after a watchdog reset the node starts with its latched DTC (WATCHDOG_RESET, FAILSAFE) */
    b->config.reset_cause = (abs_hal_reset_cause() == ABS_HAL_RESET_WATCHDOG) ? 1u : 0u;
    for (i = 0u; i < ABS_SHELL_N_RX; i++) {
        b->config.rx_timeout_ns[i] = ABS_SAFETY_RX_TIMEOUT_NS[i];
    }
    abs_rx_ring_init(&b->ring);
    b->now_ns = 0;
    b->last_us = abs_hal_time_us();
    b->started = 0u;
    b->rx_dropped = 0u;
    b->tx_full = 0u;
    b->refused = 0u;
    b->ready = 0u;
    /* the command limits of the start-up calibration, as EcuNode's (params_for(-1, -1)) */
    first = (cal->road < (int32_t)ABS_NODE_N_ROADS) ? abs_node_select(&b->config, -1, -1) : NULL;
    if (first != NULL) {
        b->config.max_step_v = first->core.derived.max_step_v;
        b->config.limit_v = max_real(-first->core.voltage_min_v, first->core.voltage_max_v);
        if (abs_node_setup(&b->node, &b->config) == 0) {
            b->ready = 1u;
            rc = 0;
        }
    }
    return rc;
}

void abs_node_init(void)
{
    abs_node_board_t *b = &ABS_NODE_BOARD;
    abs_node_board_calibration_t cal;
    uint32_t r;
    b->calibration.core = ABS_CORE_PARAMS;
    b->calibration.safety = ABS_SAFETY_PARAMS;
    for (r = 0u; r < ABS_NODE_N_ROADS; r++) {
        cal.calibration[r][0] = &b->calibration;
        cal.calibration[r][1] = &b->calibration;
    }
    cal.road = 0;
    cal.sensing = ABS_NODE_SENSING_REALISTIC;
    cal.paper_target = (uint8_t)((ABS_CORE_PARAMS.derived.adaptive != 0u) ? 0u : 1u);
    (void)board_setup(b, &cal); /* the generated table is complete and its road in range: never refused */
}

int32_t abs_node_board_init(const abs_node_board_calibration_t *calibration)
{
    return board_setup(&ABS_NODE_BOARD, calibration);
}

bool abs_node_can_rx(const abs_can_frame_t *frame)
{
    return abs_rx_ring_push(&ABS_NODE_BOARD.ring, frame);
}

/* Step 1 of the tick: the node's clock and its own lateness. */
static void advance_clock(abs_node_board_t *b, uint32_t now_us)
{
    const uint32_t elapsed_us = abs_time_elapsed_us(now_us, b->last_us);
    b->last_us = now_us;
    b->now_ns += (int64_t)elapsed_us * 1000;
    if (b->started == 0u) {
        b->started = 1u; /* the first tick has no previous one to be late against */
    } else if (elapsed_us > (ABS_HAL_TICK_PERIOD_US + (ABS_HAL_TICK_PERIOD_US / 2u))) {
        b->node.deadline_misses++;
        /* the ticks that did not happen: the elapsed periods, rounded, less this one */
        const uint32_t periods = (elapsed_us + (ABS_HAL_TICK_PERIOD_US / 2u)) / ABS_HAL_TICK_PERIOD_US;
        b->node.overruns += (int64_t)periods - 1;
        if (elapsed_us >= ABS_NODE_BOARD_STALL_US) {
            b->node.stalls++;
        }
    } else {
        /* on time */
    }
}

/* Step 5 of the tick (and the heartbeat): message tx's frame as the node encoded it, to the controller. */
static void send_tx(abs_node_board_t *b, uint32_t tx, uint32_t now_us)
{
    const abs_codec_message_t *m = abs_shell_tx_message(tx);
    abs_can_frame_t f;
    uint32_t k;
    f.id = m->frame_id;
    f.timestamp_us = now_us;
    f.dlc = m->length;
    for (k = 0u; k < ABS_CAN_MAX_DLC; k++) {
        f.data[k] = (k < (uint32_t)m->length) ? b->node.shell.frame[tx][k] : 0u;
    }
    if (abs_hal_can_send(&f) == ABS_HAL_TX_FULL) {
        b->tx_full++;
    }
}

/* abs_node_tick and the stopping tick: steps 1 to 7 of the file comment. */
static void board_tick(abs_node_board_t *b, uint8_t stopping)
{
    abs_node_t *node = &b->node;
    const uint32_t now_us = abs_hal_time_us();
    abs_can_frame_t f;
    abs_hal_can_status_t can;
    abs_hal_piezo_cmd_t cmd;
    int32_t n;
    uint32_t i;
    uint8_t passed = 1u;

    advance_clock(b, now_us);
    while (abs_rx_ring_pop(&b->ring, &f)) {
        const int64_t age_ns = (int64_t)abs_time_elapsed_us(now_us, f.timestamp_us) * 1000;
        (void)abs_node_on_frame(node, f.id, f.data, (uint32_t)f.dlc, b->now_ns - age_ns);
    }
    b->rx_dropped = b->ring.dropped;

    abs_hal_can_status(&can);
    if ((abs_node_can_status(node, (int32_t)can.state, b->now_ns) & ABS_NODE_CAN_RECOVER) != 0u) {
        abs_hal_can_recover();
    }

    n = abs_node_cycle(node, b->now_ns, stopping);
    if (n < 0) {
        b->refused++;
        node->safety.internal_error = 1u; /* latched FAILSAFE from the next cycle on, as the runtime does */
        abs_node_encode_safe(node);
        passed = 0u;
    }

    for (i = 0u; i < node->n_tx; i++) {
        send_tx(b, node->tx[i], now_us);
    }

    for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
        cmd.voltage_v[i] = (float)node->shell.sent_v[i];
        cmd.mode[i] = (node->shell.sent_mod[i] != 0) ? ABS_HAL_VALVE_MODULATE : ABS_HAL_VALVE_PASS_THROUGH;
    }
    cmd.discharge = node->discharge != 0u;
    abs_hal_piezo_write(&cmd);

    if ((passed != 0u) && (node->safety.internal_error == 0u)) {
        abs_hal_watchdog_kick();
    }
}

void abs_node_tick(void)
{
    abs_node_board_t *b = &ABS_NODE_BOARD;
    if (b->ready != 0u) {
        board_tick(b, 0u);
    } else {
        abs_hal_piezo_safe_state(); /* a refused configuration: no node to run, no watchdog kick */
    }
}

bool abs_node_board_stop_tick(void)
{
    abs_node_board_t *b = &ABS_NODE_BOARD;
    bool zero = true;
    if (b->ready != 0u) {
        uint32_t i;
        board_tick(b, 1u);
        for (i = 0u; i < ABS_HAL_N_WHEELS; i++) {
            zero = zero && (b->node.shell.sent_v[i] == (real_t)0.0);
        }
    } else {
        abs_hal_piezo_safe_state();
    }
    return zero;
}

void abs_node_board_heartbeat(void)
{
    abs_node_board_t *b = &ABS_NODE_BOARD;
    if (b->ready != 0u) {
        send_tx(b, abs_node_heartbeat(&b->node), abs_hal_time_us());
    }
}

uint32_t abs_node_board_refused(void)
{
    return ABS_NODE_BOARD.refused;
}
