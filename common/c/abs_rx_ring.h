/*
 * abs_rx_ring.h - lock-free single-producer / single-consumer ring of received CAN frames (C99).
 *
 * Producer: the board's CAN receive ISR (one per ring), which copies each accepted frame out of the
 * controller's FIFO and calls abs_rx_ring_push(). Consumer: the node's 1 kHz tick (task or lower-priority
 * ISR), which drains the ring with abs_rx_ring_pop() at the start of its cycle. No lock, no interrupt
 * masking: the ISR never waits for the task and the task never disables the ISR.
 *
 * Indices: head and tail are free-running uint32_t counts of frames pushed / popped (wrapping modulo
 * 2^32). head - tail (unsigned) is the fill level, 0..ABS_RX_RING_CAPACITY; the slot of index i is
 * i % ABS_RX_RING_CAPACITY, consistent across the wrap because the capacity (a power of two) divides
 * 2^32. Every slot is used (no "one slot empty" convention). Only the producer writes head and dropped;
 * only the consumer writes tail.
 *
 * Memory ordering (Cortex-M3/M4/M7, one core; written down because it is the whole correctness argument):
 *   1. A single core observes its own loads and stores in program order, and an exception (the ISR)
 *      entered between two instructions of the task sees everything the task stored before it, and vice
 *      versa on exception return (ARMv7-M ARM, B3.5 / A3.8: there is one observer of Normal memory).
 *      So no DMB is needed between the ISR and the task on the same core.
 *   2. The compiler, however, may reorder or cache ordinary accesses. head and tail are volatile (every
 *      read goes to memory: the consumer sees the producer's new head and vice versa), and a compiler
 *      barrier (ABS_RX_RING_BARRIER) orders the non-volatile slot accesses against them:
 *        push: read tail -> write the slot -> BARRIER -> publish head + 1
 *        pop:  read head -> BARRIER -> read the slot -> BARRIER -> release tail + 1
 *      (volatile accesses are ordered among themselves only; without the barriers the compiler could move
 *      the slot copy after the head store, and the task would read a half-written frame.)
 *   3. Aligned 32-bit loads and stores are single-copy atomic on ARMv7-M, so a reader never sees a torn
 *      index; the read-modify-write of head (tail) is safe because only one context writes it.
 *   Not sufficient for: a producer on another core or a DMA engine writing the slots (a dual-core part,
 *   a DMA-fed FIFO): define ABS_RX_RING_BARRIER as a DMB (e.g. CMSIS __DMB()) before including this file.
 *   The host tests build with the same barrier on x86-64 (TSO: stores are not reordered with stores nor
 *   loads with loads, so the argument above holds there too) and with a full fence elsewhere.
 *
 * Overflow: a push into a full ring drops the new frame (the older ones stay in order) and counts it in
 * dropped; the node reports it (a receive overrun). Frames are never overwritten under the consumer.
 *
 * Timing: push and pop are O(1), a 20-byte copy plus a few loads and stores (measured instruction counts
 * in docs/porting.md). No dynamic memory, no recursion, no globals: the ring is the struct passed in.
 */
#ifndef ABS_RX_RING_H
#define ABS_RX_RING_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Frames the ring holds: a power of two. 32 = the 9 plant frames of one 1 ms period, three and a half
 * times over (a tick that runs late by 2 ms loses nothing). */
#ifndef ABS_RX_RING_CAPACITY
#define ABS_RX_RING_CAPACITY (32u)
#endif

#if (ABS_RX_RING_CAPACITY == 0u) || ((ABS_RX_RING_CAPACITY & (ABS_RX_RING_CAPACITY - 1u)) != 0u)
#error "ABS_RX_RING_CAPACITY must be a power of two"
#endif

/* Compiler barrier (see above); a DMB where another core or a DMA engine is the producer. */
#ifndef ABS_RX_RING_BARRIER
#if defined(__GNUC__)
#define ABS_RX_RING_BARRIER() __asm__ volatile("" ::: "memory")
#else
#error "define ABS_RX_RING_BARRIER() as this compiler's memory barrier"
#endif
#endif

#define ABS_CAN_MAX_DLC (8u)

/* One classic CAN data frame as the node sees it. */
typedef struct {
    uint32_t id;           /* 11-bit standard identifier (extended and remote frames are not queued) */
    uint32_t timestamp_us; /* abs_hal_time_us() when the ISR took it from the controller */
    uint8_t dlc;           /* 0..8 */
    uint8_t data[ABS_CAN_MAX_DLC];
} abs_can_frame_t;

typedef struct {
    abs_can_frame_t slot[ABS_RX_RING_CAPACITY];
    volatile uint32_t head;    /* frames pushed (producer only) */
    volatile uint32_t tail;    /* frames popped (consumer only) */
    volatile uint32_t dropped; /* frames refused because the ring was full (producer only) */
} abs_rx_ring_t;

/* Empty the ring; call before the receive interrupt is enabled (not concurrently with push/pop). */
void abs_rx_ring_init(abs_rx_ring_t *ring);
/* Producer (CAN RX ISR): queue a copy of *frame; false (and dropped + 1) when the ring is full. */
bool abs_rx_ring_push(abs_rx_ring_t *ring, const abs_can_frame_t *frame);
/* Consumer (node tick): take the oldest frame into *out; false when the ring is empty. */
bool abs_rx_ring_pop(abs_rx_ring_t *ring, abs_can_frame_t *out);
/* Frames waiting. Either side may call it: to the consumer it is a lower bound (frames may arrive
 * meanwhile), to the producer an upper bound (frames may be taken meanwhile). */
uint32_t abs_rx_ring_count(const abs_rx_ring_t *ring);

#ifdef __cplusplus
}
#endif

#endif /* ABS_RX_RING_H */
