"""Measurement noise of the Monte Carlo batch: counter-based standard normals, per vehicle, period and row.

The batch adds white Gaussian noise to the measured wheel speeds, brake and master-cylinder pressures and the
acceleration (:mod:`sim.batch`, ``NOISE_ROWS`` = 10 rows per period). Each draw is a pure function of
``(vehicle key, period index, row)``, not a position in a stream, so

* the noise of a vehicle does not depend on the other vehicles of its batch, on the block length or on when
  stopped vehicles are dropped: the C loop (sim/c/abs_batch_noise.c, the port of this module) draws it
  inside the period loop, only for the periods a vehicle actually runs, and gets the same numbers as this
  reference, which draws a whole block at once with numpy;
* the results depend on the sweep's seed only (the chunk's seed gives the batch key, the vehicle's index in
  its batch the vehicle key), whatever the number of workers.

Construction (all integer arithmetic modulo 2**64; float arithmetic in double, the same operations in the
same order here and in C, libm's ``exp`` and ``log`` for the rare slow path: bit-identical results):

* uniform bits: SplitMix64 (Steele, Lea & Flood 2014; Vigna's ``splitmix64.c``): output ``i`` of seed ``s``
  is ``mix64(s + (i + 1) * GOLDEN)``. A vehicle's key is output ``v`` (its index in the batch) of the batch
  key; its words are outputs of its own key: ``k * 8 + j`` (j = 0..4) give the 10 32-bit words of period
  ``k`` (row ``2j`` the low half, ``2j + 1`` the high half); the slow path of row ``r`` uses outputs
  ``2**63 + (k * 16 + r) * 256 + a`` (attempt ``a`` = 1..255). Two vehicles' words overlap only if their
  keys fall within about 2**21 of each other on the Weyl sequence: odds below 1e-6 for a 2,000-vehicle
  batch.
* normals: the ziggurat of Marsaglia & Tsang (2000) with 256 layers and independent bits for the layer
  (8 bits), the sign (1) and the abscissa (23: float32 resolution, as the float32 normals this replaced),
  with the wedge test and Marsaglia's exact tail beyond ``R``; about 1 % of draws take the slow path.
  After 255 rejected attempts (probability far below 1e-300) the last candidate is returned.

tests/test_batch.py checks this module against a sequential SplitMix64, its moments, tail mass and
distribution function against the normal's, and the C port against it bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

MASK64: Final = (1 << 64) - 1
GOLDEN: Final = 0x9E3779B97F4A7C15
_M1: Final = 0xBF58476D1CE4E5B9
_M2: Final = 0x94D049BB133111EB
#: Rows drawn per vehicle and period (sim.batch.NOISE_ROWS): wheel speeds FL..RR, brake pressures FL..RR,
#: accelerometer, master cylinder.
ROWS: Final = 10
#: SplitMix64 outputs per period (two 32-bit words each; 5 used, 8 reserved).
WORDS_PER_PERIOD: Final = 8
RETRY_BASE: Final = 1 << 63
MAX_ATTEMPTS: Final = 255

LAYERS: Final = 256
#: Right edge of the base layer and the common area of the layers (Marsaglia & Tsang's 256-layer constants).
R: Final = 3.6541528853610088
AREA: Final = 0.00492867323399
_M: Final = float(1 << 23)  # abscissa resolution (23 bits)


@dataclass(frozen=True, slots=True)
class Tables:
    """The ziggurat's tables: ``ki`` (uint32) fast-acceptance bounds, ``wi`` abscissa step, ``fi`` density."""

    ki: np.ndarray
    wi: np.ndarray
    fi: np.ndarray


def _tables() -> Tables:
    """Marsaglia & Tsang's ``zigset`` for 256 layers and 23-bit abscissas (math.exp / log / sqrt: libm)."""
    ki = np.zeros(LAYERS, dtype=np.uint32)
    wi = np.zeros(LAYERS)
    fi = np.zeros(LAYERS)
    dn = tn = R
    q = AREA / math.exp(-0.5 * dn * dn)
    ki[0] = int((dn / q) * _M)
    ki[1] = 0
    wi[0] = q / _M
    wi[LAYERS - 1] = dn / _M
    fi[0] = 1.0
    fi[LAYERS - 1] = math.exp(-0.5 * dn * dn)
    for i in range(LAYERS - 2, 0, -1):
        dn = math.sqrt(-2.0 * math.log(AREA / dn + math.exp(-0.5 * dn * dn)))
        ki[i + 1] = int((dn / tn) * _M)
        tn = dn
        fi[i] = math.exp(-0.5 * dn * dn)
        wi[i] = dn / _M
    return Tables(ki, wi, fi)


TABLES: Final = _tables()


def mix64(z: int) -> int:
    """SplitMix64's output function (Stafford's variant 13) of a 64-bit integer."""
    z = ((z ^ (z >> 30)) * _M1) & MASK64
    z = ((z ^ (z >> 27)) * _M2) & MASK64
    return z ^ (z >> 31)


def splitmix64(seed: int, i: int) -> int:
    """Output ``i`` (from 0) of SplitMix64 seeded with ``seed``: a pure function of both."""
    return mix64((seed + (i + 1) * GOLDEN) & MASK64)


def _mix64_array(z: np.ndarray) -> np.ndarray:
    """:func:`mix64` on a uint64 array (numpy's uint64 arithmetic wraps modulo 2**64)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_M1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_M2)
    return z ^ (z >> np.uint64(31))


def batch_key(seed: int) -> int:
    """The 64-bit key of a batch seeded with ``seed`` (any non-negative int)."""
    return int(np.random.SeedSequence(seed).generate_state(1, np.uint64)[0])


def vehicle_keys(seed: int, n: int) -> np.ndarray:
    """The keys of the vehicles ``0..n-1`` of a batch (uint64 (n,)): SplitMix64 outputs of the batch key."""
    with np.errstate(over="ignore"):
        i = np.arange(1, n + 1, dtype=np.uint64)
        return _mix64_array(np.uint64(batch_key(seed)) + i * np.uint64(GOLDEN))


def _uniform(bits32: int) -> float:
    """A 32-bit word as a uniform in (0, 1): (w + 1/2) / 2**32."""
    return (bits32 + 0.5) * 2.0**-32


def normal_slow(key: int, period: int, row: int, word: int, t: Tables = TABLES) -> float:
    """The normal of ``word`` for (vehicle ``key``, ``period``, ``row``), slow path included (the reference
    the C's abs_batch_noise_normal ports; the fast path alone is what :func:`normals` vectorises)."""
    ki, wi, fi = t.ki, t.wi, t.fi
    base = RETRY_BASE + (period * 16 + row) * 256
    attempt = 0
    while True:
        idx = word & 0xFF
        rabs = word >> 9
        x = rabs * float(wi[idx])
        if (word >> 8) & 1:
            x = -x
        if rabs < int(ki[idx]) or attempt >= MAX_ATTEMPTS:
            return x
        if idx == 0:  # the tail beyond R (Marsaglia 1964): exact
            while attempt < MAX_ATTEMPTS:
                attempt += 1
                z = splitmix64(key, base + attempt)
                xx = -math.log(_uniform(z & 0xFFFFFFFF)) * (1.0 / R)
                yy = -math.log(_uniform(z >> 32))
                if yy + yy > xx * xx:
                    return -(R + xx) if (word >> 8) & 1 else R + xx
            return x
        attempt += 1
        z = splitmix64(key, base + attempt)
        y = float(fi[idx]) + _uniform(z & 0xFFFFFFFF) * (float(fi[idx - 1]) - float(fi[idx]))
        if y < math.exp(-0.5 * x * x):
            return x
        word = z >> 32  # rejected in the wedge: a new candidate from the same draw's other half


def period_words(key: int, period: int) -> list[int]:
    """The 10 32-bit words of one period of vehicle ``key`` (scalar, for tests)."""
    out = []
    for j in range(ROWS // 2):
        z = splitmix64(key, period * WORDS_PER_PERIOD + j)
        out += [z & 0xFFFFFFFF, z >> 32]
    return out


def normals(keys: np.ndarray, k0: int, periods: int, t: Tables = TABLES) -> np.ndarray:
    """Standard normals of the vehicles ``keys`` (uint64 (N,)) for periods ``k0 .. k0+periods-1``:
    ``(N, periods, ROWS)`` float64, equal bit for bit to the C loop's draws."""
    n = keys.shape[0]
    with np.errstate(over="ignore"):
        i = (np.arange(k0, k0 + periods, dtype=np.uint64)[:, None] * np.uint64(WORDS_PER_PERIOD)
             + np.arange(ROWS // 2, dtype=np.uint64)[None, :] + np.uint64(1))
        z = _mix64_array(keys[:, None, None] + i[None, :, :] * np.uint64(GOLDEN))
    words = np.empty((n, periods, ROWS), dtype=np.uint64)
    words[:, :, 0::2] = z & np.uint64(0xFFFFFFFF)
    words[:, :, 1::2] = z >> np.uint64(32)
    idx = (words & np.uint64(0xFF)).astype(np.intp)
    rabs = words >> np.uint64(9)
    x = rabs.astype(np.float64) * t.wi[idx]
    x = np.where((words >> np.uint64(8)) & np.uint64(1), -x, x)
    slow = np.nonzero(rabs >= t.ki[idx].astype(np.uint64))
    if slow[0].shape[0]:
        x[slow] = _slow_path(keys[slow[0]], k0 + slow[1], slow[2], words[slow], t)
    return x


def _slow_path(keys: np.ndarray, period: np.ndarray, row: np.ndarray, words: np.ndarray, t: Tables
               ) -> np.ndarray:
    """:func:`normal_slow` for the draws the fast path rejected, vectorised: all of them step through the
    same attempts at once (a candidate's fast test, else one wedge or tail attempt per pass), with libm's
    exp and log elementwise where the scalar code calls them, until every draw is settled."""
    m = keys.shape[0]
    out = np.zeros(m)
    base = (np.uint64(RETRY_BASE) + (period.astype(np.uint64) * np.uint64(16) + row.astype(np.uint64))
            * np.uint64(256))
    word = words.copy()
    attempt = np.zeros(m, dtype=np.int64)
    cand = np.zeros(m)  # the candidate x of a draw in the tail
    neg = np.zeros(m, dtype=bool)
    in_tail = np.zeros(m, dtype=bool)
    todo = np.arange(m)

    def draw(j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        attempt[j] += 1
        with np.errstate(over="ignore"):
            z = _mix64_array(keys[j] + (base[j] + attempt[j].astype(np.uint64) + np.uint64(1))
                             * np.uint64(GOLDEN))
        return z, ((z & np.uint64(0xFFFFFFFF)).astype(np.float64) + 0.5) * 2.0**-32

    finished = np.zeros(m, dtype=bool)
    while todo.shape[0]:
        # a new candidate: its fast test, else into the tail, else one wedge attempt
        j = todo[~in_tail[todo]]
        w = word[j]
        idx = (w & np.uint64(0xFF)).astype(np.intp)
        rabs = w >> np.uint64(9)
        x = rabs.astype(np.float64) * t.wi[idx]
        sign = ((w >> np.uint64(8)) & np.uint64(1)).astype(bool)
        x = np.where(sign, -x, x)
        settled = (rabs < t.ki[idx].astype(np.uint64)) | (attempt[j] >= MAX_ATTEMPTS)
        out[j[settled]] = x[settled]
        finished[j[settled]] = True
        tail = ~settled & (idx == 0)
        in_tail[j[tail]], cand[j[tail]], neg[j[tail]] = True, x[tail], sign[tail]
        wedge = ~settled & ~tail
        jw, xw, iw = j[wedge], x[wedge], idx[wedge]
        if jw.shape[0]:
            z, u = draw(jw)
            y = t.fi[iw] + u * (t.fi[iw - 1] - t.fi[iw])
            ok = y < np.array([math.exp(v) for v in (-0.5 * xw * xw).tolist()])
            out[jw[ok]] = xw[ok]
            finished[jw[ok]] = True
            word[jw[~ok]] = z[~ok] >> np.uint64(32)  # a new candidate from the draw's other half
        # one tail attempt for every draw in the tail (those that entered it just now included)
        jt = todo[in_tail[todo]]
        spent = jt[attempt[jt] >= MAX_ATTEMPTS]
        out[spent], finished[spent] = cand[spent], True
        jt = jt[attempt[jt] < MAX_ATTEMPTS]
        if jt.shape[0]:
            z, u1 = draw(jt)
            u2 = ((z >> np.uint64(32)).astype(np.float64) + 0.5) * 2.0**-32
            xx = -np.array([math.log(u) for u in u1.tolist()]) * (1.0 / R)
            yy = -np.array([math.log(u) for u in u2.tolist()])
            ok = yy + yy > xx * xx
            out[jt[ok]] = np.where(neg[jt[ok]], -(R + xx[ok]), R + xx[ok])
            finished[jt[ok]] = True
        todo = todo[~finished[todo]]
    return out


def tables_record(layout: tuple[int, tuple[tuple[str, int, str, int], ...]]) -> np.ndarray:
    """The tables as the one-element ``abs_batch_noise_tables_t`` record of ``sim._cbatch.layout()``."""
    size, rows = layout
    kinds: dict[str, Any] = {"d": np.float64, "I": np.uint32}
    dt = np.dtype({"names": [r[0] for r in rows],
                   "formats": [(kinds[k], (count,)) if count > 1 else kinds[k] for _, _, k, count in rows],
                   "offsets": [r[1] for r in rows], "itemsize": size})
    rec = np.zeros(1, dt)
    rec["ki"], rec["wi"], rec["fi"] = TABLES.ki, TABLES.wi, TABLES.fi
    rec["r"], rec["inv_r"] = R, 1.0 / R
    return rec
