"""Every benchmark runs with tiny sizes and writes its JSON keys (no assertions on timing)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller import ecu_backend

ROOT = Path(__file__).resolve().parent.parent


def _load(path: Path, keys: tuple[str, ...]) -> dict:
    data = json.loads(path.read_text())
    for k in keys:
        assert k in data, k
    return data


def test_step(tmp_path: Path) -> None:
    from bench import step

    out = tmp_path / "step.json"
    args = ["--json", str(out), "--repeat", "1", "--naive-repeat", "1", "--max-periods", "60"]
    assert step.main(args) == 0
    r = _load(out, ("step_median_us", "step_p99_us", "cycle_median_us", "naive_cycle_median_us", "backend",
                    "python_step_median_us", "python_cycle_median_us", "cycle_ratio"))
    assert r["ecu_backend"] == ecu_backend.BACKEND
    assert r["periods"] == 60 and r["steps_timed"] == 60
    from controller.core.backend import BACKEND

    assert r["backend"] == BACKEND and r["python_step_median_us"] > 0.0
    assert r["io_cycle_median_us"] > 0.0 and r["python_io_cycle_median_us"] > 0.0
    goal = next(g for g in r["goals"] if "decode+E2E+step+encode" in g["name"])
    assert f"({ecu_backend.BACKEND} node" in goal["name"]


@pytest.mark.skipif(not ecu_backend.available(), reason=ecu_backend.unavailable_reason() or "no C node")
def test_step_unsupervised_path_is_the_node_without_supervision() -> None:
    """bench.step's io_cycle times real work: the C node's shell + C core, without the supervisor, sends
    byte for byte what the Python node's shell + core send over the recorded stop (every frame, every
    period), and the commands follow the controller (not a constant safe command)."""
    from bench import step
    from controller.node import EcuConfig, EcuNode
    from dbc import load_database
    from dbc.codec import Codec

    frames, _snaps, _params = step.record(max_periods=300)
    nodes = [EcuNode(EcuConfig(ecu_backend=b), Codec.from_path()) for b in ("python", "c")]
    assert [n.backend for n in nodes] == ["python", "c"]
    periods = [step.unsupervised_period(n) for n in nodes]
    db = load_database()
    volts: set[float] = set()
    for k, period_frames in enumerate(frames):
        sent = []
        for node, period in zip(nodes, periods, strict=True):
            period(k, k * 1_000_000, period_frames)
            sh = node.shell
            sent.append([bytes(m.buf) for m in (sh.cmd, sh.status, sh.dtc, sh.diag)])
        assert sent[0] == sent[1], k
        volts.add(round(db.decode_message("ABS_PiezoCmd", sent[1][0])["PzCmdVolt_FL"], 1))
    assert len(volts) > 20  # the SMC's command moves through the stop


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_codec(tmp_path: Path, backend: str) -> None:
    from bench import codec
    from dbc.codec import Codec, resolve_backend

    out = tmp_path / "codec.json"
    assert codec.main(["--json", str(out), "--frames", "30", "--repeat", "1", "--backend", backend]) == 0
    r = _load(out, ("pack_us", "unpack_us", "cantools_encode_us", "cantools_decode_us", "backend"))
    assert r["backend"] == resolve_backend(backend)
    assert ("python_backend" in r) == (r["backend"] == "c")
    protected = sum(1 for m in Codec.from_path(backend="python").messages if m.rx is not None)
    assert len(r["messages"]) == protected
    assert all(m["pack_us"] > 0 and m["unpack_us"] > 0 for m in r["messages"])
    with pytest.raises(SystemExit):
        codec.main(["--frames", "3"])


def test_codec_unknown_backend_is_one_line_exit_2(monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from bench import codec

    monkeypatch.setenv("ABS_CODEC_BACKEND", "fortran")
    assert codec.main(["--frames", "30"]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "fortran" in err and len(err.splitlines()) == 1


def test_ecu_cycle(tmp_path: Path) -> None:
    from bench import ecu_cycle

    out = tmp_path / "ecu_cycle.json"
    assert ecu_cycle.main(["--json", str(out), "--repeat", "1", "--max-periods", "60"]) == 0
    r = _load(out, ("cycle_median_us", "cycle_p99_us", "python_cycle_median_us"))
    assert r["cycles_timed"] == 60 and r["tx_frames_per_cycle"] >= 1.0  # every cycle sends ABS_PiezoCmd
    assert r["backend"] == ecu_backend.BACKEND and r["goals"][0]["goal"] == 25.0


def test_sim_speed(tmp_path: Path) -> None:
    from bench import sim_speed

    out = tmp_path / "sim_speed.json"
    args = ["--json", str(out), "--runs", "1", "--ivp-cases", "1", "--methods", "Radau:1e-4"]
    assert sim_speed.main(args) == 0
    r = _load(out, ("total_s", "realtime_factor", "solve_ivp_ratio"))
    assert abs(r["solve_ivp"]["Radau"]["max_distance_diff_percent"]) < 0.5  # same model, matched accuracy


def test_monte_carlo(tmp_path: Path) -> None:
    from bench import monte_carlo

    out, png = tmp_path / "mc.json", tmp_path / "mc.png"
    args = ["--json", str(out), "--plot", str(png), "--stops", "3", "--chunk", "2", "--v-min", "4",
            "--v-max", "5", "--no-progress"]
    assert monte_carlo.main(args) == 0
    r = _load(out, ("stops", "stops_per_s", "workers_2_stops_per_s", "scaling_2", "scaling_2_whole_cores",
                    "per_road"))
    assert r["stops"] == 9 and r["identical_across_workers"] is True
    assert len(r["rounds"]) == 2 and r["stops_per_s"] == max(x["stops_per_s"] for x in r["rounds"])
    # bench.all's README section shows every round and the whole-core scaling beside scaling_2
    from bench import all as bench_all

    cells = [[c.strip() for c in line.strip("|").split("|")] for line in bench_all._section("monte_carlo", r)]
    rows = {c[0]: c[1] for c in cells[2:]}
    x1, x2 = r["rounds"]
    assert rows["rounds (one worker / 2 workers)"] == (
        f"1: {x1['stops_per_s']:.0f} / {x1['workers_2_stops_per_s']:.0f} stops/s (load "
        f"{x1['load_average_after']:.1f}); 2: {x2['stops_per_s']:.0f} / {x2['workers_2_stops_per_s']:.0f} "
        f"stops/s (load {x2['load_average_after']:.1f})"), rows
    assert rows["2 workers: scaling with a whole core per worker"].startswith(
        f"{r['scaling_2_whole_cores']:.2f} (busy "), rows
    assert set(r["per_road"]) == {"dry_asphalt", "wet_asphalt", "wet_jennite"}
    for road in r["per_road"].values():
        assert {"p5", "p50", "p95"} <= set(road["distance_m"]) and road["all_stopped"]
    assert png.stat().st_size > 1000


@pytest.mark.slow
def test_realtime(tmp_path: Path) -> None:
    """Own process: the benchmark raises its scheduling priority where permitted."""
    out = tmp_path / "rt.json"
    cmd = [sys.executable, "-m", "bench.realtime", "--duration", "0.5", "--naive-duration", "0.2",
           "--json", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    r = _load(out, ("miss_percent", "lateness_p99_us", "naive_lateness_p99_us"))
    assert r["cycles"] > 0


def test_all_renders_readme(tmp_path: Path) -> None:
    from bench import all as bench_all

    readme = tmp_path / "README.md"
    args = ["--quick", "--only", "busload", "--out", str(tmp_path), "--readme", str(readme)]
    assert bench_all.main(args) == 0
    text = readme.read_text()
    assert "generated by `python -m bench.all`" in text and "| numpy |" in text and "bench.busload" in text


def test_adaptive(tmp_path: Path) -> None:
    from bench import adaptive

    out = tmp_path / "adaptive.json"
    assert adaptive.main(["--json", str(out), "--figure", str(tmp_path / "a.png"), "--workers", "1",
                          "--only", "low speed dry_asphalt 5 m/s realistic s0"]) == 0
    r = _load(out, ("cases", "paper_reductions_adaptive", "goals"))
    (case,) = r["cases"]
    assert set(case) == {"name", "surfaces", "v0_mps", "sensing", "seed", "distance_m", "oracle_distance_m",
                         "locked_distance_m", "longest_lock_s", "peak_yaw_moment_nm"}  # the fields
    assert case["surfaces"] == "dry_asphalt" and case["oracle_distance_m"] > 0.0
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"


def test_adaptive_fixed_calibration_tells_the_ecu_nothing_of_the_road(tmp_path: Path) -> None:
    """bench.adaptive --calibration fixed: every case's ECU starts from dry asphalt's nominal curve, whatever
    the road (the default gives it the first surface's curve); the JSON says which was run."""
    from bench import adaptive
    from controller.core.params import ControllerParams
    from plant_sim.road import parse_road

    snow = parse_road("snow")
    fixed = adaptive._adaptive_config(snow, 5.0, "fixed").controller_params()
    initial = adaptive._adaptive_config(snow, 5.0, "initial").controller_params()
    assert fixed.target_mode == initial.target_mode == "adaptive"
    assert fixed.road == ControllerParams().road != initial.road
    assert initial.road.target_slip == pytest.approx(0.06, abs=0.02)  # snow's own peak: the road told
    out = tmp_path / "adaptive.json"
    assert adaptive.main(["--json", str(out), "--figure", str(tmp_path / "a.png"), "--workers", "1",
                          "--only", "low speed snow 4 m/s realistic s0", "--calibration", "fixed"]) == 0
    r = _load(out, ("cases", "calibration"))
    assert r["calibration"] == "fixed" and len(r["cases"]) == 1
