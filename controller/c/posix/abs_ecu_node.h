/*
 * abs_ecu_node.h - what abs-ecu-c (abs_ecu_main.c) needs from the ECU node beyond abs_hal.h's three
 * board entry points (abs_node_init, abs_node_can_rx, abs_node_tick). A thin adapter onto the node's own
 * API (controller/c/abs_node.h); a board needs none of it: it has no lockstep heartbeat, its safe state
 * is abs_hal_piezo_safe_state() and its tick measures its own lateness.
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

/* One stopping cycle at abs_hal_time_us(): PASS_THROUGH, discharge request, voltage slewed to 0 V, the
 * frames sent (EcuRuntime.send_safe's cycle). True once every sent voltage is 0 V. */
bool abs_ecu_node_safe_cycle(void);

/* The loop's timing so far (realtime): deadline misses and overruns for ABS_Status, stalls (a cycle ending
 * >= 10 ms late) for the supervisor's DEADLINE check, as EcuRuntime feeds EcuNode. */
void abs_ecu_node_report_timing(uint32_t deadline_misses, uint32_t overruns, uint32_t stalls);

#endif /* ABS_ECU_NODE_H */
