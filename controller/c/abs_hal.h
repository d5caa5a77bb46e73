/*
 * abs_hal.h - what the ABS ECU node needs from a board, and nothing else (C99).
 *
 * Two directions:
 *   - abs_hal_*  : provided by the board (the STM32 port, the POSIX port over SocketCAN), called by the
 *                  node. Non-blocking, bounded time, callable from the contexts listed per function.
 *   - abs_node_* : provided by the node (the C port of controller/node.py's EcuNode), called by the
 *                  board's start-up code and interrupt handlers. Declared here so that a board can be
 *                  written against this header alone. Implemented in controller/c/abs_node_board.c around
 *                  the node of controller/c/abs_node.h (docs/porting.md section 7, "The node in C").
 *
 * Time base: abs_hal_time_us(), a free-running uint32_t microsecond clock that wraps every 71.6 min;
 * every comparison goes through common/c/abs_time.h (wrap-safe). Units: SI with the unit in the name.
 * Wheel order FL, FR, RL, RR (ABS_HAL_N_WHEELS).
 *
 * Contexts on a Cortex-M board (priorities from high to low):
 *   CAN RX ISR      -> abs_node_can_rx()                    (producer of the node's receive ring)
 *   1 kHz tick      -> abs_node_tick()                      (timer ISR, or a task it releases)
 *   CAN status ISR  -> nothing: the node polls abs_hal_can_state() once per tick (deterministic, no
 *                      second writer of node state)
 *   fault handlers  -> abs_hal_piezo_safe_state()           (HardFault, watchdog early-warning, NMI)
 *   start-up        -> abs_hal_reset_cause()                (once, by abs_node_init)
 * The integrated board (controller and amplifier on one MCU) implements abs_hal_piezo_* on its own DAC
 * and valve drivers; the split board (ECU commanding a PIEZO_AMP node over CAN) implements them as "do
 * nothing": the command then reaches the amplifier only as ABS_PiezoCmd (docs/porting.md, node roles).
 */
#ifndef ABS_HAL_H
#define ABS_HAL_H

#include <stdbool.h>
#include <stdint.h>

#include "abs_rx_ring.h"
#include "abs_time.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_HAL_N_WHEELS (4u)
#define ABS_HAL_TICK_PERIOD_US (1000u) /* the control period: 1 kHz (ControllerParams.period_s) */

/* ---------------------------------------------------------------------------------------- clock */

/* Microseconds since an arbitrary origin, wrapping modulo 2^32 (71.6 min), monotonic between wraps,
 * resolution 1 us or better (a 32-bit timer at 1 MHz, or the cycle counter divided down).
 * Any context; constant time; never blocks. The node reads it once per tick (the tick's time) and the
 * receive ISR once per frame (abs_can_frame_t.timestamp_us). */
uint32_t abs_hal_time_us(void);

/* ------------------------------------------------------------------------------------------ CAN */

typedef enum {
    ABS_HAL_TX_OK = 0,      /* queued in a transmit mailbox / FIFO */
    ABS_HAL_TX_FULL = 1,    /* no free mailbox: the frame was not queued (the node counts it) */
    ABS_HAL_TX_BUS_OFF = 2  /* the controller is bus-off: nothing can be sent until recovery */
} abs_hal_tx_status_t;

/* Queue one classic CAN data frame (standard 11-bit id, dlc 0..8) for transmission; frame->timestamp_us
 * is ignored. Called by the node only, from the tick, up to 3 frames per tick (ABS_PiezoCmd every tick,
 * ABS_Status + ABS_StatusDtc at 10 ms, ABS_Diag at 20 ms 5 ms after them: three transmit mailboxes, as
 * bxCAN has, take every frame). Never blocks, never waits for the bus: at most a
 * copy into a mailbox (a few us). Transmit priority on the bus is the identifier's (ABS_PiezoCmd 0x010
 * wins arbitration); a board with a transmit FIFO must send in identifier order (FDCAN TX queue mode),
 * or a stale ABS_PiezoCmd can sit behind a status frame. */
abs_hal_tx_status_t abs_hal_can_send(const abs_can_frame_t *frame);

typedef enum {
    ABS_HAL_CAN_ERROR_ACTIVE = 0,  /* TEC and REC < 96: normal */
    ABS_HAL_CAN_ERROR_WARNING = 1, /* TEC or REC >= 96 */
    ABS_HAL_CAN_ERROR_PASSIVE = 2, /* TEC or REC >= 128: still sends, with passive error flags */
    ABS_HAL_CAN_BUS_OFF = 3,       /* TEC > 255: the controller has left the bus */
    ABS_HAL_CAN_RECOVERING = 4     /* abs_hal_can_recover() called: waiting for 128 x 11 recessive bits */
} abs_hal_can_state_t;

typedef struct {
    abs_hal_can_state_t state;
    uint8_t tx_error_count;  /* TEC (saturated at 255) */
    uint8_t rx_error_count;  /* REC (saturated at 255) */
    uint32_t bus_off_count;  /* bus-off entries since power-up (wraps) */
    uint32_t rx_overruns;    /* frames lost in the controller's own FIFO (hardware overrun) */
} abs_hal_can_status_t;

/* The controller's error state, read by the node once per tick (its CAN monitor: error passive is a
 * warning DTC, bus-off the safe state with a DTC). Task context; a register read, constant time. */
void abs_hal_can_status(abs_hal_can_status_t *status);

/* Start bus-off recovery (STM32 FDCAN: clear CCCR.INIT; the controller rejoins after 128 x 11
 * recessive bits, about 1.4 ms at 1 Mbit/s). The node decides when (not the hardware: bxCAN's ABOM
 * must be off) so that a babbling node does not re-enter the bus at full rate. Task context; returns
 * at once, the state reads ABS_HAL_CAN_RECOVERING until the controller is back or bus-off again. */
void abs_hal_can_recover(void);

/* ------------------------------------------------------------------------- piezo outputs */

typedef enum {
    ABS_HAL_VALVE_PASS_THROUGH = 0, /* master-cylinder pressure reaches the brake (VlvMode 0) */
    ABS_HAL_VALVE_MODULATE = 1      /* the piezovalve sets the brake pressure (VlvMode 1) */
} abs_hal_valve_mode_t;

typedef struct {
    float voltage_v[ABS_HAL_N_WHEELS];               /* stack voltage command, within +-350 V */
    abs_hal_valve_mode_t mode[ABS_HAL_N_WHEELS];     /* valve mode per wheel */
    bool discharge;                                   /* disable the amplifier: stacks bleed to 0 V */
} abs_hal_piezo_cmd_t;

/* Apply this tick's piezo command: the node calls it once per tick, after the control step, with the
 * same values it encodes into ABS_PiezoCmd (the integrated board drives its amplifier stages from it and
 * still sends the frame for monitoring). The board clamps to its own rails (a NaN or out-of-range value
 * is the node's bug, but must not reach a DAC: hold the previous output, piezo_amp/c/amp_safety.h
 * amp_safety_limit_command()), and holds the output until the next call (zero-order hold).
 * If no call arrives for the amplifier's command timeout (50 ms, as a PIEZO_AMP node without
 * ABS_PiezoCmd), the board itself goes to the safe state: it must not trust a stalled node.
 * Task context (the tick); a few register writes. */
void abs_hal_piezo_write(const abs_hal_piezo_cmd_t *cmd);

/* Safe state now: every valve PASS_THROUGH, amplifier disabled (stacks discharged through their bleed
 * resistors, never shorted). Any context, including HardFault and the watchdog's early-warning
 * interrupt: no locks, no stack beyond a few words, idempotent. */
void abs_hal_piezo_safe_state(void);

/* ------------------------------------------------------------------------------ watchdog */

/* Refresh the independent watchdog (STM32 IWDG: write 0xAAAA to KR). The node calls it once per tick,
 * last, and only after a complete cycle whose checks passed (received, supervised, stepped, sent):
 * a tick that overruns, hangs or takes the safe state on an internal error stops kicking, and the
 * watchdog resets the MCU into the safe state (the hardware default of the outputs). The window is the
 * board's: e.g. 5 ms (5 missed ticks). Task context; constant time. */
void abs_hal_watchdog_kick(void);

typedef enum {
    ABS_HAL_RESET_POWER_ON = 0, /* power-on or brown-out reset: a new operation cycle */
    ABS_HAL_RESET_WATCHDOG = 1, /* the independent (or window) watchdog reset the MCU: the node hung or starved */
    ABS_HAL_RESET_OTHER = 2     /* reset pin, software reset (SYSRESETREQ), low-power reset */
} abs_hal_reset_cause_t;

/* Why the MCU last came out of reset. Called once, by abs_node_init (abs_node_board_init), before anything
 * else of the node runs; the node records ABS_HAL_RESET_WATCHDOG as the latched DTC WATCHDOG_RESET
 * (C1101-47, FAILSAFE until the next power-on: docs/reliability.md). The board reads its reset flags and
 * clears them, so that the next reset reports its own cause (STM32: RCC_CSR IWDGRSTF / WWDGRSTF ->
 * WATCHDOG, PORRSTF / BORRSTF -> POWER_ON, PINRSTF / SFTRSTF / LPWRRSTF -> OTHER, then RMVF; a pin reset
 * also sets PINRSTF, so test the watchdog flags first). A POSIX process returns POWER_ON. Start-up context;
 * constant time. */
abs_hal_reset_cause_t abs_hal_reset_cause(void);

/* ------------------------------------------------------------ node entry points (for boards) */

/* Once at start-up, after the clock runs and before the CAN receive interrupt and the tick are enabled.
 * Puts the outputs in the safe state (abs_hal_piezo_safe_state()) and reads abs_hal_reset_cause(). */
void abs_node_init(void);

/* Called by the board's CAN receive ISR for every received standard data frame, with timestamp_us set
 * from abs_hal_time_us(): queues it into the node's receive ring (common/c/abs_rx_ring.h, this ISR is
 * its only producer). False when the ring was full (the frame is dropped and counted; the node reports
 * the overrun). Filtering by identifier belongs in the controller's acceptance filters (the node's
 * receive list: the plant frames of docs/can.md) so that the ISR is not entered for foreign traffic.
 * ISR context; O(1) (abs_rx_ring_push(): instruction count in docs/porting.md). */
bool abs_node_can_rx(const abs_can_frame_t *frame);

/* The 1 kHz control tick (ABS_HAL_TICK_PERIOD_US), from a timer ISR or an RTOS task it releases, at a
 * lower priority than the CAN RX ISR. Drains the receive ring, runs supervision, the core step and the
 * transmit schedule, writes the piezo outputs and kicks the watchdog. Must finish within the period;
 * the node measures its own lateness from abs_hal_time_us() (deadline misses in ABS_Status). */
void abs_node_tick(void);

#ifdef __cplusplus
}
#endif

#endif /* ABS_HAL_H */
