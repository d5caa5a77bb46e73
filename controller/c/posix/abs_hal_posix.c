/*
 * abs_hal_posix.c - abs_hal.h on Linux (SocketCAN, CLOCK_MONOTONIC, clock_nanosleep, SCHED_FIFO, signals).
 * The contract is in abs_hal_posix.h.
 */
#define _GNU_SOURCE 1 /* SocketCAN headers use BSD/GNU types (sa_family_t, struct ifreq) */

#include "abs_hal_posix.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

static int hal_socket = -1;
static char hal_error[160];
static abs_hal_can_status_t hal_can;
static abs_hal_piezo_cmd_t hal_piezo;
static bool hal_safe_state;
static uint32_t hal_kicks;
static volatile sig_atomic_t hal_stop;
static bool hal_virtual_clock;
static uint32_t hal_virtual_us;
static abs_hal_posix_counters_t hal_counters;

static int fail(const char *what, int err)
{
    (void)snprintf(hal_error, sizeof hal_error, "%s: %s", what, strerror(err));
    return err;
}

const char *abs_hal_posix_error(void)
{
    return hal_error;
}

int abs_hal_posix_open(const char *ifname)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    can_err_mask_t errors = CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED;
    int s, flags;
    if (strlen(ifname) >= sizeof ifr.ifr_name) {
        return fail("interface name", ENAMETOOLONG);
    }
    s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        return fail("socket(PF_CAN, SOCK_RAW, CAN_RAW)", errno);
    }
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname) + 1u);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        int err = errno;
        (void)close(s);
        return fail(ifname, err);
    }
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof errors) < 0) {
        int err = errno;
        (void)close(s);
        return fail("CAN_RAW_ERR_FILTER", err);
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        int err = errno;
        (void)close(s);
        return fail("bind", err);
    }
    flags = fcntl(s, F_GETFL, 0);
    if (flags < 0 || fcntl(s, F_SETFL, flags | O_NONBLOCK) < 0) {
        int err = errno;
        (void)close(s);
        return fail("O_NONBLOCK", err);
    }
    memset(&hal_can, 0, sizeof hal_can);
    memset(&hal_counters, 0, sizeof hal_counters);
    hal_socket = s;
    return 0;
}

void abs_hal_posix_close(void)
{
    if (hal_socket >= 0) {
        (void)close(hal_socket);
        hal_socket = -1;
    }
}

void abs_hal_posix_apply_error_frame(abs_hal_can_status_t *status, uint32_t can_id, const uint8_t data[8])
{
    if ((can_id & CAN_ERR_BUSOFF) != 0u) {
        if (status->state != ABS_HAL_CAN_BUS_OFF) {
            status->bus_off_count++;
        }
        status->state = ABS_HAL_CAN_BUS_OFF;
    } else if ((can_id & CAN_ERR_RESTARTED) != 0u) {
        status->state = ABS_HAL_CAN_ERROR_ACTIVE;
    } else if ((can_id & CAN_ERR_CRTL) != 0u) {
        const uint8_t d = data[1];
        if ((d & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0u) {
            status->state = ABS_HAL_CAN_ERROR_PASSIVE;
        } else if ((d & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0u) {
            status->state = ABS_HAL_CAN_ERROR_WARNING;
        } else if ((d & CAN_ERR_CRTL_ACTIVE) != 0u) {
            status->state = ABS_HAL_CAN_ERROR_ACTIVE;
        }
        if ((d & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) != 0u) {
            status->rx_overruns++;
        }
    }
#ifdef CAN_ERR_CNT
    if ((can_id & CAN_ERR_CNT) != 0u) {
        status->tx_error_count = data[6];
        status->rx_error_count = data[7];
    }
#endif
}

int abs_hal_posix_read(abs_can_frame_t *frame)
{
    if (hal_socket < 0) {
        return -EBADF;
    }
    for (;;) {
        struct can_frame cf;
        ssize_t got = read(hal_socket, &cf, sizeof cf);
        if (got < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                return 0;
            }
            if (errno == EINTR) {
                continue;
            }
            return -errno;
        }
        if ((size_t)got != sizeof cf) {
            continue; /* not a classic CAN frame (CAN FD is not enabled on the socket) */
        }
        if ((cf.can_id & CAN_ERR_FLAG) != 0u) {
            hal_counters.error_frames++;
            abs_hal_posix_apply_error_frame(&hal_can, cf.can_id & CAN_ERR_MASK, cf.data);
        } else if ((cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) == 0u && cf.can_dlc <= 8u) {
            frame->id = cf.can_id & CAN_SFF_MASK;
            frame->timestamp_us = abs_hal_time_us();
            frame->dlc = cf.can_dlc;
            memcpy(frame->data, cf.data, sizeof frame->data);
            hal_counters.frames_rx++;
            return 1;
        }
    }
}

int abs_hal_posix_drain(bool (*rx)(const abs_can_frame_t *frame))
{
    int n = 0;
    for (;;) {
        abs_can_frame_t f;
        int rc = abs_hal_posix_read(&f);
        if (rc <= 0) {
            return rc < 0 ? rc : n;
        }
        (void)rx(&f); /* a full ring counts the drop itself */
        n++;
    }
}

int abs_hal_posix_wait_readable(int timeout_ms)
{
    struct pollfd pfd;
    int rc;
    if (hal_socket < 0) {
        return -EBADF;
    }
    if (hal_stop != 0) {
        return 0;
    }
    pfd.fd = hal_socket;
    pfd.events = POLLIN;
    pfd.revents = 0;
    rc = poll(&pfd, 1u, timeout_ms);
    if (rc < 0) {
        return errno == EINTR ? 0 : -errno;
    }
    return rc > 0 ? 1 : 0;
}

void abs_hal_posix_use_virtual_clock(bool on)
{
    hal_virtual_clock = on;
}

void abs_hal_posix_set_virtual_time_us(uint32_t t_us)
{
    hal_virtual_us = t_us;
}

void abs_hal_posix_counters(abs_hal_posix_counters_t *counters)
{
    *counters = hal_counters;
}

uint32_t abs_hal_time_us(void)
{
    if (hal_virtual_clock) {
        return hal_virtual_us;
    }
    return (uint32_t)(abs_hal_posix_now_ns() / 1000u); /* modulo 2^32, as a board's 32-bit timer */
}

uint64_t abs_hal_posix_now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

int abs_hal_posix_sleep_until(uint64_t deadline_ns)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(deadline_ns / 1000000000u);
    ts.tv_nsec = (long)(deadline_ns % 1000000000u);
    for (;;) {
        int rc;
        if (hal_stop != 0) {
            return EINTR;
        }
        rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        if (rc == 0) {
            return 0;
        }
        if (rc != EINTR) {
            return fail("clock_nanosleep", rc);
        }
        /* a signal: loop, which returns EINTR if it was a stop request and sleeps on otherwise */
    }
}

int abs_hal_posix_realtime(int prio)
{
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = prio;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
        return fail("sched_setscheduler(SCHED_FIFO)", errno);
    }
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
        return fail("mlockall", errno);
    }
    return 0;
}

static void on_stop_signal(int sig)
{
    (void)sig;
    hal_stop = 1;
}

int abs_hal_posix_install_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_stop_signal;
    (void)sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: clock_nanosleep returns EINTR */
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        return fail("sigaction", errno);
    }
    return 0;
}

bool abs_hal_posix_stop_requested(void)
{
    return hal_stop != 0;
}

abs_hal_tx_status_t abs_hal_can_send(const abs_can_frame_t *frame)
{
    struct can_frame cf;
    ssize_t n;
    if (hal_can.state == ABS_HAL_CAN_BUS_OFF || hal_can.state == ABS_HAL_CAN_RECOVERING) {
        hal_counters.tx_refused++;
        return ABS_HAL_TX_BUS_OFF;
    }
    memset(&cf, 0, sizeof cf);
    cf.can_id = frame->id & CAN_SFF_MASK;
    cf.can_dlc = frame->dlc <= 8u ? frame->dlc : 8u;
    memcpy(cf.data, frame->data, sizeof cf.data);
    n = write(hal_socket, &cf, sizeof cf);
    if (n == (ssize_t)sizeof cf) {
        hal_counters.frames_tx++;
        return ABS_HAL_TX_OK;
    }
    hal_counters.tx_refused++;
    if (n < 0 && errno == ENETDOWN) {
        hal_can.state = ABS_HAL_CAN_BUS_OFF; /* the interface went down under us */
        return ABS_HAL_TX_BUS_OFF;
    }
    return ABS_HAL_TX_FULL; /* EAGAIN / ENOBUFS: the queue is full, the node counts it */
}

void abs_hal_can_status(abs_hal_can_status_t *status)
{
    *status = hal_can;
}

void abs_hal_can_recover(void)
{
    if (hal_can.state == ABS_HAL_CAN_BUS_OFF) {
        hal_can.state = ABS_HAL_CAN_RECOVERING; /* the kernel restarts after restart-ms (CAN_ERR_RESTARTED) */
    }
}

void abs_hal_piezo_write(const abs_hal_piezo_cmd_t *cmd)
{
    hal_piezo = *cmd;
    hal_safe_state = false;
}

void abs_hal_piezo_safe_state(void)
{
    hal_safe_state = true;
}

void abs_hal_watchdog_kick(void)
{
    hal_kicks++;
}

abs_hal_reset_cause_t abs_hal_reset_cause(void)
{
    return ABS_HAL_RESET_POWER_ON; /* a process starts cold: no watchdog reset to report */
}

void abs_hal_posix_piezo(abs_hal_piezo_cmd_t *last, bool *safe_state)
{
    *last = hal_piezo;
    *safe_state = hal_safe_state;
}

uint32_t abs_hal_posix_watchdog_kicks(void)
{
    return hal_kicks;
}
