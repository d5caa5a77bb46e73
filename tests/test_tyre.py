"""mu-slip curves: peaks where the paper puts them, user surfaces, clear errors."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant_sim.tyre import (
    Burckhardt,
    LookupTable,
    MagicFormula,
    SurfaceError,
    _peak_of,
    builtin_surfaces,
    get_surface,
    load_surface_file,
)

PAPER_PEAKS = {"dry_asphalt": 0.20, "wet_asphalt": 0.10, "wet_jennite": 0.05}


@pytest.mark.parametrize("road", sorted(PAPER_PEAKS))
def test_builtin_curves_peak_at_paper_slip(road: str) -> None:
    s = get_surface(road)
    assert s.slip_peak == pytest.approx(PAPER_PEAKS[road])
    # numerical argmax of the curve itself, not the declared value
    assert _peak_of(s.curve) == pytest.approx(PAPER_PEAKS[road], abs=1e-4)
    assert s.curve.dmu_dslip(PAPER_PEAKS[road]) == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < s.mu_lock < s.mu_peak


def test_friction_ordering_matches_paper() -> None:
    s = builtin_surfaces()
    assert s["dry_asphalt"].mu_peak > s["wet_asphalt"].mu_peak > s["wet_jennite"].mu_peak
    assert s["dry_asphalt"].mu_lock > s["wet_asphalt"].mu_lock > s["wet_jennite"].mu_lock


@settings(deadline=None)  # a pure function, but a loaded 2-core machine stalls it past the 200 ms default
@given(st.floats(0.02, 0.5), st.floats(0.2, 1.3), st.floats(0.5, 0.95))
def test_burckhardt_through_hits_all_three_constraints(
    slip_peak: float, mu_peak: float, ratio: float
) -> None:
    try:
        c = Burckhardt.through(slip_peak, mu_peak, ratio * mu_peak)
    except SurfaceError:
        return  # not every triple has a Burckhardt curve; refusing is the documented behaviour
    assert c.slip_peak == pytest.approx(slip_peak, rel=1e-6)
    assert c.mu(slip_peak) == pytest.approx(mu_peak, rel=1e-6)
    assert c.mu(1.0) == pytest.approx(ratio * mu_peak, rel=1e-6)


@pytest.mark.parametrize(
    "curve",
    [
        Burckhardt(1.0, 23.0, 0.25),
        MagicFormula(9.0, 1.5, 0.97, 0.1),
        LookupTable((0.0, 0.1, 0.2, 1.0), (0.0, 0.8, 0.9, 0.7)),
    ],
)
def test_slope_matches_finite_difference(curve: object) -> None:
    for s in (0.013, 0.07, 0.15, 0.33, 0.8):
        h = 1e-6
        fd = (curve.mu(s + h) - curve.mu(s - h)) / (2 * h)  # type: ignore[attr-defined]
        assert curve.dmu_dslip(s) == pytest.approx(fd, rel=1e-4, abs=1e-6)  # type: ignore[attr-defined]


def test_user_surface_analytic_and_table(tmp_path: Path) -> None:
    a = tmp_path / "ice.toml"
    a.write_text('name = "ice"\nmodel = "burckhardt"\nslip_peak = 0.03\nmu_peak = 0.1\nmu_lock = 0.07\n')
    s = get_surface(str(a))
    assert s.name == "ice" and s.slip_peak == pytest.approx(0.03)
    b = tmp_path / "gravel.toml"
    b.write_text(
        'name = "gravel"\nmodel = "table"\nslip = [0.0, 0.1, 0.3, 1.0]\nmu = [0.0, 0.5, 0.6, 0.55]\n'
    )
    t = load_surface_file(b)
    assert t.slip_peak == pytest.approx(0.3, abs=1e-3)  # argmax found when not declared
    assert t.curve.mu(0.05) == pytest.approx(0.25)
    m = tmp_path / "mf.toml"
    m.write_text('name = "mf"\nmodel = "magic_formula"\nB = 9.025\nC = 1.4751\nD = 0.967\n')
    assert get_surface(str(m)).mu_lock == pytest.approx(0.807, abs=2e-3)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('name = "x"\nmodel = "burckhardt"\nslip_peak = 0.2\nmu_peak = 0.5\n', "needs key 'mu_lock'"),
        ('name = "x"\nmodel = "spline"\n', "unknown model"),
        ('name = "x"\nmodel = "table"\nslip = [0.0, 0.5]\nmu = [0.0, 0.5]\n', "cover [0, 1]"),
        (
            'name = "x"\nmodel = "burckhardt"\nslip_peak = 0.2\nmu_peak = 0.5\nmu_lock = 0.6\n',
            "mu_lock < mu_peak",
        ),
        ("not toml at all ===", "cannot read"),
    ],
)
def test_bad_surface_files_give_clear_errors(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(SurfaceError, match=message.replace("[", r"\[").replace("]", r"\]")):
        get_surface(str(p))


def test_unknown_road_lists_the_builtins() -> None:
    known = "dry_asphalt, ice, snow, wet_asphalt, wet_cobblestone, wet_jennite"
    with pytest.raises(SurfaceError, match=known):
        get_surface("moon_dust")


def test_curves_are_odd_for_negative_slip() -> None:
    c = get_surface("dry_asphalt").curve
    assert c.mu(-0.1) == pytest.approx(-c.mu(0.1))
    assert math.isfinite(c.dmu_dslip(-0.1))


def test_saturating_curve_needs_its_target_on_the_plateau(tmp_path: Path) -> None:
    """c3 = 0 (Burckhardt's ice) has no peak above mu(1): accepted with a target on the plateau only."""
    assert get_surface("ice").mu_peak >= 0.99 * get_surface("ice").mu_lock
    p = tmp_path / "flank.toml"
    p.write_text('name = "x"\nmodel = "burckhardt"\nc1 = 0.05\nc2 = 306.39\nc3 = 0.0\nslip_peak = 0.005\n')
    with pytest.raises(SurfaceError, match="saturates"):
        get_surface(str(p))
