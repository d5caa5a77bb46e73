/*
 * abs_node.h - the ECU node: the I/O shell, the safety supervisor and the controller core, one period at
 * a time (C99).
 *
 * C port of controller/node.py (EcuNode, EcuConfig.params_for), function for function; the Python class is
 * the readable reference (ABS_ECU_BACKEND=python) and the host build of this file (controller._cnode,
 * ABS_ECU_BACKEND=c) runs the same tests. abs_node_t is bus-free and clock-free:
 *   abs_node_on_frame()  once per received frame (decode, E2E, receive state machine, per-frame monitors);
 *   abs_node_cycle()     once per period: calibration switch (before the start only), validity refresh,
 *                        supervision (abs_supervisor_step), the decision into the valid flags, the core
 *                        step (every mode after INIT), the transmit schedule: ABS_PiezoCmd every period,
 *                        ABS_Status + ABS_StatusDtc every div_status periods from k = 0 (and every
 *                        period while stopping), ABS_Status alone also in a period whose discharge
 *                        request differs from the previous period's (DBC CyclicAndSpontan; the cycle
 *                        keeps its phase), ABS_Diag every div_diag periods from k = div_status / 2
 *                        (the DBC's GenMsgStartDelayTime; never while stopping), so no period queues
 *                        more than 3 frames (a bxCAN board's 3 transmit mailboxes) when div_diag is a
 *                        multiple of div_status >= 2; countdowns (uint32_t), no division; in INIT, PASSIVE, FAILSAFE, while stopping and
 *                        while the CAN controller is bus-off the safe command (PASS_THROUGH, voltage slewed
 *                        to 0 V, discharge request);
 *   node->tx[0 .. n_tx-1] the messages to send this period (ABS_SHELL_TX_*), payload in shell.frame[tx].
 * The board's entry points (abs_hal.h: abs_node_init / abs_node_can_rx / abs_node_tick) are in
 * abs_node_board.c, around one static abs_node_t.
 *
 * Calibration: a const table of abs_node_calibration_t per road (Road: DRY_ASPHALT 0, WET_ASPHALT 1,
 * WET_JENNITE 2) and sensing (ideal / realistic), filled from ControllerParams (the one source of truth:
 * the host extension from controller.node.EcuConfig.params_for, the board from generated headers).
 * EcuConfig.params_for's choice is abs_node_select(): a fixed road / sensing, else SIM_Control's; "paper"
 * target mode refuses a CUSTOM road (ABS_NODE_ERR_CALIBRATION_REFUSED, the Python CalibrationRefusedError).
 *
 * CAN controller state (abs_node_can_status(), once per period before the cycle; the Python reference's
 * EcuNode.can_status()): error passive lights the warning lamp (the mode is unchanged: the node still
 * sends and receives), bus-off takes the safe state at once (the outputs are the node's, not the bus's)
 * and reports PASSIVE; the node asks for recovery (ABS_NODE_CAN_RECOVER) ABS_NODE_BUS_OFF_WAIT_NS after
 * each bus-off, so a babbling node does not rejoin at full rate. The state goes to the supervisor too
 * (abs_safety_inputs_t.can_state): DTC U0001-8F while error passive or worse (a warning), U0001-88 while
 * bus-off or recovering (PASSIVE); the COM timeouts of every supervised message follow (nothing is received
 * while off).
 *
 * Times: int64_t ns on the node's clock (the board converts its wrap-safe uint32_t us clock,
 * abs_node_board.c). Units SI. Wheel order FL, FR, RL, RR. Sample time: config->period_s (1 ms default).
 * Who calls it: the board's 1 kHz tick (abs_node_board.c) or the host extension. State only in the
 * structs passed in; no dynamic memory, no recursion, no clock reads.
 */
#ifndef ABS_NODE_H
#define ABS_NODE_H

#include <stdint.h>

#include "abs_core.h"
#include "abs_modes.h"
#include "abs_monitors.h"
#include "abs_shell.h"
#include "abs_supervisor.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_NODE_N_ROADS (3u)    /* calibrated roads: Road.DRY_ASPHALT .. Road.WET_JENNITE */
#define ABS_NODE_ROAD_CUSTOM (3) /* Road.CUSTOM: SIM_Control's surface file / segments / split-mu */
#define ABS_NODE_SENSING_IDEAL (0)
#define ABS_NODE_SENSING_REALISTIC (1)

/* abs_node_cycle() results below 0 */
#define ABS_NODE_ERR_CALIBRATION_REFUSED (-1) /* paper target mode and a CUSTOM road: CalibrationRefusedError */

/* CAN controller states the node tells apart (abs_hal_can_state_t values) */
#define ABS_NODE_CAN_ACTIVE (0)
#define ABS_NODE_CAN_WARNING (1)
#define ABS_NODE_CAN_PASSIVE (2)
#define ABS_NODE_CAN_BUS_OFF (3)
#define ABS_NODE_CAN_RECOVERING (4)
/* abs_node_can_status() result bits */
#define ABS_NODE_CAN_RECOVER (1u) /* call abs_hal_can_recover() now */
/* Time the node stays off the bus after a bus-off before it asks for recovery. */
#define ABS_NODE_BUS_OFF_WAIT_NS ((int64_t)100000000) /* 100 ms */

/* One calibration: what the core step and the monitors read. */
typedef struct {
    abs_core_params_t core;
    abs_safety_params_t safety;
} abs_node_calibration_t;

/* Start-up configuration (controller.node.EcuConfig); const, read by the node for its whole life. */
typedef struct {
    /* [road][ideal]: ideal = 1 for ideal sensing (SIM_Control SimSensingMode 0); every entry non-NULL */
    const abs_node_calibration_t *calibration[ABS_NODE_N_ROADS][2];
    int32_t road;          /* fixed road (0..2), or -1: SIM_Control's (dry asphalt until it arrives) */
    int32_t sensing;       /* fixed sensing (0 ideal, 1 realistic), or -1: SIM_Control's (realistic until then) */
    uint8_t paper_target;  /* 1: target_mode "paper" (refuses a CUSTOM road), 0: "adaptive" */
    uint8_t reset_cause;   /* why the node started (abs_hal_reset_cause_t, EcuConfig.reset_cause): 1 watchdog ->
                              DTC WATCHDOG_RESET (C1101-47, FAILSAFE, latched) from the first cycle */
    real_t max_step_v;     /* slew limit of the sent command per period (slew_rate_vps * period_s) */
    real_t limit_v;        /* |command| limit of the sent command (max(-voltage_min_v, voltage_max_v)) */
    uint32_t div_status;   /* periods between ABS_Status / ABS_StatusDtc (DBC cycle time / period, >= 1) */
    uint32_t div_diag;     /* periods between ABS_Diag */
    int64_t rx_timeout_ns[ABS_SHELL_N_RX]; /* reception timeout per slot (timeout_for_cycle_s, ns) */
} abs_node_config_t;

typedef struct {
    const abs_node_config_t *config;
    const abs_node_calibration_t *cal; /* the calibration in use */
    abs_shell_t shell;
    abs_supervisor_t safety;
    abs_safety_inputs_t safety_in;
    abs_safety_outputs_t safety_out;
    abs_core_state_t state;
    abs_core_outputs_t out;
    int32_t key_road;      /* SIM_Control (road, sensing) the calibration was chosen for (-1: none yet) */
    int32_t key_sensing;
    int32_t mode;          /* the mode reported in ABS_Status (PASSIVE while stopping / bus-off) */
    int32_t can_state;     /* ABS_NODE_CAN_* of the last abs_node_can_status() */
    int64_t bus_off_since_ns; /* when the current bus-off began (-1: not bus-off) */
    int64_t k;             /* cycles done (statistics; the schedule runs on the countdowns below) */
    uint32_t status_wait;  /* periods until ABS_Status / ABS_StatusDtc are due (0: this period) */
    uint32_t diag_wait;    /* periods until ABS_Diag is due (starts at div_status / 2: its phase) */
    int64_t deadline_misses; /* the runtime's / board's counts (supervisor inputs, ABS_Status) */
    int64_t overruns;
    int64_t stalls;
    int64_t bus_off_count; /* bus-off entries seen */
    uint32_t n_tx;         /* messages to send this period: tx[0 .. n_tx-1] */
    uint32_t tx[ABS_SHELL_N_TX];
    uint8_t started;       /* latched when the supervisor left INIT (clean start) */
    uint8_t safe;          /* this period's command was the safe one */
    uint8_t discharge;     /* this period's discharge request (a change sends ABS_Status at once) */
} abs_node_t;

/* Start-up (EcuNode.__init__): the calibration of no SIM_Control. Returns 0, or -1 for a config with a
 * NULL calibration, a divider of 0, a fixed road / sensing out of range or a reset cause above 2. */
int32_t abs_node_setup(abs_node_t *node, const abs_node_config_t *config);

/* EcuConfig.params_for: the calibration for SIM_Control's road / sensing (-1 = not received), or NULL
 * when refused (paper target mode, CUSTOM road). */
const abs_node_calibration_t *abs_node_select(const abs_node_config_t *config, int32_t road, int32_t sensing);

/* One received standard data frame (EcuNode.on_frame); returns its slot, -1 when not ours. */
int32_t abs_node_on_frame(abs_node_t *node, uint32_t frame_id, const uint8_t data[], uint32_t dlc,
                          int64_t now_ns);

/* A CAN error frame or remote frame was received: ignored, counted. */
void abs_node_on_error_frame(abs_node_t *node);

/* A frame this ECU does not read (e.g. an extended identifier): ignored, counted. */
void abs_node_on_unknown(abs_node_t *node);

/* The CAN controller's state at now_ns (ABS_NODE_CAN_*), once per period before abs_node_cycle();
 * returns ABS_NODE_CAN_RECOVER when the board should start bus-off recovery now. */
uint32_t abs_node_can_status(abs_node_t *node, int32_t state, int64_t now_ns);

/* One control period at now_ns (EcuNode.cycle); stopping: the node is shutting down (safe command,
 * discharge, PASSIVE, lamp on, status every period). Returns n_tx (>= 1), or
 * ABS_NODE_ERR_CALIBRATION_REFUSED (nothing encoded, the previous calibration kept). */
int32_t abs_node_cycle(abs_node_t *node, int64_t now_ns, uint8_t stopping);

/* ABS_Status outside the cycle (EcuNode.heartbeat, lockstep start-up); returns ABS_SHELL_TX_STATUS. */
uint32_t abs_node_heartbeat(abs_node_t *node);

/* Encode the safe command alone (the runtime's fallback after a failed cycle): tx[0] = ABS_PiezoCmd. */
void abs_node_encode_safe(abs_node_t *node);

#ifdef __cplusplus
}
#endif

#endif /* ABS_NODE_H */
