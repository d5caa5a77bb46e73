/*
 * abs_ecu_node.h - abs-ecu-c's calibration choice onto the board node (C99): abs-ecu's table of
 * calibrations (abs_ecu_calibration.h, generated) and its --road / --sensing / --target, started through
 * abs_node_board.h's abs_node_board_init. Everything else the executable needs from the node is
 * abs_hal.h's three entry points and abs_node_board.h (the stopping tick, the heartbeat, the refused
 * count): controller/c/abs_node_board.c is linked as a board links it.
 *
 * All calls: the executable's single thread, before the first tick.
 */
#ifndef ABS_ECU_NODE_H
#define ABS_ECU_NODE_H

#include <stdint.h>

/* --road / --sensing: "auto", SIM_Control's (as abs-ecu's EcuConfig(road=None, sensing=None)). */
#define ABS_ECU_NODE_AUTO (-1)

/* controller.node.CALIBRATION_REFUSED, the message of abs-ecu's CalibrationRefusedError (paper target and
 * a CUSTOM road from SIM_Control): abs-ecu-c prints it the way abs-ecu does ("abs-ecu-c: error: ...",
 * exit 2). tests/test_ecu_c.py checks the two texts are equal. */
#define ABS_ECU_NODE_CALIBRATION_REFUSED                                                                    \
    "the harness reports a custom road (SIM_Control SimSurface = CUSTOM: a surface file, segments or "     \
    "split-mu), whose target slip the ECU is not told; paper target mode needs one of the calibrated roads " \
    "(--road dry_asphalt|wet_asphalt|wet_jennite) -- or use --target adaptive"

/* abs_node_board_init with abs-ecu's calibration for road (Road: 0 dry asphalt, 1 wet asphalt, 2 wet
 * jennite, or ABS_ECU_NODE_AUTO), sensing (0 ideal, 1 realistic, or ABS_ECU_NODE_AUTO) and paper_target
 * (0 adaptive, 1 paper). Returns 0, or -1 for a value out of range (the node is then not started). */
int32_t abs_ecu_node_init(int32_t road, int32_t sensing, uint8_t paper_target);

/* Identifier of the frame that completes a sensor set (PIEZO_BrakePressure, 0x020): lockstep runs one
 * tick on its arrival (controller/io/shell.py SET_TRIGGER_SLOT). */
uint32_t abs_ecu_node_set_trigger_id(void);

#endif /* ABS_ECU_NODE_H */
