"""The paper's Table 2, rebuilt from its text (notes-physics.md section 2).

The text gives, per case, the distance reduction in metres and in percent; the distances follow as
``d_without = delta/p`` and ``d_with = d_without - delta``.  Braking-time reductions are only
given as per-road averages.
"""

from __future__ import annotations

ROADS = ("dry_asphalt", "wet_asphalt", "wet_jennite")
SPEEDS_MPS = (10.0, 20.0, 30.0)

# (road, v0) -> (distance without controller m, distance with controller m, reduction %)
DISTANCES: dict[tuple[str, float], tuple[float, float, float]] = {
    ("dry_asphalt", 10.0): (6.3, 5.3, 15.9),
    ("dry_asphalt", 20.0): (25.1, 20.8, 17.1),
    ("dry_asphalt", 30.0): (56.2, 46.3, 17.6),
    ("wet_asphalt", 10.0): (7.8, 6.4, 17.9),
    ("wet_asphalt", 20.0): (31.0, 25.3, 18.4),
    ("wet_asphalt", 30.0): (69.5, 56.5, 18.7),
    ("wet_jennite", 10.0): (20.5, 14.2, 30.7),
    ("wet_jennite", 20.0): (81.2, 56.2, 30.8),
    ("wet_jennite", 30.0): (182.4, 127.5, 30.1),
}

# Average braking-time reduction per road, %.
TIME_REDUCTION_PERCENT: dict[str, float] = {"dry_asphalt": 16.6, "wet_asphalt": 18.5, "wet_jennite": 31.3}
