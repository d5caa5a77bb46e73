"""The Monte Carlo batch (plant_sim.batch, sim.batch) against the scalar model run by run, on both backends.

The batch exists twice: the numpy reference (plant_sim.batch, sim.batch._period, sim.batch_noise) and its C
port (plant_sim/c/abs_batch_plant.c, sim/c/abs_batch_loop.c, sim/c/abs_batch_noise.c, run by sim._cbatch).
The tests parametrised with ``batch_backend`` run the same checks on both; the parity tests compare them word
for word with libm's exp in the reference (the one difference between them: numpy's np.exp, see
plant_sim.batch.EXP).
"""

from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controller.core import backend
from controller.core.params import ControllerParams, Road
from plant_sim import batch as plant_batch
from plant_sim.batch import BatchPlant, burckhardt_mu_and_slope
from plant_sim.params import PlantParams, StackUncertainty
from plant_sim.plant import Plant, PlantCommand
from plant_sim.tyre import get_surface
from sim import batch, batch_noise
from sim.offline import RunConfig, road_calibration, run

ROOT = Path(__file__).resolve().parents[1]
NEED_C = pytest.mark.skipif(not batch.available(), reason=batch.unavailable_reason())
BACKENDS = [pytest.param("numpy"), pytest.param("c", marks=NEED_C)]


@pytest.fixture(params=BACKENDS)
def batch_backend(request: pytest.FixtureRequest) -> str:
    """Each backend of the batch: the numpy reference and the C port."""
    return str(request.param)


def _libm_exp(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    """libm's exp (math.exp, what the C port calls) elementwise, in place of np.exp."""
    out[...] = np.reshape([math.exp(v) for v in x.ravel().tolist()], x.shape)
    return out


@pytest.mark.parametrize("road", ["dry_asphalt", "wet_asphalt", "wet_jennite"])
def test_batch_equals_scalar_run_by_run(road: str, batch_backend: str) -> None:
    """Same gammas, noise-free, ideal sensing: distances within 1e-9 relative, times and slip RMS equal."""
    rng = np.random.default_rng(7)
    n = 3
    v0 = rng.uniform(6.0, 14.0, n)
    g1 = rng.uniform(-1.0, 1.0, (4, n))
    g2 = rng.uniform(-1.0, 1.0, (4, n))
    g1[:, 0] = (1.0, -1.0, 1.0, -1.0)  # one vehicle at the corners of the uncertainty box
    g2[:, 0] = (-1.0, -1.0, 1.0, 1.0)
    surface = get_surface(road)
    res = batch.run_batch(surface, v0, g1, g2, backend_name=batch_backend)
    assert res.backend == batch_backend
    for j in range(n):
        unc = StackUncertainty(tuple(g1[:, j]), tuple(g2[:, j]))  # type: ignore[arg-type]
        ref = run(RunConfig(surface, float(v0[j]), plant=PlantParams(uncertainty=unc)))
        assert res.stopped[j] and ref.stopped
        assert res.stop_distance_m[j] == pytest.approx(ref.stop_distance_m, rel=1e-9)
        assert res.stop_time_s[j] == pytest.approx(ref.stop_time_s, rel=1e-9)
        np.testing.assert_allclose(res.slip_rms[:, j], ref.slip_rms, rtol=1e-6, atol=1e-9)


def test_vehicle_spread_equals_scalar_plants_run_by_run(batch_backend: str) -> None:
    """Per-vehicle mass, CG height and position, supply pressure and tyre scale in one batch == sim.offline
    with each vehicle's own PlantParams and scaled road (the ECU nominal in both)."""
    surface = get_surface("wet_asphalt")
    mass = np.array([1250.0, 1500.0, 1800.0])
    h_cg = np.array([0.45, 0.55, 0.70])
    l_front = np.array([1.0, 1.2, 1.45])
    supply = np.array([5.0e5, 6.0e5, 7.5e5])
    mu_scale = np.array([0.85, 1.0, 1.1])
    v0 = np.array([12.0, 10.0, 14.0])
    ecu = ControllerParams().for_road(road_calibration(surface))
    spread = plant_batch.VehicleSpread(mass, h_cg, l_front, supply, mu_scale)
    res = batch.run_batch(surface, v0, ecu=ecu, spread=spread, backend_name=batch_backend)
    base = PlantParams()
    for j in range(3):
        c = surface.curve
        road = replace(surface, curve=type(c)(c.c1 * mu_scale[j], c.c2, c.c3 * mu_scale[j]))  # type: ignore[call-arg]
        vehicle = replace(base.vehicle, mass_kg=mass[j], h_cg_m=h_cg[j], l_front_m=l_front[j],
                          l_rear_m=base.vehicle.wheelbase_m - l_front[j])
        pp = replace(base, vehicle=vehicle, valve=replace(base.valve, supply_pressure_pa=supply[j]))
        ref = run(RunConfig(road, float(v0[j]), plant=pp, ecu=ecu))
        assert res.stopped[j] and ref.stopped
        assert res.stop_distance_m[j] == pytest.approx(ref.stop_distance_m, rel=1e-9)
        assert res.stop_time_s[j] == pytest.approx(ref.stop_time_s, rel=1e-9)
        np.testing.assert_allclose(res.slip_rms[:, j], ref.slip_rms, rtol=1e-6, atol=1e-9)
    assert len(set(np.round(res.stop_distance_m, 3))) == 3  # the parameters act


def test_vehicle_spread_rejects_bad_arrays() -> None:
    surface = get_surface("dry_asphalt")
    with pytest.raises(ValueError, match="mass_kg must have shape"):
        BatchPlant(PlantParams(), surface, np.ones(3), np.zeros((4, 3)), np.zeros((4, 3)),
                   spread=plant_batch.VehicleSpread(mass_kg=np.ones(2)))
    with pytest.raises(ValueError, match="supply_pressure_pa must be finite and positive"):
        BatchPlant(PlantParams(), surface, np.ones(3), np.zeros((4, 3)), np.zeros((4, 3)),
                   spread=plant_batch.VehicleSpread(supply_pressure_pa=np.array([1e5, 0.0, 1e5])))


def _plant(batch_backend: str, *args: object) -> BatchPlant | batch.CPlant:
    bp = BatchPlant(*args)  # type: ignore[arg-type]
    return batch.CPlant(bp) if batch_backend == "c" else bp


def test_plant_step_equals_scalar_plant_with_pass_through_and_lock(batch_backend: str) -> None:
    """Open loop, mixed commands including pass-through (which locks the wheels): state equal each period."""
    surface = get_surface("wet_asphalt")
    pp = PlantParams(uncertainty=StackUncertainty((0.5, -0.5, 1.0, 0.0), (1.0, 0.0, -1.0, 0.3)))
    scalar = Plant(pp, surface, 12.0)
    g1 = np.array(pp.uncertainty.gamma1)[:, None]
    g2 = np.array(pp.uncertainty.gamma2)[:, None]
    bp = _plant(batch_backend, pp, surface, np.array([12.0]), g1, g2)
    cmd = PlantCommand(voltage_v=[300.0, -200.0, 50.0, 0.0], modulate=[True, True, True, False])
    volts = np.array(cmd.voltage_v)[:, None]
    mod = np.array(cmd.modulate)[:, None]
    for _ in range(400):
        scalar.step(cmd)
        bp.step(volts, mod)
        np.testing.assert_allclose(
            bp.wheel_speed_radps[:, 0], scalar.wheel_speed_radps, rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(bp.brake_pressure_pa[:, 0], scalar.brake_pressure_pa, rtol=1e-12)
        assert bp.speed_mps[0] == pytest.approx(scalar.speed_mps, rel=1e-12)
    assert scalar.wheel_speed_radps[3] == 0.0 and bp.wheel_speed_radps[3, 0] == 0.0  # locked rear wheel


def test_tyre_curve_arrays_equal_the_scalar_curve() -> None:
    """The batch plant's vectorised Burckhardt mu and slope equal the scalar curve's."""
    rng = np.random.default_rng(3)
    slip = rng.uniform(-0.2, 1.0, 500)
    curve = get_surface("wet_jennite").curve
    mu, slope = burckhardt_mu_and_slope(curve, slip)  # type: ignore[arg-type]
    for i in range(slip.shape[0]):
        assert mu[i] == pytest.approx(curve.mu(float(slip[i])), rel=1e-13, abs=1e-15)
        assert slope[i] == pytest.approx(curve.dmu_dslip(float(slip[i])), rel=1e-13, abs=1e-13)


def _batch_inputs(rng: np.random.Generator, n: int, k: int) -> tuple[np.ndarray, ...]:
    """Plausible ideal-sensing inputs of N vehicles braking, with implausible values sprinkled in."""
    v = rng.uniform(0.0, 35.0, n) * (1.0 - 0.001 * k)
    w = (v * (1.0 - rng.uniform(-0.05, 0.6, (4, n)))) / 0.3
    pb = rng.uniform(0.0, 120e5, (4, n))
    w[rng.random((4, n)) < 0.01] = np.nan
    pb[rng.random((4, n)) < 0.01] = np.inf
    ax = rng.uniform(-12.0, 1.0, n)
    mc = np.full(n, 150e5 if k > 2 else 0.0)
    return w, pb, ax, mc, mc > 2e5, v, rng.uniform(-30.0, 30.0, (4, n))


@pytest.mark.skipif(not backend.available("c"), reason=backend.unavailable_reason("c"))
def test_c_batch_step_equals_the_scalar_python_core_bit_for_bit() -> None:
    """One step_batch call over N structs == the Python core stepped per vehicle (commands, every period),
    across a compaction of the vehicle set."""
    rng = np.random.default_rng(11)
    p = replace(ControllerParams().for_road(Road.WET_ASPHALT), ideal_sensing=True)
    n = 40
    c_ctl = batch.BatchController(p, n, core_backend="c")
    py_ctl = batch.BatchController(p, n, core_backend="python")
    modulated = commanded = 0
    for k in range(300):
        args = _batch_inputs(rng, c_ctl.n, k)
        vc, mc_ = c_ctl.step(*args)
        vp, mp = py_ctl.step(*args)
        np.testing.assert_array_equal(vc, vp)
        np.testing.assert_array_equal(mc_, mp)
        modulated += int(mc_.sum())
        commanded += int(np.count_nonzero(vc))
        if k == 150:
            keep = np.nonzero(rng.random(n) < 0.6)[0]
            c_ctl.keep(keep)
            py_ctl.keep(keep)
    assert c_ctl.n == py_ctl.n < n
    assert modulated > 1000 and commanded > 1000  # the law ran, not only the pass-through


def test_struct_dtype_is_the_c_layout() -> None:
    if not backend.available("c"):
        pytest.skip(backend.unavailable_reason("c"))
    core = backend.core("c")
    for kind, cls in (("state", core.State), ("inputs", core.Inputs), ("outputs", core.Outputs)):
        dt = batch.struct_dtype(core, kind)
        assert dt.itemsize == core.module.layout()[kind][0]  # type: ignore[union-attr]
        assert set(dt.names or ()) == {n for n in dir(cls()) if not n.startswith("_")}


def test_noise_and_robustness_figures_are_reproducible_and_finite(batch_backend: str) -> None:
    """With noise the result depends only on the seed; eq. 33 holds for the nominal stack."""
    surface = get_surface("dry_asphalt")
    v0 = np.array([8.0, 10.0, 12.0, 9.0])
    noise = np.array([0.0, 0.5, 1.0, 1.0])
    a = batch.run_batch(surface, v0, noise_scale=noise, seed=5, backend_name=batch_backend)
    b = batch.run_batch(surface, v0, noise_scale=noise, seed=5, backend_name=batch_backend)
    c = batch.run_batch(surface, v0, noise_scale=noise, seed=6, backend_name=batch_backend)
    np.testing.assert_array_equal(a.stop_distance_m, b.stop_distance_m)
    assert not np.array_equal(a.stop_distance_m[1:], c.stop_distance_m[1:])  # the noise does act
    assert a.stop_distance_m[0] == c.stop_distance_m[0]  # noise_scale 0: no noise
    assert np.all(np.isfinite(a.stop_distance_m)) and np.all(a.stopped)
    assert np.all(np.isfinite(a.slip_rms))
    nominal = batch.run_batch(surface, v0[:1], backend_name=batch_backend)
    assert nominal.robust_held[0] and math.isfinite(nominal.robust_margin_per_s2[0])


FIELDS = ("stop_distance_m", "stop_time_s", "stopped", "slip_rms", "robust_margin_per_s2", "peak_voltage_v",
          "longest_lock_s")


@NEED_C
@pytest.mark.parametrize("road", ["dry_asphalt", "wet_jennite"])
def test_c_loop_equals_numpy_reference_bit_for_bit(road: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The C loop (plant, noise, core, figures) == the numpy reference with libm's exp, every figure of every
    vehicle, with noise, stack errors at the corners, per-vehicle plant parameters, a locking vehicle and
    compactions along the way."""
    rng = np.random.default_rng(21)
    n = 40
    v0 = rng.uniform(6.0, 22.0, n)
    g1, g2 = rng.uniform(-1.0, 1.0, (4, n)), rng.uniform(-1.0, 1.0, (4, n))
    g1[:, 0], g2[:, 0] = 1.0, -1.0
    scale = rng.uniform(0.0, 2.0, n)
    scale[1] = 0.0
    ecu = ControllerParams().for_road(road_calibration(get_surface(road)))
    ecu = replace(ecu, voltage_min_v=-60.0) if road == "dry_asphalt" else ecu  # too little release: locks
    spread = plant_batch.VehicleSpread(rng.uniform(1200.0, 1800.0, n), rng.uniform(0.4, 0.7, n),
                                       rng.uniform(1.0, 1.5, n), rng.uniform(4e5, 8e5, n),
                                       rng.uniform(0.8, 1.2, n))
    kw = {"noise_scale": scale, "seed": 3, "ecu": ecu, "spread": spread}
    c = batch.run_batch(get_surface(road), v0, g1, g2, backend_name="c", **kw)  # type: ignore[arg-type]
    monkeypatch.setattr(plant_batch, "EXP", _libm_exp)
    ref = batch.run_batch(get_surface(road), v0, g1, g2, backend_name="numpy", **kw)  # type: ignore[arg-type]
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(c, name), getattr(ref, name), err_msg=name)
    assert c.periods == ref.periods
    assert np.all(c.stopped) and np.isfinite(c.robust_margin_per_s2).sum() > n // 2
    if road == "dry_asphalt":
        assert np.any(c.longest_lock_s > 0.0)  # the lock bookkeeping ran


@NEED_C
def test_c_plant_equals_numpy_plant_bit_for_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    """Open loop, random commands with pass-through, stack errors, locks and stops: every state word equal."""
    monkeypatch.setattr(plant_batch, "EXP", _libm_exp)
    rng = np.random.default_rng(5)
    n = 24
    args = (PlantParams(), get_surface("wet_jennite"), rng.uniform(0.3, 4.0, n), rng.uniform(-1, 1, (4, n)),
            rng.uniform(-1, 1, (4, n)))
    ref, c = BatchPlant(*args), batch.CPlant(BatchPlant(*args))
    stops = 0
    for _ in range(300):
        volts = rng.uniform(-400.0, 400.0, (4, n))
        mod = rng.random((4, n)) < 0.8
        running = ~ref.stopped
        ref.step(volts, mod)
        c.step(volts, mod)
        for name in (*batch._PLANT_ARRAYS, "stopped"):  # a stopped vehicle's state no longer counts
            np.testing.assert_array_equal(getattr(c, name)[..., running], getattr(ref, name)[..., running],
                                          err_msg=name)
        stops += int(np.sum(ref.stopped & running))
    assert c.time_s == ref.time_s
    assert stops > 3 and np.any(ref.wheel_speed_radps == 0.0)


def test_backend_selection_and_report(monkeypatch: pytest.MonkeyPatch) -> None:
    """ABS_BATCH_BACKEND picks the backend; a bad name is refused; BACKEND says which one and why."""
    assert batch.BACKEND in ("c", "numpy") and batch.BACKEND_REASON
    assert batch.resolve_backend("numpy") == "numpy"
    monkeypatch.setenv(batch.BACKEND_ENV, "numpy")
    assert batch.resolve_backend() == "numpy"
    monkeypatch.setenv(batch.BACKEND_ENV, "fortran")
    with pytest.raises(ValueError, match="batch backend must be one of"):
        batch.resolve_backend()
    monkeypatch.setenv(batch.BACKEND_ENV, "auto")
    monkeypatch.setenv(backend.BACKEND_ENV, "python")  # the Python core forced (tools/mutants.py): numpy loop
    assert batch.resolve_backend() == "numpy"
    if not batch.available():
        with pytest.raises(RuntimeError):
            batch.resolve_backend("c")


@NEED_C
def test_built_extension_is_from_these_sources() -> None:
    import sim._cbatch as ext

    assert batch.c_sources_hash() == ext.SOURCE_HASH


def test_batch_c_is_warning_free_c99() -> None:
    """The plant and loop C (not the CPython glue) compile as C99 with the board's warning set as errors."""
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("no gcc")
    for src in ("plant_sim/c/abs_batch_plant.c", "sim/c/abs_batch_loop.c", "sim/c/abs_batch_noise.c"):
        cmd = [gcc, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wconversion",
               "-Wdouble-promotion", "-Wpedantic", "-Werror", "-I", str(ROOT), "-fsyntax-only",
               str(ROOT / src)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        assert done.returncode == 0, done.stderr


# --- the measurement noise (sim.batch_noise and its C port)

def test_noise_words_are_splitmix64() -> None:
    """splitmix64(seed, i) is output i of the sequential SplitMix64 (Vigna's splitmix64.c), Python and C."""
    for seed in (0, 1, 0xDEADBEEFCAFEF00D, batch_noise.MASK64):
        state, seq = seed, []
        for _ in range(20):
            state = (state + batch_noise.GOLDEN) & batch_noise.MASK64
            seq.append(batch_noise.mix64(state))
        assert [batch_noise.splitmix64(seed, i) for i in range(20)] == seq
        if batch.available():
            import sim._cbatch as ext

            assert [ext.splitmix64(seed, i) for i in range(20)] == seq
    assert batch_noise.splitmix64(0, 0) == 0xE220A8397B1DCDAF  # splitmix64.c's first output from state 0
    keys = batch_noise.vehicle_keys(7, 5)
    assert [int(k) for k in keys] == [batch_noise.splitmix64(batch_noise.batch_key(7), i) for i in range(5)]


@NEED_C
def test_noise_c_equals_the_reference_bit_for_bit() -> None:
    """The C draws == sim.batch_noise: whole periods (numpy's vectorised block) and single words forced
    onto the slow path (wedges and the tail), for many keys and periods."""
    import sim._cbatch as ext

    tables = batch_noise.tables_record(ext.layout()["noise_tables"])
    keys = batch_noise.vehicle_keys(11, 30)
    block = batch_noise.normals(keys, 1000, 40)
    for a in range(keys.shape[0]):
        for b in range(0, 40, 3):
            assert ext.noise_period(tables, int(keys[a]), 1000 + b) == tuple(block[a, b].tolist())
    assert np.array_equal(batch_noise.normals(keys, 1000, 40)[:, 16:],
                          batch_noise.normals(keys, 1016, 24))  # a pure function of (key, period, row)
    rng = np.random.default_rng(2)
    t = batch_noise.TABLES
    slow = tail = 0
    for w in rng.integers(0, 2**32, 200_000, dtype=np.uint64).tolist():
        idx, rabs = w & 0xFF, w >> 9
        if rabs < int(t.ki[idx]):
            continue
        slow += 1
        tail += idx == 0
        key, period, row = int(keys[slow % 30]), slow, slow % 10
        assert ext.noise_normal(tables, key, period, row, w) == batch_noise.normal_slow(key, period, row, w)
    assert slow > 1000 and tail > 10


def test_noise_is_standard_normal_and_white() -> None:
    """2 million draws: moments, the mass beyond the ziggurat's base (the tail path), the distribution
    function (Kolmogorov-Smirnov) and the correlation between rows, periods and vehicles."""
    x = batch_noise.normals(batch_noise.vehicle_keys(3, 2000), 0, 100)
    flat = x.ravel()
    n = flat.shape[0]
    se = 1.0 / math.sqrt(n)
    assert abs(flat.mean()) < 5 * se
    assert abs(flat.var() - 1.0) < 5 * math.sqrt(2.0) * se
    assert abs(np.mean(flat**4) - 3.0) < 5 * math.sqrt(96.0) * se
    p_tail = math.erfc(batch_noise.R / math.sqrt(2.0))
    assert abs(np.mean(np.abs(flat) > batch_noise.R) - p_tail) < 5 * math.sqrt(p_tail / n)
    assert np.abs(flat).max() > 4.5  # the tail is sampled, not cut at R
    s = np.sort(flat[::7])  # KS on a subsample: sorting 2e6 values is slow on a shared machine
    cdf = 0.5 * (1.0 + np.vectorize(math.erf)(s / math.sqrt(2.0)))
    m = s.shape[0]
    d = max(np.max(np.arange(1, m + 1) / m - cdf), np.max(cdf - np.arange(m) / m))
    assert d < 1.63 / math.sqrt(m)  # 1 % critical value
    for a, b in ((x[:, :, 0], x[:, :, 1]), (x[:, :, 3], x[:, :, 9]), (x[:, 1:, 2], x[:, :-1, 2]),
                 (x[1:, :, 5], x[:-1, :, 5])):
        r = np.corrcoef(a.ravel(), b.ravel())[0, 1]
        assert abs(r) < 5.0 / math.sqrt(a.size), r


@NEED_C
def test_noise_does_not_depend_on_the_block_length(monkeypatch: pytest.MonkeyPatch) -> None:
    """The noise of a vehicle is a function of (seed, its index, period): results equal for any block
    length (hence any schedule of dropping stopped vehicles), on the C loop."""
    surface = get_surface("wet_asphalt")
    rng = np.random.default_rng(4)
    n = 12
    kw = {"gamma1": rng.uniform(-1, 1, (4, n)), "gamma2": rng.uniform(-1, 1, (4, n)),
          "noise_scale": rng.uniform(0.2, 1.5, n), "seed": 9, "backend_name": "c"}
    v0 = rng.uniform(6.0, 14.0, n)
    a = batch.run_batch(surface, v0, **kw)  # type: ignore[arg-type]
    monkeypatch.setattr(batch, "BLOCK_PERIODS", 7)
    b = batch.run_batch(surface, v0, **kw)  # type: ignore[arg-type]
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@NEED_C
def test_c_groups_of_vehicles_do_not_change_a_vehicle() -> None:
    """The C loop steps vehicles in lockstep groups (ABS_BATCH_LANES): noise-free, each vehicle of a batch of
    9 (groups of 4, 4 and 1, regrouped as vehicles stop) equals the same vehicle run alone, every figure."""
    surface = get_surface("wet_jennite")
    rng = np.random.default_rng(8)
    n = 9
    v0 = rng.uniform(4.0, 12.0, n)
    g1, g2 = rng.uniform(-1, 1, (4, n)), rng.uniform(-1, 1, (4, n))
    together = batch.run_batch(surface, v0, g1, g2, backend_name="c")
    for j in range(n):
        alone = batch.run_batch(surface, v0[j:j + 1], g1[:, j:j + 1], g2[:, j:j + 1], backend_name="c")
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(alone, name)[..., 0], getattr(together, name)[..., j],
                                          err_msg=f"{name} of vehicle {j}")
    assert len(set(together.stop_distance_m.tolist())) == n
