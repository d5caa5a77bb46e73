/*
 * abs_ecu_node.h - what abs-ecu-c (abs_ecu_main.c) needs from the ECU node beyond abs_hal.h's three
 * board entry points (abs_node_init, abs_node_can_rx, abs_node_tick): the lockstep heartbeat and the
 * stopping cycle. A thin adapter (abs_ecu_node.c) onto the board node's one static instance
 * (controller/c/abs_node_board.c); a board needs neither: it has no lockstep, and its safe state is
 * abs_hal_piezo_safe_state() and the watchdog.
 *
 * The node measures its own lateness (abs_node_tick: a tick more than 1.5 periods after the previous one
 * is a deadline miss, 10 ms a stall), so the executable's own timing statistics are a second, independent
 * measurement of the same loop, not an input of the node.
 *
 * All calls: the executable's single thread, between ticks (never concurrently with abs_node_tick).
 */
#ifndef ABS_ECU_NODE_H
#define ABS_ECU_NODE_H

#include <stdbool.h>
#include <stdint.h>

/* Identifier of the frame that completes a sensor set (PIEZO_BrakePressure, 0x020): lockstep runs one
 * tick on its arrival (controller/io/shell.py SET_TRIGGER_SLOT). */
uint32_t abs_ecu_node_set_trigger_id(void);

/* Lockstep, before the first set: send one ABS_Status (EcuNode.heartbeat) so the plant sees the ECU. */
void abs_ecu_node_heartbeat(void);

/* One tick at abs_hal_time_us() with the node stopping (EcuNode.cycle(now, stopping=True): PASSIVE, the
 * safe command slewed to 0 V, the discharge request, ABS_Status every period), its frames sent, as
 * EcuRuntime.send_safe's cycle. True once every voltage sent in ABS_PiezoCmd is 0 V. */
bool abs_ecu_node_safe_cycle(void);

#endif /* ABS_ECU_NODE_H */
