"""Verdicts from a :class:`buscheck.check.Checker`, as a table (one row per message) and as JSON.

What is a violation (the row's verdict ``FAIL`` or ``absent``, exit status 1) and what is only reported:

* violations: a frame of an ID the DBC does not define; an error or remote frame; a DLC other than the
  DBC's; an E2E CRC error, wrong Data-ID nibble, invalid counter (0xF), repeated, skipped or
  out-of-sequence counter; a signal outside its DBC range; a ``Cyclic`` message never seen although its
  sender is on the bus (``absent``); with timing checks, a median period outside ``GenMsgCycleTime``
  +- tolerance (e.g. a message at half its rate);
* violations with ``--jitter`` only: p1 or p99 of the period outside the tolerance, a gap of 1.5 cycles
  or more (nearer two cycles than one: a frame missing);
* violations with ``--strict-sna`` only: SNA values;
* for a message that may also be sent on an event (``GenMsgSendType`` ``CyclicAndSpontan``, e.g.
  ``ABS_Status`` in the period its discharge request changes), a frame less than the lower tolerance
  after the previous cyclic one is *spontaneous*: counted and left out of the period statistics (the
  cycle keeps its phase), a violation only when there are as many as cyclic frames (a message at twice
  its rate or more, not events);
* reported only: SNA values (by default: SNA is a value the DBC defines, "not available", which a
  conforming sender sends legitimately, e.g. the ECU's ``ABS_Diag`` before its estimate is valid, or a
  sensor that reports its own failure); the period percentiles; messages of senders that are not on the
  bus (``not sent``); ``CyclicIfActive`` messages never sent (``inactive``).

A sender is *on the bus* when at least one frame of a message it sends (per the DBC) was seen, or it
is the ``--node`` under test.  Period statistics need three frames of a message; timing is not checked
at all with ``--no-timing`` (logs whose timestamps are not real time, e.g. lockstep runs), which the
report states, and the bus load is then not computed either.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

from buscheck.check import Checker, MessageStats
from dbc.bus import bitrate as dbc_bitrate

__all__ = ["Options", "build_report", "format_report", "period_stats", "split_spontaneous", "status_line"]

FORMAT_VERSION = 1


@dataclass(frozen=True, slots=True)
class Options:
    """How strictly to judge (see the module docstring)."""

    timing: bool = True
    tolerance: float = 0.10  # fraction of GenMsgCycleTime
    jitter: bool = False
    strict_sna: bool = False
    source: str = ""
    bitrate: int | None = None  # None: the DBC's Baudrate


def _rank(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile ``q`` (0..1) of a sorted, non-empty list."""
    i = min(len(sorted_values) - 1, max(0, math.ceil(q * len(sorted_values)) - 1))
    return sorted_values[i]


def period_stats(stamps: Any) -> dict[str, float] | None:
    """Median, p1, p99 and max of the gaps between sorted ``stamps`` in ms (None below 3 frames)."""
    if len(stamps) < 3:
        return None
    t = sorted(stamps)
    gaps = sorted((b - a) * 1e3 for a, b in itertools.pairwise(t))
    return {"median_ms": _rank(gaps, 0.5), "p1_ms": _rank(gaps, 0.01), "p99_ms": _rank(gaps, 0.99),
            "max_gap_ms": gaps[-1]}


def split_spontaneous(stamps: Any, min_gap_s: float) -> tuple[list[float], int]:
    """The cyclic frames of sorted ``stamps`` [s] and the number of spontaneous ones: a frame less than
    ``min_gap_s`` after the previous cyclic frame is spontaneous (sent between the cycles on an event)."""
    cyclic: list[float] = []
    for t in sorted(stamps):
        if not cyclic or t - cyclic[-1] >= min_gap_s:
            cyclic.append(t)
    return cyclic, len(stamps) - len(cyclic)


def _present_senders(chk: Checker) -> set[str]:
    present = {s for st in chk.stats.values() if st.count for s in st.rule.senders}
    if chk.node is not None:
        present.add(chk.node)
    return present


def _message_entry(st: MessageStats, opts: Options, present: set[str]) -> dict[str, Any]:
    r = st.rule
    violations: list[str] = []
    notes: list[str] = []
    spontaneous = 0
    stamps: Any = st.stamps
    if opts.timing and r.timed and r.spontaneous and st.count:
        assert r.cycle_ms is not None
        stamps, spontaneous = split_spontaneous(st.stamps, r.cycle_ms * (1.0 - opts.tolerance) * 1e-3)
    period = period_stats(stamps) if opts.timing else None
    if st.count == 0:
        if r.required and any(s in present for s in r.senders):
            verdict = "absent"
            violations.append(f"never seen although {'/'.join(r.senders)} is on the bus")
        else:
            verdict = "inactive" if any(s in present for s in r.senders) else "not sent"
            if verdict == "inactive":
                notes.append(f"{r.send_type}: not active")
    else:
        verdict = "ok"
    if opts.timing and r.timed and st.count:
        assert r.cycle_ms is not None
        lo, hi = r.cycle_ms * (1.0 - opts.tolerance), r.cycle_ms * (1.0 + opts.tolerance)
        if period is None:
            notes.append(f"{st.count} frame(s): too few to measure the period")
        else:
            if not lo <= period["median_ms"] <= hi:
                violations.append(f"period median {period['median_ms']:.3f} ms, DBC {r.cycle_ms} ms "
                                  f"+-{opts.tolerance * 100:g} %")
            if opts.jitter:
                if period["p1_ms"] < lo or period["p99_ms"] > hi:
                    violations.append(f"period p1/p99 {period['p1_ms']:.3f}/{period['p99_ms']:.3f} ms "
                                      f"outside {lo:g}..{hi:g} ms")
                # a gap nearer two cycles than one is a frame missing
                if period["max_gap_ms"] >= 1.5 * r.cycle_ms:
                    violations.append(f"max gap {period['max_gap_ms']:.3f} ms >= 1.5 cycles "
                                      "(a frame missing)")
        if spontaneous:
            text = (f"{spontaneous} spontaneous frame(s) between the cycles ({r.send_type}), "
                    "not in the period statistics")
            if spontaneous >= len(stamps):
                violations.append(f"{text}: as many as cyclic frames, sent faster than its cycle")
            else:
                notes.append(text)
    counts = {"dlc_mismatch": st.dlc_mismatch, "crc_error": st.crc_error, "wrong_data_id": st.wrong_data_id,
              "invalid_counter": st.invalid_counter, "repeated": st.repeated, "skipped": st.skipped,
              "wrong_sequence": st.wrong_sequence}
    texts = {"dlc_mismatch": "DLC mismatch", "crc_error": "CRC error",
             "wrong_data_id": "wrong Data-ID nibble",
             "invalid_counter": "invalid counter 0xF", "repeated": "repeated counter",
             "skipped": "skipped counter", "wrong_sequence": "wrong counter sequence"}
    first_key = {"dlc_mismatch": "dlc", "crc_error": "crc", "wrong_data_id": "data_id"}
    for k, n in counts.items():
        if n:
            f = st.first.get(first_key.get(k, k))
            where = f" (first: frame {f.frame})" if f else ""
            extra = f", {st.lost} frame(s) lost" if k == "skipped" else ""
            extra += f", DLC seen {sorted(st.dlc_seen)} vs {r.length}" if k == "dlc_mismatch" else ""
            violations.append(f"{n} x {texts[k]}{extra}{where}")
    for name, n in st.out_of_range.items():
        s = next(x for x in r.signals if x.name == name)
        lo_v, hi_v = st.extreme[name]
        worst = hi_v if s.maximum is not None and hi_v > s.maximum else lo_v
        violations.append(f"{n} x {name} out of range ({worst:g} {s.unit}, DBC {s.minimum:g}..{s.maximum:g}; "
                          f"first: frame {st.first[f'range:{name}'].frame})")
    if st.sna:
        first = min(st.first[f"sna:{name}"].frame for name in st.sna)
        text = "SNA " + ", ".join(f"{name} {n} x" for name, n in st.sna.items()) + f" (first: frame {first})"
        (violations if opts.strict_sna else notes).append(text)
    if violations:
        verdict = "absent" if verdict == "absent" else "FAIL"
    return {
        "name": r.name, "frame_id": r.frame_id, "extended": r.extended, "dlc": r.length,
        "senders": list(r.senders), "send_type": r.send_type, "cycle_ms": r.cycle_ms,
        "e2e": "P11C" if r.e2e_data_id is not None else None, "e2e_data_id": r.e2e_data_id,
        "count": st.count, "spontaneous": spontaneous, "period": period, **counts, "lost": st.lost,
        "out_of_range": dict(st.out_of_range), "sna": dict(st.sna),
        "verdict": verdict, "violations": violations, "notes": notes,
    }


def build_report(chk: Checker, opts: Options, final: bool = True) -> dict[str, Any]:
    """The whole result as a JSON-ready dict (``conforms``: no violation anywhere).

    ``final``: the input has ended, check the frames still held for reordering first (a live refresh
    passes False and shows the traffic up to :data:`buscheck.check.REORDER_WINDOW_S` ago).
    """
    if final:
        chk.flush()
    present = _present_senders(chk)
    messages = [_message_entry(st, opts, present) for st in chk.stats.values()]
    unknown = [{"frame_id": u.frame_id, "extended": u.extended, "count": u.count,
                "dlc_seen": sorted(u.dlc_seen),
                "first_frame": u.first.frame if u.first else None}
               for u in sorted(chk.unknown.values(), key=lambda u: (u.extended, u.frame_id))]
    bus_violations: list[str] = []
    if chk.frames == 0:
        bus_violations.append("no frames received")
    if chk.bus_error:
        bus_violations.append(f"receiving stopped: {chk.bus_error}")
    if chk.error_frames:
        bus_violations.append(f"{chk.error_frames} error frame(s)")
    if chk.remote_frames:
        bus_violations.append(f"{chk.remote_frames} remote frame(s) (the DBC defines none)")
    if unknown:
        bus_violations.append(f"{sum(u['count'] for u in unknown)} frame(s) of {len(unknown)} ID(s) "
                              "the DBC does not define")
    rate = opts.bitrate or dbc_bitrate(chk.db)
    span = (chk.t_last - chk.t_first) if chk.t_first is not None and chk.t_last is not None else 0.0
    load: dict[str, Any] = {"bitrate": rate, "frames": chk.frames, "bits_worst_case": chk.bits,
                            "span_s": span if opts.timing else None, "load_percent": None}
    if opts.timing and rate and span > 0:
        load["load_percent"] = 100.0 * chk.bits / (span * rate)
        load["frames_per_s"] = chk.frames / span
    n_viol = sum(len(m["violations"]) for m in messages) + len(bus_violations)
    return {
        "format": FORMAT_VERSION, "tool": "abs-buscheck", "source": opts.source,
        "dbc_nodes": [n.name for n in chk.db.nodes], "node": chk.node,
        "timing_checked": opts.timing, "tolerance_percent": opts.tolerance * 100.0,
        "jitter_checked": opts.jitter,
        "sna_is_violation": opts.strict_sna, "frames": chk.frames, "other_node_frames": chk.other_node_frames,
        "error_frames": chk.error_frames, "remote_frames": chk.remote_frames,
        "senders_not_on_bus": sorted({s for st in chk.stats.values() for s in st.rule.senders} - present),
        "messages": messages, "unknown": unknown, "bus_load": load, "bus_violations": bus_violations,
        "violations": n_viol, "conforms": n_viol == 0,
    }


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def format_report(rep: dict[str, Any]) -> str:
    """Human-readable report: header, one row per message and unknown ID, findings, bus load, verdict."""
    timing = rep["timing_checked"]
    lines = [f"abs-buscheck: {rep['source'] or 'bus'}; node: {rep['node'] or 'all'}; "
             f"tolerance +-{rep['tolerance_percent']:g} %"
             + ("; jitter checked" if rep["jitter_checked"] else "")
             + ("; SNA is a violation" if rep["sna_is_violation"] else "")]
    if not timing:
        lines.append("timing NOT checked (--no-timing: the timestamps are not real time); "
                     "bus load not computed")
    head = (f"{'message':20s} {'id':>5s} {'sender':11s} {'frames':>7s} {'cycle':>5s} {'median':>7s} "
            f"{'p1':>7s} {'p99':>7s} {'maxgap':>7s} {'crc':>4s} {'nib':>4s} {'rep':>4s} {'skip':>4s} "
            f"{'seq':>4s} {'dlc':>4s} {'range':>5s} {'sna':>5s}  verdict")
    lines += [head, "-" * len(head)]
    for m in rep["messages"]:
        p = m["period"] or {}
        e2e = m["e2e"] is not None
        def c(key: str, m: dict[str, Any] = m, e2e: bool = e2e) -> str:
            return str(m[key]) if e2e else "-"
        lines.append(
            f"{m['name'][:20]:20s} 0x{m['frame_id']:03X} {'/'.join(m['senders'])[:11]:11s} {m['count']:7d} "
            f"{(str(m['cycle_ms']) + 'ms') if m['cycle_ms'] else '-':>5s} {_ms(p.get('median_ms')):>7s} "
            f"{_ms(p.get('p1_ms')):>7s} {_ms(p.get('p99_ms')):>7s} {_ms(p.get('max_gap_ms')):>7s} "
            f"{c('crc_error'):>4s} {c('wrong_data_id'):>4s} {c('repeated'):>4s} {c('skipped'):>4s} "
            f"{c('wrong_sequence'):>4s} {m['dlc_mismatch']:4d} {sum(m['out_of_range'].values()):5d} "
            f"{sum(m['sna'].values()):5d}  {m['verdict']}")
    for u in rep["unknown"]:
        ident = f"0x{u['frame_id']:08X}x" if u["extended"] else f"0x{u['frame_id']:03X}"
        lines.append(f"{'(not in the DBC)':20s} {ident:>5s} {'-':11s} {u['count']:7d} "
                     f"{'':>5s} {'':>7s} {'':>7s} {'':>7s} {'':>7s} {'':>4s} {'':>4s} {'':>4s} {'':>4s} "
                     f"{'':>4s} {'':>4s} {'':>5s} {'':>5s}  FAIL")
    findings = [f"  {m['name']}: {v}" for m in rep["messages"] for v in m["violations"]]
    findings += [f"  bus: {v}" for v in rep["bus_violations"]]
    if findings:
        lines += ["violations:", *findings]
    notes = [f"  {m['name']}: {n}" for m in rep["messages"] for n in m["notes"]]
    if rep["senders_not_on_bus"]:
        notes.append(f"  not on the bus (their messages: 'not sent'): {', '.join(rep['senders_not_on_bus'])}")
    if notes:
        lines += ["observations (not violations):", *notes]
    load = rep["bus_load"]
    rate = f"{load['bitrate'] / 1e3:g} kbit/s" if load["bitrate"] else "unknown bitrate"
    if load["load_percent"] is not None:
        lines.append(f"bus load {load['load_percent']:.1f} % of {rate} (worst-case stuffing), "
                     f"{rep['frames']} frames in {load['span_s']:.3f} s ({load['frames_per_s']:.0f}/s)")
    else:
        why = "no timing" if not timing else rate
        lines.append(f"bus load: not computed ({why}); {rep['frames']} frames")
    lines.append(status_line(rep))
    return "\n".join(lines)


def status_line(rep: dict[str, Any]) -> str:
    """One line: the overall verdict."""
    if rep["conforms"]:
        return (f"CONFORMS: {rep['frames']} frames, {len(rep['messages'])} messages checked"
                + ("" if rep["timing_checked"] else " (timing not checked)"))
    bad = [m["name"] for m in rep["messages"] if m["violations"]]
    if rep["bus_violations"]:
        bad.append("bus")
    return f"VIOLATIONS: {rep['violations']} in {', '.join(bad)}; {rep['frames']} frames"
