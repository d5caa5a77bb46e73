"""Tyre-road friction: longitudinal mu-slip curves (paper eq. 15 and Fig. 5).

The paper takes its curves from a lookup table of measured data (its ref. [19]) that is not
reproduced in the text.  We ship analytic curves fitted to the paper's own stopping distances
(docs/model.md, section "Road surfaces"), and let users add their own surfaces as TOML files,
either analytic (Burckhardt or Magic Formula) or as a lookup table, without touching code.

Slip convention (paper eq. 18): ``slip = (V_x - R_w*omega) / V_x`` in [0, 1] while braking;
0 = free rolling, 1 = locked wheel.  The curves carry no speed dependence because the paper's
distances show none (notes-physics.md 4.2).

Every curve exposes ``mu(slip)`` and ``dmu_dslip(slip)`` (the latter is needed by the wheel
integrator's Jacobian and by the controller's nominal model term f, eq. 25).  They are plain
Python float functions: no numpy on scalars, so the offline loop stays fast.
"""

from __future__ import annotations

import functools
import math
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Final, Protocol

from plant_sim import inputs


class SurfaceError(inputs.InputError):
    """A surface definition is missing, unreadable or physically inconsistent."""


class MuCurve(Protocol):
    """A longitudinal friction curve mu(slip), slip in [0, 1]."""

    def mu(self, slip: float) -> float: ...

    def dmu_dslip(self, slip: float) -> float: ...


@dataclass(frozen=True, slots=True)
class Burckhardt:
    """Burckhardt curve ``mu = c1*(1 - exp(-c2*slip)) - c3*slip`` (Burckhardt 1993).

    Odd-extended to negative slip (driving), which only matters for the integrator when a
    wheel briefly spins faster than the vehicle.
    """

    # Deliberate duplicate: controller.core.params.RoadCalibration writes mu and dmu_dslip again, because
    # the ECU's calibration must not import the plant (tests/test_architecture.py).
    c1: float
    c2: float
    c3: float

    def mu(self, slip: float) -> float:
        if slip >= 0.0:
            return self.c1 * (1.0 - math.exp(-self.c2 * slip)) - self.c3 * slip
        return -(self.c1 * (1.0 - math.exp(self.c2 * slip)) + self.c3 * slip)

    def dmu_dslip(self, slip: float) -> float:
        a = slip if slip >= 0.0 else -slip
        return self.c1 * self.c2 * math.exp(-self.c2 * a) - self.c3

    @property
    def slip_peak(self) -> float:
        """Slip of maximum friction, ``ln(c1*c2/c3)/c2``."""
        return math.log(self.c1 * self.c2 / self.c3) / self.c2

    @classmethod
    def through(cls, slip_peak: float, mu_peak: float, mu_lock: float) -> Burckhardt:
        """The unique Burckhardt curve with its peak ``mu_peak`` at ``slip_peak`` and ``mu(1) = mu_lock``.

        Solved by bisection on c2 (notes-physics.md 4.5), so no scipy is needed at run time.
        """
        if not 0.0 < slip_peak < 1.0:
            raise SurfaceError(f"slip_peak must be in (0, 1), got {slip_peak}")
        if not 0.0 < mu_lock < mu_peak:
            raise SurfaceError(f"need 0 < mu_lock < mu_peak, got mu_lock={mu_lock}, mu_peak={mu_peak}")

        def coeffs(c2: float) -> tuple[float, float, float]:
            e = math.exp(-c2 * slip_peak)
            c1 = mu_peak / (1.0 - e * (1.0 + c2 * slip_peak))
            return c1, c2, c1 * c2 * e

        def lock_error(c2: float) -> float:
            c1, _, c3 = coeffs(c2)
            return c1 * (1.0 - math.exp(-c2)) - c3 - mu_lock

        # mu(1) falls monotonically from ~mu_peak (c2 -> large) ... search a bracket on c2*slip_peak.
        lo, hi = 1.0001 / slip_peak, 60.0 / slip_peak
        f_lo, f_hi = lock_error(lo), lock_error(hi)
        if f_lo * f_hi > 0.0:
            raise SurfaceError(
                f"no Burckhardt curve peaks at slip {slip_peak} with mu {mu_peak} and locks at {mu_lock}"
            )
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            f_mid = lock_error(mid)
            if f_mid * f_lo > 0.0:
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        return cls(*coeffs(0.5 * (lo + hi)))


@dataclass(frozen=True, slots=True)
class MagicFormula:
    """Pacejka Magic Formula ``mu = D*sin(C*atan(B*s - E*(B*s - atan(B*s))))``."""

    B: float
    C: float
    D: float
    E: float = 0.0

    def mu(self, slip: float) -> float:
        bs = self.B * slip
        return self.D * math.sin(self.C * math.atan(bs - self.E * (bs - math.atan(bs))))

    def dmu_dslip(self, slip: float) -> float:
        bs = self.B * slip
        inner = bs - self.E * (bs - math.atan(bs))
        d_inner = self.B * (1.0 - self.E + self.E / (1.0 + bs * bs))
        return self.D * math.cos(self.C * math.atan(inner)) * self.C * d_inner / (1.0 + inner * inner)


@dataclass(frozen=True, slots=True)
class LookupTable:
    """Piecewise-linear mu(slip) through measured points (the paper's Fig. 7 "lookup table")."""

    slip: tuple[float, ...]
    mu_values: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.slip) != len(self.mu_values) or len(self.slip) < 2:
            raise SurfaceError("a lookup table needs >= 2 points and equally long slip and mu lists")
        if any(b <= a for a, b in zip(self.slip, self.slip[1:], strict=False)):
            raise SurfaceError("lookup-table slip values must be strictly increasing")
        if self.slip[0] > 0.0 or self.slip[-1] < 1.0:
            raise SurfaceError("lookup-table slip values must cover [0, 1]")

    def _segment(self, slip: float) -> int:
        xs = self.slip
        lo, hi = 0, len(xs) - 2
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if xs[mid] <= slip:
                lo = mid
            else:
                hi = mid - 1
        return lo

    def mu(self, slip: float) -> float:
        sign = 1.0
        if slip < 0.0:
            sign, slip = -1.0, -slip
        slip = min(slip, self.slip[-1])
        i = self._segment(slip)
        x0, x1 = self.slip[i], self.slip[i + 1]
        y0, y1 = self.mu_values[i], self.mu_values[i + 1]
        return sign * (y0 + (y1 - y0) * (slip - x0) / (x1 - x0))

    def dmu_dslip(self, slip: float) -> float:
        slip = min(abs(slip), self.slip[-1])
        i = self._segment(slip)
        return (self.mu_values[i + 1] - self.mu_values[i]) / (self.slip[i + 1] - self.slip[i])


@dataclass(frozen=True, slots=True)
class Surface:
    """A named road surface: its mu-slip curve and the slip at which friction peaks.

    ``slip_peak`` is what the paper uses as the desired slip lambda_d (0.2 / 0.1 / 0.05).
    """

    name: str
    curve: MuCurve
    slip_peak: float
    description: str = ""
    source: str = ""
    extra: dict[str, object] = field(default_factory=dict, compare=False)

    @property
    def mu_peak(self) -> float:
        return self.curve.mu(self.slip_peak)

    @property
    def mu_lock(self) -> float:
        return self.curve.mu(1.0)


def _peak_of(curve: MuCurve) -> float:
    """Numerical argmax of mu on [0, 1] (grid then golden-section refinement)."""
    n = 2000
    best_i = max(range(n + 1), key=lambda i: curve.mu(i / n))
    a, b = max(0.0, (best_i - 1) / n), min(1.0, (best_i + 1) / n)
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(80):
        c, d = b - g * (b - a), a + g * (b - a)
        if curve.mu(c) > curve.mu(d):
            b = d
        else:
            a = c
    return 0.5 * (a + b)


def surface_from_dict(data: dict[str, object], origin: str = "<dict>") -> Surface:
    """Build a :class:`Surface` from a parsed TOML table (see ``plant_sim/surfaces/*.toml``).

    The keys are checked by the schema in :mod:`plant_sim.inputs` (types, finiteness, ranges, unknown
    keys), the built curve by :func:`check_surface`; both raise :class:`SurfaceError` naming ``origin``.
    """
    try:
        spec, extra = inputs.surface_spec(data, origin)
    except inputs.InputError as exc:
        raise SurfaceError(str(exc)) from None
    curve: MuCurve
    if isinstance(spec, inputs.BurckhardtSurface):
        if spec.c1 is not None and spec.c2 is not None and spec.c3 is not None:
            curve = Burckhardt(spec.c1, spec.c2, spec.c3)
        else:
            assert spec.slip_peak is not None and spec.mu_peak is not None and spec.mu_lock is not None
            try:
                curve = Burckhardt.through(spec.slip_peak, spec.mu_peak, spec.mu_lock)
            except SurfaceError as exc:
                raise SurfaceError(f"{origin}: {exc}") from None
    elif isinstance(spec, inputs.MagicFormulaSurface):
        curve = MagicFormula(spec.B, spec.C, spec.D, spec.E)
    else:
        assert isinstance(spec, inputs.TableSurface)
        curve = LookupTable(tuple(spec.slip), tuple(spec.mu))
    slip_peak = spec.slip_peak if spec.slip_peak is not None else _peak_of(curve)
    surface = Surface(name=spec.name, curve=curve, slip_peak=slip_peak, description=spec.description,
                      source=spec.source, extra=extra)
    check_surface(surface, origin)
    return surface


#: A saturating curve's target slip must reach this fraction of the saturated friction (check_surface).
SATURATED_TARGET_FRACTION: Final = 0.99


def check_surface(surface: Surface, origin: str = "<surface>") -> None:
    """Refuse a curve the plant or the ECU cannot use; :class:`SurfaceError` names ``origin``.

    On ``CHECK_POINTS + 1`` slips over [0, 1]: mu and its slope finite, ``0 <= mu <= MU_MAX`` (a negative
    friction would push the car forward while it brakes), mu(1) > 0 (a locked wheel still brakes).  The
    target slip lies inside (0, 1) with ``mu_lock < mu_peak`` there, so that the ECU's nominal Burckhardt
    curve exists (:meth:`Burckhardt.through`); a saturating Burckhardt curve (``c3 = 0``, no peak) needs
    instead ``mu(slip_peak) >= SATURATED_TARGET_FRACTION * mu(1)`` (its target on the plateau).
    """
    curve = surface.curve
    n = inputs.CHECK_POINTS
    for i in range(n + 1):
        s = i / n
        mu, slope = curve.mu(s), curve.dmu_dslip(s)
        if not (math.isfinite(mu) and math.isfinite(slope)):
            raise SurfaceError(f"{origin}: friction is not finite at slip {s:g} (mu = {mu!r}, "
                               f"dmu/dslip = {slope!r}): expected a finite curve on [0, 1]")
        if mu < 0.0:
            raise SurfaceError(f"{origin}: friction mu({s:g}) = {mu:.4g} is negative: the tyre would push "
                               f"the car forward while braking (expected 0 <= mu <= {inputs.MU_MAX:g} "
                               "on [0, 1])")
        if mu > inputs.MU_MAX:
            raise SurfaceError(f"{origin}: friction mu({s:g}) = {mu:.4g} is above {inputs.MU_MAX:g} "
                               f"(expected 0 <= mu <= {inputs.MU_MAX:g} on [0, 1])")
    if not curve.mu(1.0) > 0.0:
        raise SurfaceError(f"{origin}: friction must be positive on (0, 1] (mu(1) = {curve.mu(1.0):.4g}, "
                           "a locked wheel still brakes)")
    peak = surface.slip_peak
    if not 0.0 < peak < 0.999:
        raise SurfaceError(f"{origin}: the friction peak is at slip {peak:.4g}: expected a curve that peaks "
                           "inside 0 < slip < 1 (the ABS target slip)")
    mu_peak, mu_lock = surface.mu_peak, surface.mu_lock
    if isinstance(curve, Burckhardt) and curve.c3 == 0.0:
        # Saturating curve (Burckhardt's ice): friction rises to c1 and stays, there is no peak above the
        # locked wheel.  The ECU calibrates from the coefficients themselves, so the only requirement is
        # that the chosen target slip sits on the plateau, not on the rising flank (braking force lost).
        if not mu_peak >= SATURATED_TARGET_FRACTION * mu_lock:
            raise SurfaceError(f"{origin}: the curve saturates (c3 = 0) and mu at slip_peak {peak:g} "
                               f"({mu_peak:.4g}) is below {SATURATED_TARGET_FRACTION:g} of the saturated "
                               f"friction {mu_lock:.4g}: give a slip_peak on the plateau")
    elif not mu_lock < mu_peak:
        raise SurfaceError(f"{origin}: mu at slip_peak {peak:g} ({mu_peak:.4g}) must be above the "
                           f"locked-wheel friction mu(1) = {mu_lock:.4g}")
    if not isinstance(curve, Burckhardt):
        try:
            Burckhardt.through(peak, mu_peak, mu_lock)  # the ECU's calibration of this surface
        except SurfaceError as exc:
            raise SurfaceError(f"{origin}: no ECU calibration for this curve: {exc}") from None


def load_surface_file(path: str | Path) -> Surface:
    """Load one surface from a TOML file; raises :class:`SurfaceError` with a readable message."""
    try:
        data = inputs.read_toml(path, "surface")
    except inputs.InputError as exc:
        raise SurfaceError(str(exc)) from None
    return surface_from_dict(data, origin=str(path))


def builtin_surfaces() -> dict[str, Surface]:
    """The shipped surfaces: the paper's three, and snow, ice, wet_cobblestone (Burckhardt's table).

    Parsed and checked once per version of the files (they are re-read when one changes, e.g. after
    ``python -m bench.calibrate_surfaces --write``); the returned dict is the caller's own.
    """
    folder = resources.files("plant_sim") / "surfaces"
    entries = sorted((e for e in folder.iterdir() if e.name.endswith(".toml")), key=lambda e: e.name)
    stamp = tuple((e.name, _mtime_ns(e)) for e in entries)
    return dict(_load_builtin(stamp))


def _mtime_ns(entry: object) -> int:
    try:
        return os.stat(str(entry)).st_mtime_ns
    except OSError:  # not a plain file (a zipped package, which cannot change)
        return -1


@functools.lru_cache(maxsize=4)
def _load_builtin(stamp: tuple[tuple[str, int], ...]) -> dict[str, Surface]:
    out: dict[str, Surface] = {}
    folder = resources.files("plant_sim") / "surfaces"
    for name, _ in stamp:
        data = tomllib.loads((folder / name).read_text(encoding="utf-8"))
        surface = surface_from_dict(data, origin=f"plant_sim/surfaces/{name}")
        out[surface.name] = surface
    return out


def get_surface(name_or_path: str) -> Surface:
    """A built-in surface by name, or a user surface from a ``.toml`` path."""
    if name_or_path.endswith(".toml"):
        return load_surface_file(name_or_path)
    surfaces = builtin_surfaces()
    if name_or_path not in surfaces:
        known = ", ".join(sorted(surfaces))
        raise SurfaceError(f"unknown road '{name_or_path}' (built-in: {known}; or give a .toml file)")
    return surfaces[name_or_path]
