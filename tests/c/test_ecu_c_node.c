/*
 * test_ecu_c_node.c - abs-ecu-c's node without a bus, for tests/test_ecu_c.py: the executable's
 * calibration choice (controller/c/posix/abs_ecu_node.c, abs-ecu's table) on the board node
 * (controller/c/abs_node_board.c, linked as abs-ecu-c links it), driven the way abs_ecu_main.c's lockstep
 * loop drives it, over a fake HAL whose clock is the lockstep's virtual one (k * 1 ms).
 *
 *   test_ecu_c_node ROAD SENSING PAPER [RESET]   ROAD -1 (auto) / 0..2, SENSING -1 / 0 ideal / 1 realistic,
 *                                                PAPER 0 / 1; RESET: what abs_hal_reset_cause() returns (0
 *                                                power-on, the POSIX board's, the default; 1 watchdog; 2 other)
 *
 * stdin, one command per line:
 *   F ID DLC HEX   a received frame (hexadecimal id, payload as hex digits): into abs_node_can_rx stamped
 *                  with the ECU time; PIEZO_BrakePressure (the set's last frame) then runs the tick and
 *                  the ECU time advances by one period, as abs_ecu_main.c's run_lockstep
 *   S              one stopping tick (abs_node_board_stop_tick), the time advances by one period
 *   H              the heartbeat (abs_node_board_heartbeat)
 * stdout: "X ID HEX" for every frame the node sent (abs_hal_can_send), then after each tick
 *   "T K REFUSED KICKS ZERO" (ticks run, abs_node_board_refused(), watchdog kicks, ZERO: the stopping tick
 *   sent 0 V on every wheel, else 0).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "abs_ecu_node.h"
#include "abs_hal.h"
#include "abs_node_board.h"

static uint32_t now_us;
static long kicks;
static abs_hal_reset_cause_t reset_cause = ABS_HAL_RESET_POWER_ON;

uint32_t abs_hal_time_us(void)
{
    return now_us;
}

abs_hal_tx_status_t abs_hal_can_send(const abs_can_frame_t *frame)
{
    printf("X %03X ", (unsigned)frame->id);
    for (uint8_t i = 0u; i < frame->dlc; i++) {
        printf("%02X", frame->data[i]);
    }
    printf("\n");
    return ABS_HAL_TX_OK;
}

void abs_hal_can_status(abs_hal_can_status_t *status)
{
    memset(status, 0, sizeof *status);
    status->state = ABS_HAL_CAN_ERROR_ACTIVE;
}

void abs_hal_can_recover(void)
{
}

void abs_hal_piezo_write(const abs_hal_piezo_cmd_t *cmd)
{
    (void)cmd;
}

void abs_hal_piezo_safe_state(void)
{
}

void abs_hal_watchdog_kick(void)
{
    kicks++;
}

abs_hal_reset_cause_t abs_hal_reset_cause(void)
{
    return reset_cause;
}

int main(int argc, char **argv)
{
    char line[128];
    long k = 0;
    uint32_t trigger;
    if (argc < 4) {
        fprintf(stderr, "usage: test_ecu_c_node ROAD SENSING PAPER [RESET]\n");
        return 2;
    }
    if (argc > 4) {
        reset_cause = (abs_hal_reset_cause_t)atoi(argv[4]);
    }
    if (abs_ecu_node_init(atoi(argv[1]), atoi(argv[2]), (uint8_t)atoi(argv[3])) != 0) {
        printf("E init\n");
        return 0;
    }
    trigger = abs_ecu_node_set_trigger_id();
    while (fgets(line, sizeof line, stdin) != NULL) {
        if (line[0] == 'F') {
            abs_can_frame_t f;
            unsigned id = 0u, dlc = 0u;
            char hex[17] = {0};
            memset(&f, 0, sizeof f);
            if (sscanf(line + 1, "%x %u %16s", &id, &dlc, hex) < 2 || dlc > 8u) {
                fprintf(stderr, "bad line: %s", line);
                return 2;
            }
            f.id = id;
            f.dlc = (uint8_t)dlc;
            f.timestamp_us = now_us;
            for (unsigned i = 0u; i < dlc; i++) {
                unsigned byte = 0u;
                (void)sscanf(hex + 2u * i, "%2x", &byte);
                f.data[i] = (uint8_t)byte;
            }
            (void)abs_node_can_rx(&f);
            if (f.id == trigger) {
                abs_node_tick();
                k++;
                now_us += ABS_HAL_TICK_PERIOD_US;
                printf("T %ld %u %ld 0\n", k, (unsigned)abs_node_board_refused(), kicks);
            }
        } else if (line[0] == 'S') {
            int zero = abs_node_board_stop_tick() ? 1 : 0;
            k++;
            now_us += ABS_HAL_TICK_PERIOD_US;
            printf("T %ld %u %ld %d\n", k, (unsigned)abs_node_board_refused(), kicks, zero);
        } else if (line[0] == 'H') {
            abs_node_board_heartbeat();
        } else {
            /* blank or comment */
        }
    }
    return 0;
}
