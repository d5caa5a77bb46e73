/*
 * abs_node.c - the ECU node, C port of controller/node.py (see abs_node.h).
 */
#include "abs_node.h"

#include <stddef.h>

static void node_start(abs_node_t *node, const abs_node_config_t *config);

const abs_node_calibration_t *abs_node_select(const abs_node_config_t *config, int32_t road, int32_t sensing)
{
    const abs_node_calibration_t *cal = NULL; /* NULL: refused */
    int32_t r;
    if (config->road >= 0) {
        r = config->road;
    } else if ((road == ABS_NODE_ROAD_CUSTOM) && (config->paper_target != 0u)) {
        r = -1; /* no target slip for a custom surface: refused, not braked with another road's */
    } else {
        r = ((road >= 0) && (road < (int32_t)ABS_NODE_N_ROADS)) ? road : 0;
    }
    if (r >= 0) {
        uint8_t ideal;
        if (config->sensing >= 0) {
            ideal = (config->sensing == ABS_NODE_SENSING_IDEAL) ? 1u : 0u;
        } else {
            ideal = (sensing == ABS_NODE_SENSING_IDEAL) ? 1u : 0u;
        }
        cal = config->calibration[r][ideal];
    }
    return cal;
}

int32_t abs_node_setup(abs_node_t *node, const abs_node_config_t *config)
{
    uint32_t r;
    int32_t rc = 0;
    if ((config->div_status == 0u) || (config->div_diag == 0u) || (config->road >= (int32_t)ABS_NODE_N_ROADS) ||
        (config->sensing > ABS_NODE_SENSING_REALISTIC) || (config->reset_cause > 2u)) {
        rc = -1;
    }
    for (r = 0u; (rc == 0) && (r < ABS_NODE_N_ROADS); r++) {
        if ((config->calibration[r][0] == NULL) || (config->calibration[r][1] == NULL)) {
            rc = -1;
        }
    }
    if (rc == 0) {
        node_start(node, config);
    }
    return rc;
}

/* abs_node_setup of a checked configuration: every field of the node from its start-up value. */
static void node_start(abs_node_t *node, const abs_node_config_t *config)
{
    uint32_t i;
    node->config = config;
    node->cal = abs_node_select(config, -1, -1); /* never refused: no road is CUSTOM */
    (void)abs_shell_init(&node->shell, config->rx_timeout_ns);
    (void)abs_supervisor_init(&node->safety, &node->cal->safety, ABS_SHELL_N_RX);
    abs_safety_inputs_init(&node->safety_in);
    node->safety_in.reset_cause = config->reset_cause; /* fixed for the node's life: the supervisor's input */
    abs_safety_outputs_init(&node->safety_out);
    abs_core_init(&node->state);
    for (i = 0u; i < ABS_CORE_N_WHEELS; i++) {
        node->out.voltage_v[i] = (real_t)0.0;
        node->out.slip[i] = (real_t)0.0;
        node->out.slip_rate_per_s[i] = (real_t)0.0;
        node->out.sliding_surface[i] = (real_t)0.0;
        node->out.mu_estimate[i] = (real_t)0.0;
        node->out.peak_slip_estimate[i] = (real_t)0.0;
        node->out.target_slip[i] = (real_t)0.0;
        node->out.modulate[i] = 0u;
        node->out.abs_active[i] = 0u;
    }
    node->out.speed_estimate_mps = (real_t)0.0;
    node->key_road = -1;
    node->key_sensing = -1;
    node->mode = ABS_MODE_INIT;
    node->can_state = ABS_NODE_CAN_ACTIVE;
    node->bus_off_since_ns = -1;
    node->k = 0;
    node->status_wait = 0u;
    node->diag_wait = config->div_status / 2u; /* ABS_Diag half a status cycle after the pair */
    node->deadline_misses = 0;
    node->overruns = 0;
    node->stalls = 0;
    node->bus_off_count = 0;
    node->n_tx = 0u;
    for (i = 0u; i < ABS_SHELL_N_TX; i++) {
        node->tx[i] = ABS_SHELL_TX_CMD;
    }
    node->started = 0u;
    node->safe = 1u;
    node->discharge = 1u;
}

int32_t abs_node_on_frame(abs_node_t *node, uint32_t frame_id, const uint8_t data[], uint32_t dlc,
                          int64_t now_ns)
{
    return abs_shell_on_frame(&node->shell, &node->safety.monitors, frame_id, data, dlc, now_ns);
}

void abs_node_on_error_frame(abs_node_t *node)
{
    node->shell.error_frames++;
}

void abs_node_on_unknown(abs_node_t *node)
{
    node->shell.frames_unknown++;
}

uint32_t abs_node_can_status(abs_node_t *node, int32_t state, int64_t now_ns)
{
    uint32_t action = 0u;
    if (state == ABS_NODE_CAN_BUS_OFF) {
        if (node->bus_off_since_ns < 0) {
            node->bus_off_since_ns = now_ns;
            node->bus_off_count++;
        } else if ((now_ns - node->bus_off_since_ns) >= ABS_NODE_BUS_OFF_WAIT_NS) {
            action = ABS_NODE_CAN_RECOVER;
            node->bus_off_since_ns = now_ns; /* the next request one wait later, if still off */
        } else {
            /* waiting off the bus */
        }
    } else if (state != ABS_NODE_CAN_RECOVERING) {
        node->bus_off_since_ns = -1;
    } else {
        /* recovering: the controller waits for 128 x 11 recessive bits; still off the bus */
    }
    node->can_state = state;
    return action;
}

/* EcuNode._maybe_reconfigure: only before the start (a switch mid-stop would be a discontinuity). */
static int32_t maybe_reconfigure(abs_node_t *node)
{
    const abs_shell_t *sh = &node->shell;
    int32_t rc = 0;
    if (node->started == 0u) {
        const abs_node_calibration_t *cal;
        node->key_road = sh->sim_road;
        node->key_sensing = sh->sim_sensing;
        cal = abs_node_select(node->config, sh->sim_road, sh->sim_sensing);
        if (cal == NULL) {
            rc = ABS_NODE_ERR_CALIBRATION_REFUSED;
        } else {
            node->cal = cal;
            abs_supervisor_set_params(&node->safety, &cal->safety);
        }
    }
    return rc;
}

/* abs_node_cycle once the calibration is settled: supervision, core step, encode; returns n_tx. */
static int32_t node_cycle(abs_node_t *node, int64_t now_ns, uint8_t stopping)
{
    abs_shell_t *sh = &node->shell;
    abs_safety_inputs_t *si = &node->safety_in;
    abs_safety_outputs_t *so = &node->safety_out;
    const abs_node_config_t *cfg = node->config;
    const uint8_t bus_off = ((node->can_state == ABS_NODE_CAN_BUS_OFF) ||
                             (node->can_state == ABS_NODE_CAN_RECOVERING)) ? 1u : 0u;
    int32_t mode;
    uint8_t safe;
    uint32_t n;
    uint8_t status_due;
    uint8_t diag_due;
    uint8_t discharge;
    uint8_t changed;
    si->now_ns = now_ns;
    si->ready = abs_shell_refresh(sh, now_ns);
    si->deadline_misses = node->deadline_misses;
    si->stalls = node->stalls;
    si->can_state = (uint8_t)node->can_state;
    mode = abs_supervisor_step(&node->safety, si, &sh->rx_check, &sh->rx, &sh->inputs, so);
    if ((mode != ABS_MODE_INIT) && (node->started == 0u)) {
        node->started = 1u;
    }
    abs_modes_apply_decision(so, &sh->inputs);
    safe = ((stopping != 0u) || (bus_off != 0u) || (mode == ABS_MODE_INIT) || (mode == ABS_MODE_PASSIVE) ||
            (mode == ABS_MODE_FAILSAFE)) ? 1u : 0u;
    if (node->started != 0u) {
        abs_core_step(&node->cal->core, &node->state, &sh->inputs, &node->out);
    }
    node->mode = (((stopping != 0u) || (bus_off != 0u)) && (mode != ABS_MODE_FAILSAFE)) ? ABS_MODE_PASSIVE : mode;
    discharge = ((stopping != 0u) || (bus_off != 0u) || (so->discharge != 0)) ? 1u : 0u;
    changed = (discharge != node->discharge) ? 1u : 0u; /* node->discharge: the previous period's */
    node->discharge = discharge;
    node->safe = safe;
    n = 0u;
    abs_shell_encode_cmd(sh, &node->safety.monitors, &node->out, safe, cfg->max_step_v, cfg->limit_v);
    node->tx[n] = ABS_SHELL_TX_CMD;
    n++;
    /* countdowns, not k % div: no 64-bit division (libgcc's __aeabi_ldivmod on the M4) per period */
    status_due = (node->status_wait == 0u) ? 1u : 0u;
    node->status_wait = (status_due != 0u) ? (cfg->div_status - 1u) : (node->status_wait - 1u);
    diag_due = (node->diag_wait == 0u) ? 1u : 0u;
    node->diag_wait = (diag_due != 0u) ? (cfg->div_diag - 1u) : (node->diag_wait - 1u);
    /* a changed discharge request sends ABS_Status in this period too (DBC CyclicAndSpontaneous), alone:
     * with ABS_Diag due that is 3 frames, the board's 3 mailboxes */
    if ((stopping != 0u) || (status_due != 0u) || (changed != 0u)) {
        const int32_t lamp = ((stopping != 0u) || (node->can_state >= ABS_NODE_CAN_PASSIVE)) ? ABS_LAMP_ON : so->lamp;
        abs_shell_encode_status(sh, node->mode, &node->out, node->discharge, node->deadline_misses,
                                node->overruns, lamp);
        node->tx[n] = ABS_SHELL_TX_STATUS;
        n++;
        if ((stopping != 0u) || (status_due != 0u)) {
            abs_shell_encode_dtc(sh, so);
            node->tx[n] = ABS_SHELL_TX_DTC;
            n++;
        }
    }
    if ((diag_due != 0u) && (stopping == 0u)) { /* stopping: the pair every period, no room for diag */
        abs_shell_encode_diag(sh, &node->out, (safe == 0u) ? 1u : 0u);
        node->tx[n] = ABS_SHELL_TX_DIAG;
        n++;
    }
    node->k++;
    node->n_tx = n;
    return (int32_t)n;
}

int32_t abs_node_cycle(abs_node_t *node, int64_t now_ns, uint8_t stopping)
{
    int32_t rc = 0;
    if ((node->shell.sim_road != node->key_road) || (node->shell.sim_sensing != node->key_sensing)) {
        rc = maybe_reconfigure(node);
    }
    if (rc >= 0) {
        rc = node_cycle(node, now_ns, stopping);
    }
    return rc;
}

uint32_t abs_node_heartbeat(abs_node_t *node)
{
    abs_shell_encode_status(&node->shell, node->mode, &node->out, 1u, node->deadline_misses, node->overruns, -1);
    return ABS_SHELL_TX_STATUS;
}

void abs_node_encode_safe(abs_node_t *node)
{
    abs_shell_encode_cmd(&node->shell, &node->safety.monitors, &node->out, 1u, node->config->max_step_v,
                         node->config->limit_v);
    node->tx[0] = ABS_SHELL_TX_CMD;
    node->n_tx = 1u;
    node->safe = 1u;
    node->discharge = 1u;
}
