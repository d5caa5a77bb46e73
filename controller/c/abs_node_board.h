/*
 * abs_node_board.h - the board node's entry points beyond abs_hal.h's three (C99): a start-up with a
 * calibration table, the stopping tick, the heartbeat, and what the node refused.
 *
 * Implemented in abs_node_board.c beside abs_node_init / abs_node_can_rx / abs_node_tick, on the same one
 * static node instance. A vehicle board needs none of them (abs_node_init takes its one calibrated road
 * from the generated headers; its safe state is abs_hal_piezo_safe_state() and the watchdog). A board
 * that serves several calibrations, or a harness around the node (abs-ecu-c: controller/c/posix,
 * lockstep and a clean stop on SIGINT / SIGTERM), uses these instead of copying the tick.
 *
 * Contexts: all calls from the tick's context (never concurrently with abs_node_tick, never from the CAN
 * RX ISR); abs_node_board_init instead of abs_node_init, once, at the same point of the start-up (after
 * the clock runs, before the receive interrupt and the tick are enabled).
 */
#ifndef ABS_NODE_BOARD_H
#define ABS_NODE_BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "abs_hal.h"
#include "abs_node.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The calibration choice of a node (controller.node.EcuConfig: road, sensing, target_mode, and the table
 * of EcuConfig.calibration(road, ideal)). The table and the calibrations it points to must live for the
 * node's whole life (const data, static storage). */
typedef struct {
    /* [road][ideal] as abs_node_config_t.calibration: every entry non-NULL */
    const abs_node_calibration_t *calibration[ABS_NODE_N_ROADS][2];
    int32_t road;         /* fixed road 0..2, or -1: SIM_Control's (dry asphalt until it arrives) */
    int32_t sensing;      /* fixed sensing 0 ideal / 1 realistic, or -1: SIM_Control's (realistic until then) */
    uint8_t paper_target; /* 1: target_mode "paper" (a CUSTOM road from SIM_Control is refused) */
} abs_node_board_calibration_t;

/* abs_node_init with this calibration choice instead of the generated headers' one road (the receive
 * timeouts and the transmit schedule are the board's, as abs_node_init's). The outputs go to the safe
 * state first. Returns 0, or -1 when abs_node_setup refuses the configuration (a NULL entry, a road or
 * sensing out of range): the node then stays in its safe state and never kicks the watchdog. */
int32_t abs_node_board_init(const abs_node_board_calibration_t *calibration);

/* One tick as abs_node_tick (clock, receive ring, CAN state, cycle, frames, piezo outputs, watchdog) with
 * the node stopping (EcuNode.cycle(now, stopping=True): PASSIVE, the safe command slewed to 0 V, the
 * discharge request, ABS_Status + ABS_StatusDtc every tick). A harness's clean stop calls it until it
 * returns true and once more (a lossy bus), as EcuRuntime.send_safe does; then abs_hal_piezo_safe_state().
 * Returns true once every voltage this tick sent in ABS_PiezoCmd is 0 V. */
bool abs_node_board_stop_tick(void);

/* ABS_Status outside the tick (EcuNode.heartbeat: the mode, the discharge request, the counters), sent
 * through abs_hal_can_send: a lockstep harness tells the plant it is on the bus before the first sensor
 * set. No node state changes but the message's E2E counter. */
void abs_node_board_heartbeat(void);

/* Ticks whose cycle the calibration choice refused (paper target and a CUSTOM road from SIM_Control,
 * ABS_NODE_ERR_CALIBRATION_REFUSED): each latched the internal error (FAILSAFE), sent the safe command and
 * did not kick the watchdog. A harness ends on the first one with CalibrationRefusedError's message. */
uint32_t abs_node_board_refused(void);

#ifdef __cplusplus
}
#endif

#endif /* ABS_NODE_BOARD_H */
