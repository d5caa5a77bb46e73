/*
 * test_hal_posix_vcan.c - abs_hal_posix.c on a real SocketCAN vcan0 (run inside tools/vcan_guest): the HAL's
 * socket against a second raw socket. Send: a frame the HAL sends arrives on the peer intact. Receive: the
 * peer's standard data frames reach the HAL's drain callback in bus order with timestamps from
 * abs_hal_time_us(); an extended and a remote frame are not handed over. Prints "ok <check>" lines, exits
 * 0, or "FAIL <check>" and exits 1.
 */
#define _GNU_SOURCE 1

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "abs_hal_posix.h"

static int failures;
static abs_can_frame_t got[8];
static int n_got;

static void check(int ok, const char *name)
{
    printf("%s %s\n", ok ? "ok" : "FAIL", name);
    failures += ok ? 0 : 1;
}

static bool collect(const abs_can_frame_t *f)
{
    if (n_got < 8) {
        got[n_got++] = *f;
    }
    return true;
}

static int peer_socket(void)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    struct timeval tv = {2, 0};
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    memset(&ifr, 0, sizeof ifr);
    strcpy(ifr.ifr_name, "vcan0");
    if (s < 0 || ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        return -1;
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    (void)setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    return bind(s, (struct sockaddr *)&addr, sizeof addr) == 0 ? s : -1;
}

static void peer_send(int s, uint32_t id, uint8_t dlc, uint8_t first)
{
    struct can_frame cf;
    uint8_t k;
    memset(&cf, 0, sizeof cf);
    cf.can_id = id;
    cf.can_dlc = dlc;
    for (k = 0u; k < 8u; k++) {
        cf.data[k] = (uint8_t)(first + k);
    }
    (void)write(s, &cf, sizeof cf);
}

int main(void)
{
    abs_can_frame_t f;
    struct can_frame cf;
    abs_hal_can_status_t st;
    int peer, rc;
    uint8_t k;
    rc = abs_hal_posix_open("vcan0");
    check(rc == 0, "open-vcan0");
    if (rc != 0) {
        printf("  %s\n", abs_hal_posix_error());
        return 1;
    }
    peer = peer_socket();
    check(peer >= 0, "peer-socket");
    if (peer < 0) {
        return 1;
    }
    memset(&f, 0, sizeof f);
    f.id = 0x010u;
    f.dlc = 8u;
    for (k = 0u; k < 8u; k++) {
        f.data[k] = (uint8_t)(0xA0u + k);
    }
    check(abs_hal_can_send(&f) == ABS_HAL_TX_OK, "send");
    check(read(peer, &cf, sizeof cf) == (ssize_t)sizeof cf && cf.can_id == 0x010u && cf.can_dlc == 8u &&
              memcmp(cf.data, f.data, 8u) == 0,
          "peer-receives");
    check(abs_hal_posix_drain(collect) == 0, "own-frame-not-echoed");
    peer_send(peer, 0x020u, 8u, 1u);
    peer_send(peer, 0x12345u | CAN_EFF_FLAG, 8u, 2u);
    peer_send(peer, 0x030u, 6u, 3u);
    peer_send(peer, 0x031u | CAN_RTR_FLAG, 0u, 4u);
    peer_send(peer, 0x040u, 4u, 5u);
    (void)usleep(20000);
    rc = abs_hal_posix_drain(collect);
    check(rc == 3 && n_got == 3, "drain-standard-data-frames");
    check(n_got == 3 && got[0].id == 0x020u && got[1].id == 0x030u && got[2].id == 0x040u && got[1].dlc == 6u &&
              got[2].data[0] == 5u,
          "bus-order-and-payload");
    check(n_got == 3 && abs_time_elapsed_us(got[2].timestamp_us, got[0].timestamp_us) < 1000000u,
          "timestamps");
    abs_hal_can_status(&st);
    check(st.state == ABS_HAL_CAN_ERROR_ACTIVE, "error-active");
    abs_hal_posix_close();
    (void)close(peer);
    return failures == 0 ? 0 : 1;
}
