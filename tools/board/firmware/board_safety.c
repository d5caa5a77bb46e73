/*
 * board_safety.c - the board application around the ECU's safety logic (controller/safety/c): how the
 * node calls it on a piezo driver board (docs/porting.md, "The safety port").
 *
 * Memory: the calibration and the receive timeouts are const (flash, generated from the Python
 * ControllerParams and the DBC cycle times into abs_safety_params.h by tools/board/safety.py); every
 * state struct is statically allocated once here, by the application, never inside the library.
 *
 * One tick: the frames the CAN receive task drained from the ISR ring this period go through the E2E
 * receive state machine and the per-frame monitors (here: one frame of every supervised message, the
 * worst case of a period), then the supervisor step, the decision into the core's inputs, and the
 * command history. The measured entry is abs_supervisor_step (stack root of tools/board/stack.py).
 */
#include <stdint.h>

#include "abs_modes.h"
#include "abs_monitors.h"
#include "abs_rx.h"
#include "abs_safety_params.h"
#include "abs_supervisor.h"
#include "board.h"

abs_rx_checker_t board_safety_checker;
abs_rx_status_t board_safety_rx;
abs_supervisor_t board_safety_supervisor;
abs_safety_inputs_t board_safety_inputs;
abs_safety_outputs_t board_safety_outputs;
abs_core_inputs_t board_safety_signals;
volatile int32_t board_safety_frame_status[ABS_RX_N_COM_SLOTS];
volatile int64_t board_safety_now_ns;

void board_main(void)
{
    (void)abs_rx_check_init(&board_safety_checker, ABS_SAFETY_RX_TIMEOUT_NS, ABS_RX_MAX_SLOTS);
    abs_rx_status_init(&board_safety_rx);
    (void)abs_supervisor_init(&board_safety_supervisor, &ABS_SAFETY_PARAMS, ABS_RX_MAX_SLOTS);
    abs_safety_inputs_init(&board_safety_inputs);
    abs_safety_outputs_init(&board_safety_outputs);
    board_idle();
}

void board_tick_isr(void)
{
    static const int8_t modulate[4] = {1, 1, 0, 0};
    const int64_t now_ns = board_safety_now_ns;
    uint32_t slot;
    uint32_t i;
    for (slot = 0u; slot < ABS_RX_N_COM_SLOTS; slot++) {
        (void)abs_rx_check_on_status(&board_safety_checker, slot, board_safety_frame_status[slot], now_ns);
    }
    for (i = 0u; i < 4u; i++) {
        abs_monitors_wheel_sample(&board_safety_supervisor.monitors, i, board_safety_signals.wheel_speed_radps[i],
                                  now_ns);
        abs_monitors_amp_sample(&board_safety_supervisor.monitors, i, board_safety_signals.stack_voltage_v[i]);
    }
    board_safety_inputs.now_ns = now_ns;
    (void)abs_supervisor_step(&board_safety_supervisor, &board_safety_inputs, &board_safety_checker,
                              &board_safety_rx, &board_safety_signals, &board_safety_outputs);
    abs_modes_apply_decision(&board_safety_outputs, &board_safety_signals);
    abs_monitors_command_sent(&board_safety_supervisor.monitors, board_safety_signals.stack_voltage_v, modulate);
    board_safety_now_ns = now_ns + 1000000;
}

void board_safe_state(void)
{
    board_safety_supervisor.internal_error = 1u;
}
