/*
 * board_utils_shim.c - host shared library over common/c (abs_time.h, abs_rx_ring.c) for
 * tests/test_board_utils.py (ctypes): the inline clock helpers get external definitions here.
 */
#include <stdbool.h>
#include <stdint.h>

#include "abs_rx_ring.h"
#include "abs_time.h"

uint32_t shim_elapsed_us(uint32_t now_us, uint32_t since_us);
uint32_t shim_deadline_us(uint32_t now_us, uint32_t delay_us);
bool shim_reached(uint32_t now_us, uint32_t deadline_us);
uint32_t shim_remaining_us(uint32_t now_us, uint32_t deadline_us);
bool shim_expired(uint32_t now_us, uint32_t since_us, uint32_t timeout_us);
uint32_t shim_ring_size(void);
uint32_t shim_ring_capacity(void);

uint32_t shim_elapsed_us(uint32_t now_us, uint32_t since_us) { return abs_time_elapsed_us(now_us, since_us); }
uint32_t shim_deadline_us(uint32_t now_us, uint32_t delay_us) { return abs_time_deadline_us(now_us, delay_us); }
bool shim_reached(uint32_t now_us, uint32_t deadline_us) { return abs_time_reached(now_us, deadline_us); }
uint32_t shim_remaining_us(uint32_t now_us, uint32_t deadline_us)
{
    return abs_time_remaining_us(now_us, deadline_us);
}
bool shim_expired(uint32_t now_us, uint32_t since_us, uint32_t timeout_us)
{
    return abs_time_expired(now_us, since_us, timeout_us);
}
uint32_t shim_ring_size(void) { return (uint32_t)sizeof(abs_rx_ring_t); }
uint32_t shim_ring_capacity(void) { return ABS_RX_RING_CAPACITY; }
