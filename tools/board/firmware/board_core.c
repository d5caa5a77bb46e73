/*
 * board_core.c - the board application around the controller core: how a piezo driver board calls
 * abs_core_step() once per 1 ms tick (docs/porting.md section 6).
 *
 * Memory: the calibration is const (flash, generated from the Python ControllerParams into
 * abs_core_params.h by python -m controller.core.gen_params); state, inputs and outputs are statically allocated once here, by the application,
 * never inside the core. The tick ISR reads nothing but board_core_inputs, which the CAN shell filled
 * (decode + E2E + supervisor validity flags) before the tick, and leaves board_core_outputs for the
 * shell to encode into ABS_PiezoCmd and to write to the amplifier DAC.
 *
 * In the emulator (tools/board/emulator.py) the CAN shell is the Python test: it writes the recorded
 * inputs of each period into board_core_inputs and calls abs_core_step with the same four pointers, so
 * the instruction count is that of the step alone.
 */
#include <stddef.h>
#include <stdint.h>

#include "abs_core.h"
#include "board.h"
#include "abs_core_params.h"

abs_core_state_t board_core_state;
abs_core_inputs_t board_core_inputs;
abs_core_outputs_t board_core_outputs;
/* Emulator metadata, kept by the linker script (section .board_meta) although no code reads it. */
#define BOARD_META __attribute__((section(".board_meta"), used))
BOARD_META const abs_core_params_t *const board_core_params = &ABS_CORE_PARAMS;

/* Field offsets and sizes the emulator needs to fill the structs (order: tools/board/record.py
 * INPUT_FIELDS and OUTPUT_FIELDS); the last entries are sizeof of the struct and of real_t. */
BOARD_META const uint32_t board_core_inputs_layout[] = {
    offsetof(abs_core_inputs_t, wheel_speed_radps),
    offsetof(abs_core_inputs_t, brake_pressure_pa),
    offsetof(abs_core_inputs_t, stack_voltage_v),
    offsetof(abs_core_inputs_t, true_slip_rate_per_s),
    offsetof(abs_core_inputs_t, accel_mps2),
    offsetof(abs_core_inputs_t, master_pressure_pa),
    offsetof(abs_core_inputs_t, true_speed_mps),
    offsetof(abs_core_inputs_t, wheel_speed_valid),
    offsetof(abs_core_inputs_t, pressure_valid),
    offsetof(abs_core_inputs_t, accel_valid),
    offsetof(abs_core_inputs_t, master_valid),
    offsetof(abs_core_inputs_t, pedal_pressed),
    offsetof(abs_core_inputs_t, truth_valid),
    sizeof(abs_core_inputs_t),
    sizeof(real_t),
};
BOARD_META const uint32_t board_core_outputs_layout[] = {
    offsetof(abs_core_outputs_t, voltage_v),
    offsetof(abs_core_outputs_t, speed_estimate_mps),
    offsetof(abs_core_outputs_t, slip),
    offsetof(abs_core_outputs_t, slip_rate_per_s),
    offsetof(abs_core_outputs_t, sliding_surface),
    offsetof(abs_core_outputs_t, mu_estimate),
    offsetof(abs_core_outputs_t, peak_slip_estimate),
    offsetof(abs_core_outputs_t, target_slip),
    offsetof(abs_core_outputs_t, modulate),
    offsetof(abs_core_outputs_t, abs_active),
    sizeof(abs_core_outputs_t),
    sizeof(real_t),
};

void board_main(void)
{
    abs_core_init(&board_core_state);
    board_safe_state();
    board_idle();
}

void board_tick_isr(void)
{
    abs_core_step(&ABS_CORE_PARAMS, &board_core_state, &board_core_inputs, &board_core_outputs);
    /* here the board writes board_core_outputs.voltage_v to the amplifier DAC, the valve modes to their
     * outputs, and queues ABS_PiezoCmd (counter + CRC: abs_e2e_p11_protect) */
}

void board_safe_state(void)
{
    uint32_t i;
    for (i = 0u; i < ABS_CORE_N_WHEELS; i++) {
        board_core_outputs.voltage_v[i] = 0.0f;
        board_core_outputs.modulate[i] = 0u;
        board_core_outputs.abs_active[i] = 0u;
    }
}
