/*
 * abs_hal_posix.h - the Linux "board" under controller/c/abs_hal.h: SocketCAN raw sockets, the
 * monotonic clock, absolute-deadline sleeps, SCHED_FIFO where permitted, SIGINT/SIGTERM (C99 + POSIX).
 *
 * The board under the abs-ecu-c executable (controller/c/posix/abs_ecu_main.c): the node's C port on a PC or
 * an embedded Linux box. This file is the board side only; the node side (abs_node_*) is controller/c.
 *
 * One HAL per process (a board's peripherals are global; so is this one's socket): abs_hal_posix_open()
 * once, then the abs_hal_* calls of abs_hal.h. How a main loop uses it (single-threaded, deterministic):
 *
 *     abs_hal_posix_install_signals();            -- SIGINT/SIGTERM set the stop flag, nothing else
 *     (void)abs_hal_posix_realtime(80);           -- SCHED_FIFO 80 + mlockall where permitted, else as is
 *     if (abs_hal_posix_open("vcan0") != 0) ...   -- abs_hal_posix_error() says why
 *     abs_node_init();
 *     deadline = abs_hal_posix_now_ns();
 *     while (!abs_hal_posix_stop_requested()) {
 *         deadline += 1000000u;                   -- absolute schedule t_k = t_0 + k T: no drift
 *         (void)abs_hal_posix_drain(abs_node_can_rx);  -- the RX "ISR": every frame waiting, in order
 *         abs_node_tick();
 *         (void)abs_hal_posix_sleep_until(deadline);   -- clock_nanosleep(TIMER_ABSTIME); early on a signal
 *     }
 *     abs_hal_piezo_safe_state(); abs_hal_posix_close();
 *
 * The receive "ISR" here is the drain at the start of each tick, in the tick's own thread: a frame that
 * arrives mid-period waits until the next tick, which is when the node would look at it anyway, and the
 * node's receive ring keeps its single producer / single consumer without a second thread (with a
 * receive thread instead, build with ABS_RX_RING_BARRIER() as a full fence: threads on two cores are not
 * an ISR and its task on one, common/c/abs_rx_ring.h).
 *
 * Piezo outputs: a PC has none (the ECU node commands a PIEZO_AMP node, or the plant, over CAN):
 * abs_hal_piezo_write() and abs_hal_piezo_safe_state() only record the last command (abs_hal_posix_piezo()).
 * Bus-off recovery: SocketCAN restarts a controller through netlink (`ip link set can0 type can restart`
 * or `restart-ms`), not through the socket; abs_hal_can_recover() marks the state RECOVERING and relies on
 * the interface's restart-ms (documented in docs/porting.md); vcan has no error states at all.
 */
#ifndef ABS_HAL_POSIX_H
#define ABS_HAL_POSIX_H

#include <stdbool.h>
#include <stdint.h>

#include "abs_hal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Open a CAN_RAW socket on interface ifname (e.g. "vcan0"), non-blocking, error frames enabled (for the
 * controller state). 0 on success, else an errno value (abs_hal_posix_error() names the failing step). */
int abs_hal_posix_open(const char *ifname);
void abs_hal_posix_close(void);
/* Why the last abs_hal_posix_* call failed ("socket(PF_CAN): Address family not supported", ...). */
const char *abs_hal_posix_error(void);

/* Read every frame waiting on the socket and hand each data frame to rx (abs_node_can_rx); error frames
 * update the controller state instead. Returns the number of data frames handed over, or -errno. */
int abs_hal_posix_drain(bool (*rx)(const abs_can_frame_t *frame));
/* Read at most one frame: 1 and *frame filled (timestamp_us = abs_hal_time_us()) for a standard data
 * frame, 0 when nothing is waiting, -errno on a socket error. Error frames update the controller state and
 * extended / remote frames are skipped, both without returning (the next frame is read). */
int abs_hal_posix_read(abs_can_frame_t *frame);
/* Block until a frame is waiting, at most timeout_ms (poll()): 1 readable, 0 timeout or a stop request
 * (SIGINT/SIGTERM), -errno on failure. For lockstep, which has no timer. */
int abs_hal_posix_wait_readable(int timeout_ms);

/* Lockstep: abs_hal_time_us() returns the value set here instead of the monotonic clock (the ECU time is
 * k*T, so a run and the replay of its log are deterministic, as controller/runtime.py's lockstep). */
void abs_hal_posix_use_virtual_clock(bool on);
void abs_hal_posix_set_virtual_time_us(uint32_t t_us);

/* Frames handed to the node (data frames read), frames sent, sends refused (TX_FULL / TX_BUS_OFF). */
typedef struct {
    uint32_t frames_rx;
    uint32_t frames_tx;
    uint32_t tx_refused;
    uint32_t error_frames;
} abs_hal_posix_counters_t;
void abs_hal_posix_counters(abs_hal_posix_counters_t *counters);

/* CLOCK_MONOTONIC in nanoseconds (the schedule's clock; abs_hal_time_us() is its microseconds mod 2^32). */
uint64_t abs_hal_posix_now_ns(void);
/* Sleep until the absolute CLOCK_MONOTONIC time deadline_ns (clock_nanosleep, TIMER_ABSTIME: a late
 * wake-up does not shift the next deadline). Returns 0 once the deadline has passed, EINTR when a stop
 * was requested first (SIGINT/SIGTERM), another errno on failure. */
int abs_hal_posix_sleep_until(uint64_t deadline_ns);

/* SCHED_FIFO at priority prio and mlockall(MCL_CURRENT | MCL_FUTURE). 0 on success, else the errno
 * (EPERM without CAP_SYS_NICE: the caller goes on with the default scheduler and says so). */
int abs_hal_posix_realtime(int prio);

/* SIGINT and SIGTERM set the stop flag (async-signal-safe: a volatile sig_atomic_t store, nothing else)
 * and interrupt a sleep; without SA_RESTART so that clock_nanosleep returns EINTR. 0 or errno. */
int abs_hal_posix_install_signals(void);
bool abs_hal_posix_stop_requested(void);

/* The last command abs_hal_piezo_write() received and whether the safe state was commanded since. */
void abs_hal_posix_piezo(abs_hal_piezo_cmd_t *last, bool *safe_state);
/* Watchdog kicks so far (a POSIX process has no hardware watchdog; a supervisor may read this).
 * abs_hal_reset_cause() is ABS_HAL_RESET_POWER_ON: a process starts cold. */
uint32_t abs_hal_posix_watchdog_kicks(void);

/* Pure conversions, exposed for the tests: the controller state after a SocketCAN error frame
 * (linux/can/error.h classes in can_id, details in data[1], counters in data[6..7]). */
void abs_hal_posix_apply_error_frame(abs_hal_can_status_t *status, uint32_t can_id, const uint8_t data[8]);

#ifdef __cplusplus
}
#endif

#endif /* ABS_HAL_POSIX_H */
