"""The road under the car: surfaces as segments along the distance travelled, per side.

A :class:`RoadProfile` holds, for the left wheels (FL, RL) and for the right wheels (FR, RR), a list of
:class:`Segment` s, each a surface from ``start_m`` on.  Distances are measured along the road from
where the **front axle** is at brake onset (the plant's ``distance_m``): a front wheel meets a change
at ``distance_m = start_m``, a rear wheel a wheelbase later (``distance_m = start_m + l_f + l_r``), as on
a real road.  A profile with one surface on both sides is today's uniform road (the paper's case).

Text form (``abs-sim --road``, the scenario's ``road`` key)::

    SIDE          both sides alike
    LEFT|RIGHT    split-mu: left wheels | right wheels
    SIDE = SURFACE[,SURFACE@START_M]...   e.g.  wet_jennite,dry_asphalt@12.5

``SURFACE`` is a built-in name or a ``.toml`` surface file (:func:`plant_sim.tyre.get_surface`).
Examples: ``dry_asphalt``; ``wet_jennite,dry_asphalt@12`` (jennite, dry asphalt from 12 m);
``dry_asphalt|wet_jennite`` (split-mu, jennite under the right wheels).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

from plant_sim.tyre import Surface, SurfaceError, get_surface

LEFT, RIGHT = 0, 1
WHEEL_SIDE = (LEFT, RIGHT, LEFT, RIGHT)  # FL, FR, RL, RR
WHEEL_IS_REAR = (False, False, True, True)


@dataclass(frozen=True, slots=True)
class Segment:
    """``surface`` from ``start_m`` (m along the road, front-axle reference) to the next segment."""

    start_m: float
    surface: Surface


def _check_side(segments: tuple[Segment, ...], side: str) -> None:
    if not segments:
        raise SurfaceError(f"the {side} side of the road has no surface")
    if segments[0].start_m != 0.0:
        raise SurfaceError(f"the {side} side's first surface must start at 0 m, got {segments[0].start_m} m")
    for a, b in itertools.pairwise(segments):
        if not (math.isfinite(b.start_m) and b.start_m > a.start_m):
            raise SurfaceError(
                f"{side} side: segment starts must be finite and increasing, got {a.start_m} m "
                f"then {b.start_m} m"
            )


@dataclass(frozen=True, slots=True)
class RoadProfile:
    """Left and right surfaces along the road (see the module docstring for the reference point)."""

    left: tuple[Segment, ...]
    right: tuple[Segment, ...]

    def __post_init__(self) -> None:
        _check_side(self.left, "left")
        _check_side(self.right, "right")

    @classmethod
    def uniform(cls, surface: Surface) -> RoadProfile:
        seg = (Segment(0.0, surface),)
        return cls(seg, seg)

    @property
    def is_uniform(self) -> bool:
        return len(self.left) == 1 and self.left == self.right

    @property
    def is_split(self) -> bool:
        return self.left != self.right

    @property
    def initial(self) -> Surface:
        """The surface under the front-left wheel at brake onset (names the run, calibrates paper mode)."""
        return self.left[0].surface

    def side(self, side: int) -> tuple[Segment, ...]:
        return self.left if side == LEFT else self.right

    def surface_at(self, side: int, position_m: float) -> Surface:
        """The surface of ``side`` at ``position_m`` along the road (before 0 m: the first one)."""
        segs = self.side(side)
        out = segs[0].surface
        for seg in segs[1:]:
            if position_m >= seg.start_m:
                out = seg.surface
            else:
                break
        return out

    def next_start_m(self, side: int, position_m: float) -> float:
        """Start of the first segment of ``side`` beyond ``position_m`` (inf: none)."""
        for seg in self.side(side):
            if seg.start_m > position_m:
                return seg.start_m
        return math.inf

    @property
    def name(self) -> str:
        """The text form (module docstring), with surface names."""

        def side_text(segs: tuple[Segment, ...]) -> str:
            parts = [segs[0].surface.name]
            parts += [f"{s.surface.name}@{s.start_m:g}" for s in segs[1:]]
            return ",".join(parts)

        left = side_text(self.left)
        return left if not self.is_split else f"{left}|{side_text(self.right)}"

    def surfaces(self) -> tuple[Surface, ...]:
        """Every distinct surface on the road, in order of appearance (left side first)."""
        out: list[Surface] = []
        for seg in (*self.left, *self.right):
            if seg.surface not in out:
                out.append(seg.surface)
        return tuple(out)


class _RoadSyntaxError(SurfaceError):
    """A mistake in the text form itself (not in a surface it names)."""


def _parse_side(text: str, cache: dict[str, Surface]) -> tuple[Segment, ...]:
    segments: list[Segment] = []
    for k, part in enumerate(text.split(",")):
        part = part.strip()
        if not part:
            raise _RoadSyntaxError("empty surface (two commas, or a comma at an end)")
        if "@" in part:
            name, _, at = part.rpartition("@")
            try:
                start = float(at)
            except ValueError:
                raise _RoadSyntaxError(f"'{at}' in '{part}' is not a distance in m") from None
        else:
            if k > 0:
                raise _RoadSyntaxError(f"'{part}': every surface after the first needs @START_M, "
                                       f"e.g. '{part}@10'")
            name, start = part, 0.0
        if k == 0 and start != 0.0:
            raise _RoadSyntaxError(f"'{part}': the first surface of a side starts at 0 m (give it without @)")
        if start < 0.0 or not math.isfinite(start):
            raise _RoadSyntaxError(f"'{part}': the start must be a finite distance >= 0 m")
        name = name.strip()
        if name not in cache:
            cache[name] = get_surface(name)
        segments.append(Segment(start, cache[name]))
    return tuple(segments)


def parse_road(text: str) -> RoadProfile:
    """A :class:`RoadProfile` from its text form; raises :class:`SurfaceError` with a readable message."""
    sides = text.split("|")
    try:
        if len(sides) > 2:
            raise _RoadSyntaxError("at most two sides, LEFT|RIGHT")
        cache: dict[str, Surface] = {}
        left = _parse_side(sides[0], cache)
        right = _parse_side(sides[1], cache) if len(sides) == 2 else left
    except _RoadSyntaxError as exc:  # a surface's own error names its file or the built-ins already
        raise SurfaceError(f"road '{text}': {exc}") from None
    return RoadProfile(left, right)


def map_surface_names(text: str, fn: Callable[[str], str]) -> str:
    """``text`` (the text form) with every surface name or path replaced by ``fn(name)``.

    Used to resolve ``.toml`` surface paths relative to the scenario file that names them.
    """
    sides = []
    for side in text.split("|"):
        parts = []
        for part in side.split(","):
            name, at, start = part.strip().rpartition("@") if "@" in part else (part.strip(), "", "")
            parts.append(f"{fn(name.strip())}{at}{start}")
        sides.append(",".join(parts))
    return "|".join(sides)


def as_profile(road: Surface | RoadProfile) -> RoadProfile:
    return road if isinstance(road, RoadProfile) else RoadProfile.uniform(road)
