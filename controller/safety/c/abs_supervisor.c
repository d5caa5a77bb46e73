/*
 * abs_supervisor.c - the per-period supervisor (see abs_supervisor.h); port of
 * controller/safety/supervisor.py, line by line.
 */
#include "abs_supervisor.h"

int32_t abs_supervisor_init(abs_supervisor_t *sup, const abs_safety_params_t *p, uint32_t n_slots)
{
    int32_t rc = abs_dtc_init(&sup->dtcs, n_slots, p->period_s);
    if (rc == 0) {
        abs_monitors_init(&sup->monitors, p);
        abs_modes_init(&sup->modes);
        sup->internal_error = 0u;
        sup->stall_armed = 0u;
    }
    return rc;
}

void abs_supervisor_set_params(abs_supervisor_t *sup, const abs_safety_params_t *p)
{
    abs_monitors_set_params(&sup->monitors, p);
}

void abs_safety_inputs_init(abs_safety_inputs_t *inp)
{
    inp->now_ns = 0;
    inp->ready = 0u;
    inp->deadline_misses = 0;
    inp->stalls = 0;
    inp->can_state = 0u;
    inp->reset_cause = 0u;
}

/* Communication monitors, then each signal monitor while the message carrying it is usable. */
static void monitor_signals(abs_supervisor_t *sup, int64_t now_ns, const abs_rx_checker_t *checker,
                            const abs_rx_status_t *rx, const abs_core_inputs_t *signals)
{
    abs_monitors_t *mon = &sup->monitors;
    abs_dtc_memory_t *dtcs = &sup->dtcs;
    uint8_t ok_f;
    uint8_t ok_r;
    uint8_t ok_p;
    uint8_t ok_v;
    uint8_t ok_a;
    uint8_t mc_ok;
    abs_monitors_check_communication(mon, dtcs, now_ns, checker);
    ok_f = abs_rx_check_usable(checker, ABS_RX_SLOT_WSS_FRONT, now_ns);
    ok_r = abs_rx_check_usable(checker, ABS_RX_SLOT_WSS_REAR, now_ns);
    ok_p = abs_rx_check_usable(checker, ABS_RX_SLOT_PRESSURE, now_ns);
    ok_v = abs_rx_check_usable(checker, ABS_RX_SLOT_VEH, now_ns);
    ok_a = abs_rx_check_usable(checker, ABS_RX_SLOT_AMP_STATUS, now_ns);
    if (abs_monitors_check_wheel_and_pressure_signals(mon, dtcs, rx, signals, ok_f, ok_r, ok_p) != 0u) {
        abs_monitors_check_wheel_speeds(mon, dtcs, now_ns, signals->wheel_speed_radps);
    }
    /* Python's `ok_v and check_vehicle_signals(...)`: the check runs only when VEH_Sensors is usable */
    mc_ok = 0u;
    if (ok_v != 0u) {
        mc_ok = abs_monitors_check_vehicle_signals(mon, dtcs, rx, signals);
    }
    if ((ok_p != 0u) && (mc_ok != 0u) && (ok_a != 0u)) {
        abs_monitors_check_pressure_model(mon, dtcs, now_ns, signals);
    } else {
        abs_monitors_reset_pressure_model(mon);
    }
    if (ok_a != 0u) {
        abs_monitors_check_amplifier_tracking(mon, dtcs);
    }
    if (abs_rx_check_usable(checker, ABS_RX_SLOT_AMP_FAULT, now_ns) != 0u) {
        abs_monitors_check_amplifier_faults(mon, dtcs, rx);
    }
}

int32_t abs_supervisor_step(abs_supervisor_t *sup, const abs_safety_inputs_t *inp, const abs_rx_checker_t *checker,
                            const abs_rx_status_t *rx, const abs_core_inputs_t *signals,
                            abs_safety_outputs_t *out)
{
    const int64_t now_ns = inp->now_ns;
    int32_t mode;
    abs_dtc_clear_raw(&sup->dtcs);
    monitor_signals(sup, now_ns, checker, rx, signals);
    abs_monitors_check_timing(&sup->monitors, &sup->dtcs, inp->deadline_misses, inp->stalls, sup->stall_armed,
                              sup->internal_error);
    abs_monitors_check_can(&sup->dtcs, inp->can_state);
    abs_monitors_check_reset(&sup->dtcs, inp->reset_cause);
    abs_dtc_debounce(&sup->dtcs, now_ns);
    out->active_dtcs = sup->dtcs.active_dtcs;
    out->last_dtc = sup->dtcs.last_dtc;
    out->last_dtc_status = sup->dtcs.last_dtc_status;
    mode = abs_modes_decide(&sup->modes, inp->ready, &sup->dtcs, out);
    if (mode != ABS_MODE_INIT) {
        sup->stall_armed = 1u;
    }
    return mode;
}
