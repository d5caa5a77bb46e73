/*
 * abs_rx_ring.c - SPSC ring of received CAN frames; the ordering rules are in abs_rx_ring.h.
 */
#include "abs_rx_ring.h"

#define ABS_RX_RING_MASK (ABS_RX_RING_CAPACITY - 1u)

/* A structure assignment: GCC copies the 20 bytes inline (a byte loop would be turned into a call of
 * newlib's memmove, which has no stack figure and no place in an ISR). */
static void copy_frame(abs_can_frame_t *dst, const abs_can_frame_t *src)
{
    *dst = *src;
}

void abs_rx_ring_init(abs_rx_ring_t *ring)
{
    ring->head = 0u;
    ring->tail = 0u;
    ring->dropped = 0u;
}

bool abs_rx_ring_push(abs_rx_ring_t *ring, const abs_can_frame_t *frame)
{
    const uint32_t head = ring->head; /* own index: no other writer */
    const uint32_t tail = ring->tail; /* one volatile read of the consumer's index */
    bool pushed = false;
    if ((uint32_t)(head - tail) < ABS_RX_RING_CAPACITY) {
        copy_frame(&ring->slot[head & ABS_RX_RING_MASK], frame);
        ABS_RX_RING_BARRIER(); /* the slot is written before it is published */
        ring->head = head + 1u;
        pushed = true;
    } else {
        ring->dropped = ring->dropped + 1u;
    }
    return pushed;
}

bool abs_rx_ring_pop(abs_rx_ring_t *ring, abs_can_frame_t *out)
{
    const uint32_t tail = ring->tail; /* own index: no other writer */
    const uint32_t head = ring->head; /* one volatile read of the producer's index */
    bool popped = false;
    if (head != tail) {
        ABS_RX_RING_BARRIER(); /* the slot is read after head said it is full */
        copy_frame(out, &ring->slot[tail & ABS_RX_RING_MASK]);
        ABS_RX_RING_BARRIER(); /* ... and before the slot is handed back */
        ring->tail = tail + 1u;
        popped = true;
    }
    return popped;
}

uint32_t abs_rx_ring_count(const abs_rx_ring_t *ring)
{
    const uint32_t tail = ring->tail;
    const uint32_t head = ring->head;
    return head - tail;
}
