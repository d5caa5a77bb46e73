/*
 * test_rx_ring_spsc.c - two threads through common/c/abs_rx_ring.c: a producer pushing numbered frames
 * as fast as it can (the CAN RX ISR's role) and a consumer popping them (the tick's role). Every frame
 * must arrive exactly once, in order, intact, or be counted as dropped; the run prints
 * "pushed popped dropped" and exits 0, or names the first broken frame and exits 1.
 *
 * On x86-64 the ring's default barrier (a compiler barrier) is what is tested: TSO keeps stores in order
 * and loads in order, the property a single Cortex-M core gives an ISR and its task. Elsewhere the build
 * defines ABS_RX_RING_BARRIER as a full fence (tests/test_board_utils.py).
 */
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "abs_rx_ring.h"

static abs_rx_ring_t ring;
static uint32_t n_frames;
static volatile uint32_t producer_done;
static uint32_t pushed_ok;

static void fill(abs_can_frame_t *f, uint32_t seq)
{
    uint32_t k;
    f->id = seq & 0x7FFu;
    f->timestamp_us = seq;
    f->dlc = (uint8_t)(seq % 9u);
    for (k = 0u; k < ABS_CAN_MAX_DLC; k++) {
        f->data[k] = (uint8_t)((seq >> (k % 4u * 8u)) ^ (k * 37u));
    }
}

static void *producer(void *arg)
{
    uint32_t seq;
    abs_can_frame_t f;
    (void)arg;
    for (seq = 0u; seq < n_frames; seq++) {
        fill(&f, seq);
        if (abs_rx_ring_push(&ring, &f)) {
            pushed_ok++;
        }
    }
    __atomic_store_n(&producer_done, 1u, __ATOMIC_SEQ_CST);
    return NULL;
}

int main(int argc, char **argv)
{
    pthread_t th;
    abs_can_frame_t got, want;
    uint32_t popped = 0u, last = 0u, k;
    int have_last = 0;
    n_frames = argc > 1 ? (uint32_t)strtoul(argv[1], NULL, 10) : 2000000u;
    abs_rx_ring_init(&ring);
    if (pthread_create(&th, NULL, producer, NULL) != 0) {
        return 2;
    }
    for (;;) {
        if (abs_rx_ring_pop(&ring, &got)) {
            uint32_t seq = got.timestamp_us;
            fill(&want, seq);
            if (have_last && seq <= last) {
                printf("out of order: %u after %u\n", seq, last);
                return 1;
            }
            if (got.id != want.id || got.dlc != want.dlc) {
                printf("frame %u: torn header\n", seq);
                return 1;
            }
            for (k = 0u; k < ABS_CAN_MAX_DLC; k++) {
                if (got.data[k] != want.data[k]) {
                    printf("frame %u: torn payload byte %u\n", seq, k);
                    return 1;
                }
            }
            last = seq;
            have_last = 1;
            popped++;
            if ((popped & 4095u) == 0u) { /* a slow tick now and then: the ring fills, drops are counted */
                for (volatile uint32_t spin = 0u; spin < 200000u; spin++) {
                }
            }
        } else if (__atomic_load_n(&producer_done, __ATOMIC_SEQ_CST) && abs_rx_ring_count(&ring) == 0u) {
            break;
        }
    }
    pthread_join(th, NULL);
    printf("%u %u %u\n", pushed_ok, popped, ring.dropped);
    return (pushed_ok == popped && pushed_ok + ring.dropped == n_frames) ? 0 : 1;
}
