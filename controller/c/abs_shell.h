/*
 * abs_shell.h - the ECU's I/O shell: CAN frames <-> the core's inputs / outputs (C99).
 *
 * C port of controller/io/shell.py (EcuShell), function for function; the Python class is the readable
 * reference and the ECU-backend tests (tests/test_shell.py, test_safety.py, test_watchdog.py, test_cnode.py)
 * run both forms.
 *
 * Receive side, abs_shell_on_frame(), once per received standard data frame: the frame's receive slot
 * (controller.io.shell.RX_MESSAGES order = ABS_RX_SLOT_*), the DLC and E2E P11 check of the protected
 * messages (dbc/c/abs_e2e.h, one receiver per slot, as the Python codec's MessageCodec.rx), the E2E
 * receive state machine (abs_rx_check_on_status), and only for an accepted frame (OK, OK_SOME_LOST,
 * INITIAL) the decode (dbc/c/abs_codec.h over the generated tables), the physical inputs, the SNA flags /
 * amplifier codes (abs_rx_status_t) and the per-frame monitors (abs_monitors_wheel_sample / amp_sample).
 *
 * Per period, abs_shell_refresh() before the supervisor: the *_valid flags from freshness (DBC cycle-time
 * timeouts), E2E_SM state and SNA.
 *
 * Transmit side: abs_shell_encode_cmd() (ABS_PiezoCmd, every period; the safe command: PASS_THROUGH,
 * voltage slewed to 0 V), abs_shell_encode_status() (ABS_Status), abs_shell_encode_dtc()
 * (ABS_StatusDtc), abs_shell_encode_diag() (ABS_Diag, unprotected): payload into the shell's frame
 * buffers, counter and CRC from abs_codec_pack_protected(), the sender counters kept here.
 *
 * Units: bar on the wire for pressures, Pa in the core (ABS_SHELL_BAR_TO_PA); SI elsewhere. Wheel order
 * FL, FR, RL, RR. Sample time: the node's period (1 ms by default). Times: int64_t ns on the node's clock
 * (as controller/safety/c). Who calls it: the node (abs_node.h) only, from its tick: frames first, then
 * refresh, supervision, core step, encode. State only in the struct passed in; no dynamic memory, no
 * recursion, no clock reads; the only globals are the const codec tables.
 */
#ifndef ABS_SHELL_H
#define ABS_SHELL_H

#include <stdint.h>

#include "abs_codec.h"
#include "abs_core.h"
#include "abs_e2e.h"
#include "abs_modes.h"
#include "abs_monitors.h"
#include "abs_rx.h"

#ifdef __cplusplus
extern "C" {
#endif

#if (ABS_CORE_REAL_IS_FLOAT != 0) != defined(ABS_CODEC_REAL_FLOAT)
#error "build the codec and the core in the same precision (ABS_CODEC_REAL_FLOAT with ABS_CORE_REAL_FLOAT)"
#endif

#define ABS_SHELL_N_RX (9u)          /* receive slots (ABS_RX_SLOT_*) */
#define ABS_SHELL_MAX_SIGNALS (16u)  /* scratch size: the largest message of the DBC has 13 signals */
#define ABS_SHELL_FRAME_BYTES (8u)   /* classic CAN */
#define ABS_SHELL_COUNTER_12BIT_MAX (4095)
#define ABS_SHELL_BAR_TO_PA ((real_t)1.0e5)

/* Transmitted messages, in this order (controller.io.shell.TX_MESSAGES). */
#define ABS_SHELL_TX_CMD (0u)
#define ABS_SHELL_TX_STATUS (1u)
#define ABS_SHELL_TX_DTC (2u)
#define ABS_SHELL_TX_DIAG (3u)
#define ABS_SHELL_N_TX (4u)

typedef struct {
    abs_core_inputs_t inputs;            /* what the core reads (decoded here, flags by refresh) */
    abs_rx_checker_t rx_check;           /* E2E receive state machine, counter bucket, deadline per slot */
    abs_rx_status_t rx;                  /* SNA flags and amplifier codes of the accepted frames */
    abs_e2e_rx_t e2e[ABS_SHELL_N_RX];    /* P11 receiver per slot (the Python codec's MessageCodec.rx) */
    uint8_t tx_counter[ABS_SHELL_N_TX];  /* E2E sender counter per transmitted message (0..14) */
    uint8_t frame[ABS_SHELL_N_TX][ABS_SHELL_FRAME_BYTES]; /* last encoded payload per transmitted message */
    abs_codec_real_t values[ABS_SHELL_MAX_SIGNALS];     /* decode / encode scratch */
    real_t sent_v[4];                    /* last command sent (V, before quantisation), for the slew */
    int8_t sent_mod[4];                  /* its valve mode: 1 MODULATE, 0 PASS_THROUGH */
    uint8_t pedal_pressed;               /* BrkPedalSw of the last accepted VEH_Sensors */
    int32_t sim_road;                    /* SIM_Control SimSurface, -1 until received */
    int32_t sim_sensing;                 /* SimSensingMode (0 ideal, 1 realistic), -1 until received */
    int32_t sim_run_state;               /* SimRunState, -1 until received */
    uint32_t alive_counter;              /* ABS_Status EcuAliveCnt, 0..255 */
    int64_t frames_rejected;             /* frames of a receive slot refused by DLC / E2E / E2E_SM */
    int64_t frames_unknown;              /* identifiers this ECU does not read (and extended ids) */
    int64_t error_frames;                /* CAN error frames and remote frames */
} abs_shell_t;

/* Codec table of transmitted message tx (ABS_SHELL_TX_*), for its identifier and length. */
const abs_codec_message_t *abs_shell_tx_message(uint32_t tx);

/* Codec table of receive slot (ABS_RX_SLOT_*). */
const abs_codec_message_t *abs_shell_rx_message(uint32_t slot);

/* Start-up: timeout_ns[slot] = the slot's reception timeout (controller.safety.rx.timeout_for_cycle_s of
 * its DBC cycle time, in ns). Returns 0. */
int32_t abs_shell_init(abs_shell_t *sh, const int64_t timeout_ns[ABS_SHELL_N_RX]);

/* Receive slot of a standard identifier, -1 for a frame this ECU does not read. */
int32_t abs_shell_slot_of(uint32_t frame_id);

/* One received frame at now_ns (EcuShell.on_frame); mon: the supervisor's per-frame monitors. Returns the
 * slot (-1: not ours, counted in frames_unknown); refused frames are counted in frames_rejected. */
int32_t abs_shell_on_frame(abs_shell_t *sh, abs_monitors_t *mon, uint32_t frame_id, const uint8_t data[],
                           uint32_t dlc, int64_t now_ns);

/* The *_valid flags at now_ns (EcuShell.refresh); 1 when every input the core needs is valid. */
uint8_t abs_shell_refresh(abs_shell_t *sh, int64_t now_ns);

/* ABS_PiezoCmd from out, or with safe the safe command (PASS_THROUGH, voltage driven to 0 V by at most
 * max_step_v per period); whatever out holds, the sent voltage is finite, within +-limit_v and moves at
 * most max_step_v per period. Tells mon what was sent (abs_monitors_command_sent). */
void abs_shell_encode_cmd(abs_shell_t *sh, abs_monitors_t *mon, const abs_core_outputs_t *out, uint8_t safe,
                          real_t max_step_v, real_t limit_v);

/* ABS_Status: mode, ABS active, lamp (lamp < 0: off in ACTIVE, on otherwise), discharge request, the
 * timing counters (saturated at 4095), the alive counter. */
void abs_shell_encode_status(abs_shell_t *sh, int32_t mode, const abs_core_outputs_t *out, uint8_t discharge,
                             int64_t deadline_misses, int64_t overruns, int32_t lamp);

/* ABS_StatusDtc: number of active DTCs, the most recent DTC and its status byte. */
void abs_shell_encode_dtc(abs_shell_t *sh, const abs_safety_outputs_t *safety);

/* ABS_Diag (no E2E): reference speed and slip estimates, SNA unless valid. */
void abs_shell_encode_diag(abs_shell_t *sh, const abs_core_outputs_t *out, uint8_t valid);

#ifdef __cplusplus
}
#endif

#endif /* ABS_SHELL_H */
