/*
 * test_hal_posix.c - what of controller/c/posix/abs_hal_posix.c can run without kernel CAN: the
 * SocketCAN error-frame state machine, the open error path, the wrapping microsecond clock, absolute-deadline
 * sleeps, SIGTERM ending a sleep through the stop flag, SCHED_FIFO where permitted, the recorded piezo
 * command, the reset cause (power-on). Prints one "ok <check> ..." line per check and exits 0, or
 * "FAIL <check> ..." and exits 1 (tests/test_hal_posix.py runs it).
 */
#define _GNU_SOURCE 1

#include <errno.h>
#include <linux/can/error.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "abs_hal_posix.h"

static int failures;

static void check(int ok, const char *name, const char *detail)
{
    printf("%s %s %s\n", ok ? "ok" : "FAIL", name, detail);
    failures += ok ? 0 : 1;
}

static void error_frames(void)
{
    abs_hal_can_status_t s;
    uint8_t d[8] = {0};
    memset(&s, 0, sizeof s);
    d[1] = CAN_ERR_CRTL_RX_WARNING;
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_CRTL, d);
    check(s.state == ABS_HAL_CAN_ERROR_WARNING, "error-warning", "");
    d[1] = CAN_ERR_CRTL_TX_PASSIVE;
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_CRTL, d);
    check(s.state == ABS_HAL_CAN_ERROR_PASSIVE, "error-passive", "");
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_BUSOFF, d);
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_BUSOFF, d);
    check(s.state == ABS_HAL_CAN_BUS_OFF && s.bus_off_count == 1u, "bus-off", "counted once per entry");
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_RESTARTED, d);
    check(s.state == ABS_HAL_CAN_ERROR_ACTIVE, "restarted", "");
    d[1] = CAN_ERR_CRTL_RX_OVERFLOW;
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_CRTL, d);
    check(s.rx_overruns == 1u && s.state == ABS_HAL_CAN_ERROR_ACTIVE, "rx-overflow", "");
    d[1] = CAN_ERR_CRTL_ACTIVE;
    s.state = ABS_HAL_CAN_ERROR_PASSIVE;
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_CRTL, d);
    check(s.state == ABS_HAL_CAN_ERROR_ACTIVE, "back-to-active", "");
#ifdef CAN_ERR_CNT
    d[6] = 130u;
    d[7] = 7u;
    abs_hal_posix_apply_error_frame(&s, CAN_ERR_CNT, d);
    check(s.tx_error_count == 130u && s.rx_error_count == 7u, "counters", "");
#endif
}

static void open_error(void)
{
    int rc = abs_hal_posix_open("nocan0");
    check(rc != 0 && strlen(abs_hal_posix_error()) > 0u, "open-error", abs_hal_posix_error());
    check(abs_hal_posix_open("a-name-longer-than-ifnamsiz") == ENAMETOOLONG, "open-long-name", "");
    check(abs_hal_posix_drain(NULL) == -EBADF, "drain-closed", "");
}

static void clock_and_sleep(void)
{
    uint64_t t1 = abs_hal_posix_now_ns();
    uint32_t us = abs_hal_time_us();
    uint64_t t2 = abs_hal_posix_now_ns();
    char buf[96];
    uint64_t deadline, late_max = 0u;
    int k, all_after = 1;
    check(abs_time_elapsed_us(us, (uint32_t)(t1 / 1000u)) <= (uint32_t)((t2 - t1) / 1000u) + 1u, "clock-us",
          "microseconds of CLOCK_MONOTONIC, modulo 2^32");
    deadline = abs_hal_posix_now_ns();
    for (k = 0; k < 20; k++) {
        uint64_t now;
        deadline += 1000000u;
        if (abs_hal_posix_sleep_until(deadline) != 0) {
            all_after = 0;
        }
        now = abs_hal_posix_now_ns();
        if (now < deadline) {
            all_after = 0;
        } else if (now - deadline > late_max) {
            late_max = now - deadline;
        }
    }
    (void)snprintf(buf, sizeof buf, "20 absolute 1 ms deadlines, worst lateness %llu us (not asserted)",
                   (unsigned long long)(late_max / 1000u));
    check(all_after, "sleep-until", buf);
}

static void stop_signal(void)
{
    pid_t parent = getpid(), child;
    int rc;
    check(abs_hal_posix_install_signals() == 0, "signals", "");
    child = fork();
    if (child == 0) {
        (void)usleep(20000);
        (void)kill(parent, SIGTERM);
        _exit(0);
    }
    rc = abs_hal_posix_sleep_until(abs_hal_posix_now_ns() + 30000000000ull); /* 30 s */
    (void)waitpid(child, NULL, 0);
    check(rc == EINTR && abs_hal_posix_stop_requested(), "sigterm-ends-sleep", "stop flag set, sleep returned");
    check(abs_hal_posix_sleep_until(abs_hal_posix_now_ns() + 30000000000ull) == EINTR, "stop-is-sticky", "");
}

static void realtime(void)
{
    int rc = abs_hal_posix_realtime(10);
    check(rc == 0 || rc == EPERM || rc == ENOMEM, "sched-fifo", rc == 0 ? "SCHED_FIFO 10" : abs_hal_posix_error());
}

static void piezo(void)
{
    abs_hal_piezo_cmd_t cmd, got;
    bool safe;
    memset(&cmd, 0, sizeof cmd);
    cmd.voltage_v[2] = 12.5f;
    cmd.mode[2] = ABS_HAL_VALVE_MODULATE;
    abs_hal_piezo_write(&cmd);
    abs_hal_posix_piezo(&got, &safe);
    check(got.voltage_v[2] == 12.5f && got.mode[2] == ABS_HAL_VALVE_MODULATE && !safe, "piezo-write", "");
    abs_hal_piezo_safe_state();
    abs_hal_watchdog_kick();
    abs_hal_posix_piezo(&got, &safe);
    check(safe && abs_hal_posix_watchdog_kicks() == 1u, "safe-state", "");
    /* a process starts cold: never a watchdog reset, so abs-ecu-c records no WATCHDOG_RESET DTC */
    check(abs_hal_reset_cause() == ABS_HAL_RESET_POWER_ON, "reset-cause", "power-on");
}

int main(void)
{
    error_frames();
    open_error();
    clock_and_sleep();
    piezo();
    stop_signal();
    realtime();
    return failures == 0 ? 0 : 1;
}
