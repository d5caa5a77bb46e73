"""Plausibility monitors: signal range / SNA, wheel-speed jumps, dropout and spread, the pressure model,
stack-voltage tracking, amplifier fault codes and the ECU's own timing.

Two kinds of entry points, as on a board:

* per accepted frame, called by the I/O shell: :meth:`Monitors.wheel_sample` (jump check against the
  previous sample), :meth:`Monitors.amp_sample` (measured stack voltage against the recent commands), and
  per sent command :meth:`Monitors.command_sent` (the history both compare with);
* per period, called by :class:`controller.safety.supervisor.Supervisor`: the ``check_*`` steps, which write
  one raw result per DTC entry into :attr:`controller.safety.dtc.DtcMemory.raw` (1 failing, -1 passing;
  untouched = not tested this period).

GM wheel-speed diagnostics name the conditions ("erratic", "dropout"); the thresholds are SI below.
Pure logic: no I/O, no clock reads (times in ns are arguments), fixed-size ``array`` state.
"""

from __future__ import annotations

from array import array
from typing import Final

from controller.core.params import ControllerParams
from controller.core.types import Inputs
from controller.safety.dtc import DtcMemory, FaultKind
from controller.safety.rx import COM_SLOTS, MAX_WRONG_COUNTERS, SM_INVALID, SM_NODATA, RxChecker, RxStatus
from dbc.codes import AmpFault

# Wheel-speed jump: a wheel cannot change speed faster than (full-scale brake torque + peak tyre
# torque) / inertia; beyond that *plus* a sensor margin the sample is an "erratic" occurrence.
# GM "erratic": >= 20 km/h within 10 ms (556 m/s^2, /r = wheel rad/s^2), three times with at most 0.2 s
# between them.  A single jump beyond the physical bound is erratic at once.
WSS_JUMP_MARGIN_RADPS: Final = 3.0  # tone-ring quantisation / jitter allowance per sample
WSS_ERRATIC_MPS2: Final = (20.0 / 3.6) / 0.010
WSS_ERRATIC_COUNT: Final = 3
WSS_ERRATIC_WINDOW_S: Final = 0.2
WSS_GAP_S: Final = 0.05  # after a gap this long the previous sample is no reference for a jump
# A tone-ring reading is the mean speed over the last tooth interval, held (or decaying as pitch / time since
# the edge) while no edge comes: once that interval is longer than two sample spacings, a reading can carry
# information a tooth interval old, and the wheel may have changed speed over all of it (a wheel spinning up
# after a lock at 2 rad/s: a tooth interval of 65 ms, then an edge reports 10 rad/s 2 ms later).
TWO_PI: Final = 6.283185307179586  # 2 pi (the C port's literal)
# Spread: a wheel faster than every other wheel by more than 2 m/s + 30 % of their fastest for 0.3 s
# (a braked wheel cannot be faster than the vehicle; stuck or offset sensors are).
WSS_SPREAD_MPS: Final = 2.0
WSS_SPREAD_RATIO: Final = 0.3
WSS_SPREAD_S: Final = 0.3
# Dropout (GM C0035 etc., SI): one wheel at zero while the others are above 8 km/h and within
# 11 km/h of each other, for 0.2 s.
WSS_ZERO_MPS: Final = 0.1
WSS_DROPOUT_OTHERS_MPS: Final = 8.0 / 3.6
WSS_DROPOUT_SPREAD_MPS: Final = 11.0 / 3.6
WSS_DROPOUT_S: Final = 0.2
# Brake pressure against the nominal valve model (ECU side: ControllerParams.plant).
PRS_RESIDUAL_PA: Final = 40.0e5  # fixed part: offset uncertainty, sensor, model lag
PRS_RESIDUAL_GAIN: Final = 0.3  # + this share of |K_v*V| (stack gain uncertainty is 20 %)
PRS_RESIDUAL_S: Final = 0.10  # continuous disagreement needed
PASS_THROUGH_TAU_S: Final = 0.005  # nominal bypass time constant (hydraulics, calibration)
# Stuck brake-pressure reading (docs/reliability.md, "Stuck pressure sensor"): while the wheel modulates, the
# reading stays inside a band of a few sensor quanta while the nominal valve model driven by the *command*
# swings by far more, and the swing is older than ~5 valve time constants (a live pressure has followed).
PRS_STUCK_BAND_PA: Final = 0.5e5  # 10 x the sensor noise (0.05 bar) and 5 quanta (0.1 bar)
PRS_STUCK_SWING_PA: Final = 20.0e5  # command model's swing: 3.3 x the largest with a live reading flat
PRS_STUCK_S: Final = 0.10  # ~5 x the valve time constant (22 ms): a live pressure has moved by then
# Stack voltage: measured (PIEZO_AmpStatus, 10 ms) against the last commands.
AMP_TRACK_V: Final = 40.0
AMP_TRACK_FRAMES: Final = 3  # consecutive AmpStatus frames (30 ms)
CMD_HISTORY: Final = 8  # commands kept for the comparison (transport delay of a bus)
DEADLINE_MISSES_IN_A_ROW: Final = 5  # watchdog: the loop is late 5 periods in a row

# PIEZO_AmpFault codes (the DBC's value table, dbc.codes.AmpFault), as plain ints for the per-period loop.
# Codes above OVER_CURRENT (over-temperature, saturation, tracking error, and SNA) are AMP_DEGRADED.
AMP_CODE_OPEN: Final = int(AmpFault.OPEN_LOAD)
AMP_CODE_SHORT: Final = int(AmpFault.SHORT)
AMP_CODE_OVER_CURRENT: Final = int(AmpFault.OVER_CURRENT)
AMP_CODE_SNA: Final = int(AmpFault.SNA)

# Plain ints of the kinds the per-period loops index with (no enum attribute lookups there).
_COM_TIMEOUT: Final = int(FaultKind.COM_TIMEOUT)
_COM_E2E: Final = int(FaultKind.COM_E2E)
_COM_COUNTER: Final = int(FaultKind.COM_COUNTER)
_WSS_SIGNAL: Final = int(FaultKind.WSS_SIGNAL)
_WSS_ERRATIC: Final = int(FaultKind.WSS_ERRATIC)
_WSS_DROPOUT: Final = int(FaultKind.WSS_DROPOUT)
_WSS_SPREAD: Final = int(FaultKind.WSS_SPREAD)
_PRS_SIGNAL: Final = int(FaultKind.PRS_SIGNAL)
_PRS_PLAUSIBILITY: Final = int(FaultKind.PRS_PLAUSIBILITY)
_PRS_STUCK: Final = int(FaultKind.PRS_STUCK)
_MC_SIGNAL: Final = int(FaultKind.MC_SIGNAL)
_ACC_SIGNAL: Final = int(FaultKind.ACC_SIGNAL)
_AMP_TRACKING: Final = int(FaultKind.AMP_TRACKING)
_AMP_OPEN_LOAD: Final = int(FaultKind.AMP_OPEN_LOAD)
_AMP_SHORT: Final = int(FaultKind.AMP_SHORT)
_AMP_DEGRADED: Final = int(FaultKind.AMP_DEGRADED)
_DEADLINE: Final = int(FaultKind.DEADLINE)
_INTERNAL: Final = int(FaultKind.INTERNAL)
_CAN_ERROR_PASSIVE: Final = int(FaultKind.CAN_ERROR_PASSIVE)
_CAN_BUS_OFF: Final = int(FaultKind.CAN_BUS_OFF)
_WATCHDOG_RESET: Final = int(FaultKind.WATCHDOG_RESET)
# CAN controller states (controller/c/abs_hal.h abs_hal_can_state_t; controller.node.CAN_*)
_CAN_PASSIVE: Final = 2
_CAN_BUS_OFF_STATE: Final = 3
# reset causes (controller/c/abs_hal.h abs_hal_reset_cause_t; controller.node.RESET_*)
_RESET_WATCHDOG: Final = 1


class Monitors:
    """State of every plausibility monitor of one ECU (allocation-free after construction)."""

    def __init__(self, params: ControllerParams, dtcs: DtcMemory) -> None:
        self.dtcs = dtcs
        self.raw = dtcs.raw
        # first DTC entry of each kind this module writes (entries of a kind are in wheel / slot order)
        b = dtcs.base
        self._b_timeout, self._b_e2e, self._b_counter = b(_COM_TIMEOUT), b(_COM_E2E), b(_COM_COUNTER)
        self._b_wss, self._b_erratic, self._b_prs = b(_WSS_SIGNAL), b(_WSS_ERRATIC), b(_PRS_SIGNAL)
        self._b_spread, self._b_dropout = b(_WSS_SPREAD), b(_WSS_DROPOUT)
        self._b_prs_model, self._b_prs_stuck = b(_PRS_PLAUSIBILITY), b(_PRS_STUCK)
        self._b_mc, self._b_acc, self._b_tracking = b(_MC_SIGNAL), b(_ACC_SIGNAL), b(_AMP_TRACKING)
        self._b_open, self._b_short, self._b_degraded = b(_AMP_OPEN_LOAD), b(_AMP_SHORT), b(_AMP_DEGRADED)
        self._b_deadline, self._b_internal = b(_DEADLINE), b(_INTERNAL)
        self._b_can_passive, self._b_bus_off = b(_CAN_ERROR_PASSIVE), b(_CAN_BUS_OFF)
        self._b_wdg_reset = b(_WATCHDOG_RESET)
        self.set_params(params)
        # per-frame wheel-speed jump check
        self._ws_prev = array("d", [0.0] * 4)
        self._ws_prev_ns = array("q", [-1] * 4)
        self._erratic_n = array("b", [0] * 4)
        self._erratic_last_ns = array("q", [0] * 4)
        self._erratic_hit = array("b", [0] * 4)  # latched until evaluated in check_signals
        # time-qualified conditions: when each began (-1: not present)
        self._zero_since_ns = array("q", [-1] * 4)
        self._fast_since_ns = array("q", [-1] * 4)
        self._prs_bad_since_ns = array("q", [-1] * 4)
        # nominal pressure model
        self._p_hat = array("d", [0.0] * 4)
        self._p_init = 0
        # stuck reading: the command-driven model, the measurement the band is around, that model's
        # extremes since the band was taken, and since when they differ by more than PRS_STUCK_SWING_PA
        self._p_cmd = array("d", [0.0] * 4)
        self._stk_ref_pa = array("d", [0.0] * 4)
        self._stk_lo_pa = array("d", [0.0] * 4)
        self._stk_hi_pa = array("d", [0.0] * 4)
        self._stk_since_ns = array("q", [-1] * 4)
        # stack-voltage tracking and the command history it compares with
        self._track_bad = array("b", [0] * 4)
        self._track_fail = array("b", [0] * 4)
        self._cmd_hist = array("d", [0.0] * (4 * CMD_HISTORY))
        self._cmd_mod = array("b", [0] * 4)
        self._cmd_idx = 0
        # own timing
        self._dl_prev = 0
        self._dl_run = 0
        self._stalls_prev = 0

    def set_params(self, params: ControllerParams) -> None:
        """Take the node's calibration and derive the bounds (start-up, or a calibration switch before it)."""
        self.params = params
        n = params.plant
        # wheel angular acceleration bound: full-scale brake torque + peak tyre torque (mu 1.2, front
        # load at 1 g deceleration), over the wheel inertia
        fn_max = n.mass_kg / (2.0 * (n.l_front_m + n.l_rear_m)) * n.g_mps2 * (n.l_rear_m + n.h_cg_m)
        torque = n.brake_gain_nm_per_pa * params.max_pressure_pa + 1.2 * fn_max * n.wheel_radius_m
        self.wheel_accel_max_radps2 = torque / n.wheel_inertia_kgm2
        self.wheel_erratic_radps2 = WSS_ERRATIC_MPS2 / n.wheel_radius_m
        self._w_max_radps = params.max_speed_mps / n.wheel_radius_m
        self._pitch_rad = TWO_PI / params.wss_teeth if params.wss_teeth > 0 else 0.0
        dt = params.period_s
        self._a_mod = dt / (n.valve_tau_s + dt)  # nominal modulator lag, one period (Euler)
        self._a_pt = dt / (PASS_THROUGH_TAU_S + dt)

    # ------------------------------------------------------------------ per frame (I/O shell)
    def wheel_sample(self, wheel: int, w_radps: float, now_ns: int) -> None:
        """A new accepted, non-SNA wheel-speed sample: jump check against the previous one."""
        prev_ns = self._ws_prev_ns[wheel]
        if prev_ns >= 0 and now_ns > prev_ns:
            dt = (now_ns - prev_ns) * 1e-9
            if dt < WSS_GAP_S:
                prev = self._ws_prev[wheel]
                age = dt  # how old the information of the previous reading can be (WSS_GAP_S comment)
                if prev * (dt + dt) < self._pitch_rad:
                    age = WSS_GAP_S if prev * WSS_GAP_S <= self._pitch_rad else self._pitch_rad / prev
                limit = self.wheel_erratic_radps2 * age + WSS_JUMP_MARGIN_RADPS
                jump = w_radps - prev
                if jump < 0.0:
                    jump = -jump
                if jump > limit:
                    if now_ns - self._erratic_last_ns[wheel] > WSS_ERRATIC_WINDOW_S * 1e9:
                        self._erratic_n[wheel] = 0
                    self._erratic_last_ns[wheel] = now_ns
                    if self._erratic_n[wheel] < 100:
                        self._erratic_n[wheel] += 1
                    big = jump > self.wheel_accel_max_radps2 * age + WSS_JUMP_MARGIN_RADPS
                    if big or self._erratic_n[wheel] >= WSS_ERRATIC_COUNT:
                        self._erratic_hit[wheel] = 1
        self._ws_prev[wheel] = w_radps
        self._ws_prev_ns[wheel] = now_ns

    def amp_sample(self, wheel: int, meas_v: float) -> None:
        """A new measured stack voltage (PIEZO_AmpStatus): compare with the recent commands."""
        best = 1.0e9  # SNA (NaN): a bad frame, debounced like a far reading (3 frames, docs/reliability.md)
        if meas_v == meas_v:
            for k in range(CMD_HISTORY):
                d = meas_v - self._cmd_hist[4 * k + wheel]
                if d < 0.0:
                    d = -d
                if d < best:
                    best = d
        if best > AMP_TRACK_V:
            if self._track_bad[wheel] < AMP_TRACK_FRAMES:
                self._track_bad[wheel] += 1
        else:
            self._track_bad[wheel] = 0
        self._track_fail[wheel] = 1 if self._track_bad[wheel] >= AMP_TRACK_FRAMES else 0

    def command_sent(self, voltage_v: array, modulate: array) -> None:
        """Record the command that went out this period (history for the voltage and pressure checks)."""
        base = 4 * self._cmd_idx
        for i in range(4):
            self._cmd_hist[base + i] = voltage_v[i]
            self._cmd_mod[i] = modulate[i]
        self._cmd_idx = (self._cmd_idx + 1) % CMD_HISTORY

    # ------------------------------------------------------------------ per period (supervisor)
    def check_communication(self, now_ns: int, rx: RxChecker) -> None:
        """COM_TIMEOUT once a message was seen; COM_E2E and COM_COUNTER once it had any E2E result."""
        raw = self.raw
        b_to = self._b_timeout
        b_e2e = self._b_e2e
        b_cnt = self._b_counter
        seen = rx.seen
        sm = rx.sm
        bucket = rx.bucket
        for slot in COM_SLOTS:
            if seen[slot]:
                raw[b_to + slot] = -1 if rx.fresh(slot, now_ns) else 1
            st = sm[slot]
            if st != SM_NODATA:
                raw[b_e2e + slot] = 1 if st == SM_INVALID else -1
                raw[b_cnt + slot] = 1 if bucket[slot] >= MAX_WRONG_COUNTERS else -1

    def check_wheel_and_pressure_signals(self, status: RxStatus, signals: Inputs, ok_front: bool,
                                         ok_rear: bool, ok_pressure: bool) -> bool:
        """WSS_SIGNAL, WSS_ERRATIC and PRS_SIGNAL of the wheels whose message is usable.

        Returns True when all four wheel speeds are usable and in range (the dropout/spread premise).
        """
        raw = self.raw
        b_wss = self._b_wss
        b_err = self._b_erratic
        b_prs = self._b_prs
        wss_sna = status.wss_sna
        prs_sna = status.prs_sna
        ws = signals.wheel_speed_radps
        pb = signals.brake_pressure_pa
        erratic = self._erratic_hit
        w_max = self._w_max_radps
        p_max = self.params.max_pressure_pa
        all_ws = ok_front and ok_rear
        for i in range(4):
            if ok_front if i < 2 else ok_rear:
                w = ws[i]
                if wss_sna[i] != 0 or not 0.0 <= w <= w_max:
                    raw[b_wss + i] = 1
                    all_ws = False
                else:
                    raw[b_wss + i] = -1
                raw[b_err + i] = 1 if erratic[i] != 0 else -1
                erratic[i] = 0
            if ok_pressure:
                x = pb[i]
                raw[b_prs + i] = 1 if prs_sna[i] != 0 or not 0.0 <= x <= p_max else -1
        return all_ws

    def check_wheel_speeds(self, now_ns: int, ws: array) -> None:
        """WSS_SPREAD (faster than every other wheel) and WSS_DROPOUT (at zero while the others move)."""
        raw = self.raw
        b_spread = self._b_spread
        b_dropout = self._b_dropout
        r_m = self.params.plant.wheel_radius_m
        # The time qualification (condition present -> remember since when -> failing after a hold time,
        # else forget) is written out in place here and in check_pressure_model, deliberately: a helper
        # call per wheel and condition would cost ~12 calls per period on this path (the C port can make it
        # one inline function).
        fast_since = self._fast_since_ns
        zero_since = self._zero_since_ns
        for i in range(4):
            # spread: faster than every other wheel beyond what braking slip explains
            hi_other = 0.0
            for j in range(4):
                if j != i and ws[j] > hi_other:
                    hi_other = ws[j]
            if (ws[i] - hi_other) * r_m > WSS_SPREAD_MPS + WSS_SPREAD_RATIO * hi_other * r_m:
                if fast_since[i] < 0:
                    fast_since[i] = now_ns
                raw[b_spread + i] = 1 if now_ns - fast_since[i] >= WSS_SPREAD_S * 1e9 else -1
            else:
                fast_since[i] = -1
                raw[b_spread + i] = -1
            if ws[i] * r_m >= WSS_ZERO_MPS:
                zero_since[i] = -1
                raw[b_dropout + i] = -1
                continue
            lo = 1.0e9
            hi = -1.0
            for j in range(4):
                if j != i:
                    v = ws[j] * r_m
                    if v < lo:
                        lo = v
                    if v > hi:
                        hi = v
            if lo > WSS_DROPOUT_OTHERS_MPS and hi - lo < WSS_DROPOUT_SPREAD_MPS:
                if zero_since[i] < 0:
                    zero_since[i] = now_ns
                raw[b_dropout + i] = 1 if now_ns - zero_since[i] >= WSS_DROPOUT_S * 1e9 else -1
            else:
                zero_since[i] = -1

    def check_vehicle_signals(self, status: RxStatus, signals: Inputs) -> bool:
        """MC_SIGNAL and ACC_SIGNAL (VEH_Sensors usable); True when the master-cylinder pressure is good."""
        p = self.params
        mc = signals.master_pressure_pa
        mc_bad = status.mc_sna != 0 or not 0.0 <= mc <= p.max_pressure_pa
        self.raw[self._b_mc] = 1 if mc_bad else -1
        a = signals.accel_mps2
        acc_bad = status.acc_sna != 0 or not -p.max_accel_mps2 <= a <= p.max_accel_mps2
        self.raw[self._b_acc] = 1 if acc_bad else -1
        return not mc_bad

    def check_pressure_model(self, now_ns: int, signals: Inputs) -> None:
        """PRS_PLAUSIBILITY: measured brake pressure against the nominal valve model driven by the
        measured stack voltage (the last command where the measurement is SNA).

        PRS_STUCK: while the wheel modulates, the same nominal model driven by the *command* (what the valve
        is told now; the measured voltage arrives every 10 ms and lags it) swings by more than
        :data:`PRS_STUCK_SWING_PA` and the reading stays inside :data:`PRS_STUCK_BAND_PA` for
        :data:`PRS_STUCK_S` after that: a live pressure follows a valve change within a few time constants,
        a frozen reading inside the residual bound does not (docs/reliability.md).
        """
        n = self.params.plant
        raw = self.raw
        b_prs = self._b_prs_model
        b_stk = self._b_prs_stuck
        a_mod = self._a_mod
        a_pt = self._a_pt
        p_hat = self._p_hat
        p_cmd = self._p_cmd
        ref = self._stk_ref_pa
        lo = self._stk_lo_pa
        hi = self._stk_hi_pa
        stk_since = self._stk_since_ns
        bad_since = self._prs_bad_since_ns
        newest = 4 * ((self._cmd_idx + CMD_HISTORY - 1) % CMD_HISTORY)
        pmc = signals.master_pressure_pa
        level = n.valve_offset_pa + n.eta_b * pmc
        for i in range(4):
            pm = signals.brake_pressure_pa[i]
            if not self._p_init:
                p_hat[i] = pm
                p_cmd[i] = pm
            vc = self._cmd_hist[newest + i]
            v = signals.stack_voltage_v[i]
            if v != v:
                v = vc
            kv = n.valve_gain_pa_per_v * v
            mod = self._cmd_mod[i]
            if mod:
                target = kv + level
                if target < 0.0:
                    target = 0.0
                p_hat[i] += a_mod * (target - p_hat[i])
                target = n.valve_gain_pa_per_v * vc + level
                if target < 0.0:
                    target = 0.0
                p_cmd[i] += a_mod * (target - p_cmd[i])
            else:
                p_hat[i] += a_pt * (pmc - p_hat[i])
                p_cmd[i] += a_pt * (pmc - p_cmd[i])
            r = pm - p_hat[i]
            if r < 0.0:
                r = -r
            if kv < 0.0:
                kv = -kv
            if r > PRS_RESIDUAL_PA + PRS_RESIDUAL_GAIN * kv:
                if bad_since[i] < 0:
                    bad_since[i] = now_ns
                raw[b_prs + i] = 1 if now_ns - bad_since[i] >= PRS_RESIDUAL_S * 1e9 else -1
            else:
                bad_since[i] = -1
                raw[b_prs + i] = -1
            pc = p_cmd[i]
            d = pm - ref[i]
            if d < 0.0:
                d = -d
            if not mod or not self._p_init or d > PRS_STUCK_BAND_PA:
                # a new band around the reading: it moved, the model restarted, or the wheel is in
                # pass-through (the master cylinder's pressure: no valve change to follow, and the real
                # bypass is faster than the nominal one, so the model trails a live reading; not tested)
                ref[i] = pm
                lo[i] = pc
                hi[i] = pc
                stk_since[i] = -1
                if mod:
                    raw[b_stk + i] = -1
                continue
            if pc < lo[i]:
                lo[i] = pc
            if pc > hi[i]:
                hi[i] = pc
            if hi[i] - lo[i] > PRS_STUCK_SWING_PA:
                if stk_since[i] < 0:
                    stk_since[i] = now_ns
                raw[b_stk + i] = 1 if now_ns - stk_since[i] >= PRS_STUCK_S * 1e9 else -1
            else:
                raw[b_stk + i] = -1
        self._p_init = 1

    def reset_pressure_model(self) -> None:
        """An input of the model is not usable: restart it from the measurement when they are again."""
        self._p_init = 0
        for i in range(4):
            self._prs_bad_since_ns[i] = -1
            self._stk_since_ns[i] = -1

    def check_amplifier_tracking(self) -> None:
        """AMP_TRACKING from the per-frame comparison (PIEZO_AmpStatus usable)."""
        raw = self.raw
        b_trk = self._b_tracking
        track = self._track_fail
        for i in range(4):
            raw[b_trk + i] = 1 if track[i] != 0 else -1

    def check_amplifier_faults(self, status: RxStatus) -> None:
        """AMP_OPEN_LOAD, AMP_SHORT, AMP_DEGRADED from the PIEZO_AmpFault codes (message usable)."""
        raw = self.raw
        codes = status.amp_fault_code
        b_open = self._b_open
        b_short = self._b_short
        b_deg = self._b_degraded
        for i in range(4):
            c = codes[i]
            raw[b_open + i] = 1 if c == AMP_CODE_OPEN else -1
            raw[b_short + i] = 1 if c == AMP_CODE_SHORT or c == AMP_CODE_OVER_CURRENT else -1
            raw[b_deg + i] = 1 if c > AMP_CODE_OVER_CURRENT else -1

    def check_timing(self, deadline_misses: int, stalls: int, stall_armed: bool,
                     internal_error: bool) -> None:
        """DEADLINE: :data:`DEADLINE_MISSES_IN_A_ROW` late cycles in a row, or (``stall_armed``) one stall;
        INTERNAL: an exception in the ECU cycle was reported."""
        if deadline_misses > self._dl_prev:
            self._dl_run += 1
        else:
            self._dl_run = 0
        self._dl_prev = deadline_misses
        stalled = stall_armed and stalls > self._stalls_prev
        self._stalls_prev = stalls
        self.raw[self._b_deadline] = 1 if self._dl_run >= DEADLINE_MISSES_IN_A_ROW or stalled else -1
        self.raw[self._b_internal] = 1 if internal_error else -1

    def check_can(self, can_state: int) -> None:
        """CAN_ERROR_PASSIVE while the own controller is error passive or worse (bus-off, recovering: its
        error counters are >= 128 too); CAN_BUS_OFF while it is bus-off or recovering (off the bus)."""
        self.raw[self._b_can_passive] = 1 if can_state >= _CAN_PASSIVE else -1
        self.raw[self._b_bus_off] = 1 if can_state >= _CAN_BUS_OFF_STATE else -1

    def check_reset(self, reset_cause: int) -> None:
        """WATCHDOG_RESET while the node runs after a reset by the hardware watchdog (``reset_cause`` 1, the
        board's ``abs_hal_reset_cause()`` at start-up); latched, so it holds for the operation cycle."""
        self.raw[self._b_wdg_reset] = 1 if reset_cause == _RESET_WATCHDOG else -1
