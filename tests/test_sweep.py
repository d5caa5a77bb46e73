"""abs-sweep (sim.sweep): spec checks, determinism across workers, resume after a lost worker or Ctrl-C.

The Dask tests share one 2-worker LocalCluster (processes, one thread each, all on 127.0.0.1), started
once for the module and torn down after it; the sweeps are small (short stops, small chunks).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controller.core.params import ControllerParams
from plant_sim.params import PlantParams, StackUncertainty
from plant_sim.tyre import get_surface
from sim import batch
from sim.offline import RunConfig
from sim.offline import run as run_offline
from sim.sweep import ChunkStore, load_spec, parse_spec, sweep
from sim.sweep.cli import PROG, examples, main
from sim.sweep.execute import run_chunks
from sim.sweep.results import assemble, have_pyarrow, read_table, rows_equal
from sim.sweep.summary import spearman

ROOT = Path(__file__).resolve().parents[1]

SMALL = """
[sweep]
name = "small"
stops = 40
seed = 5
chunk = 20
metrics = ["distance_m", "decel_mps2", "slip_rms_max", "peak_voltage_v"]
[fixed]
supply_pressure = { value = 6.2, unit = "bar" }
[vary]
surface = { values = ["dry_asphalt", "wet_asphalt"] }
mass = { values = [1400, 1600], unit = "kg" }
start_speed = { dist = "uniform", low = 14, high = 22, unit = "km/h" }
gamma1 = { dist = "uniform", low = -1, high = 1, unit = "1" }
gamma2 = { dist = "normal", mean = 0, std = 0.5, low = -1, high = 1, unit = "1" }
noise_scale = { dist = "uniform", low = 0, high = 1, unit = "1" }
cg_height = { dist = "uniform", low = 45, high = 65, unit = "cm" }
"""


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("spec") / "small.toml"
    p.write_text(SMALL)
    return p


@pytest.fixture(scope="module")
def reference_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("ref")


@pytest.fixture(scope="module")
def reference(spec_path: Path, reference_dir: Path) -> dict[str, np.ndarray]:
    """The small sweep in this process, uninterrupted."""
    table, _, stats = sweep(load_spec(spec_path), reference_dir)
    assert stats.chunks_computed == 8 and stats.chunks_resumed == 0
    return table


@pytest.fixture(scope="module")
def fine_spec_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small sweep in chunks of 2 stops (80 chunks): a chunk takes milliseconds, so a test that interrupts
    or kills mid-sweep finds it running."""
    p = tmp_path_factory.mktemp("spec") / "small2.toml"
    p.write_text(SMALL.replace("chunk = 20", "chunk = 2"))
    assert len(load_spec(p).chunks()) == 80
    return p


@pytest.fixture(scope="module")
def fine_reference(fine_spec_path: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """The fine-chunked sweep in this process, uninterrupted."""
    table, _, _ = sweep(load_spec(fine_spec_path), tmp_path_factory.mktemp("fine-ref"))
    return table


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    pytest.importorskip("distributed")
    from sim.sweep.execute import local_cluster

    with local_cluster(2) as c:
        yield c


# ---------------------------------------------------------------------------------------------- the spec

def test_examples_load_and_plan() -> None:
    ex = examples()
    assert {"quick", "tolerances"} <= set(ex)
    folder = ROOT / "sim" / "sweep" / "examples"
    tol = load_spec(folder / "tolerances.toml")
    assert len(tol.cases()) == 3 and tol.total_stops == 18000 and len(tol.chunks()) == 18
    assert tol.fixed["pressure_noise"] == pytest.approx(0.2e5)  # bar -> Pa
    assert tol.dists["start_speed"].arg("high") == pytest.approx(30.0)  # km/h -> m/s
    quick = load_spec(folder / "quick.toml")
    sizes = [c.size for c in quick.chunks()]
    assert sum(sizes) == quick.total_stops and [c.index for c in quick.chunks()] == list(range(len(sizes)))


BAD_SPECS = {
    "unknown parameter": ('[sweep]\nstops = 10\n[vary]\ntyre_pressure = { values = [2], unit = "bar" }',
                          "unknown parameter 'tyre_pressure'"),
    "bad distribution": ('[sweep]\nstops = 10\n[vary]\nstart_speed = { dist = "gauss", mean = 20, std = 1, '
                         'unit = "m/s" }', "unknown distribution 'gauss'"),
    "wrong unit": ('[sweep]\nstops = 10\n[vary]\nmass = { values = [1500], unit = "m/s" }',
                   "unit 'm/s' is not a mass"),
    "missing unit": ("[sweep]\nstops = 10\n[vary]\nmass = { values = [1500] }", "give the unit of mass"),
    "gamma beyond eq. 6": ('[sweep]\nstops = 10\n[vary]\ngamma1 = { dist = "uniform", low = -1.5, high = 1, '
                           'unit = "1" }', "outside [-1, 1]"),
    "unbounded normal gamma": ('[sweep]\nstops = 10\n[vary]\ngamma2 = { dist = "normal", mean = 0, '
                               'std = 0.3, unit = "1" }', "give low and high"),
    "distribution on a batch parameter": ('[sweep]\nstops = 10\n[vary]\npressure_noise = { dist = '
                                          '"uniform", low = 0.1, high = 0.3, unit = "bar" }', "takes a grid"),
    "negative mass": ('[sweep]\nstops = 10\n[fixed]\nmass = { value = -3, unit = "kg" }', "outside (0"),
    "zero stops": ("[sweep]\nstops = 0", "expected an integer >= 1"),
    "unknown key": ("[sweep]\nstops = 10\nworkers = 4", "unknown key 'workers'"),
    "unknown surface": ('[sweep]\nstops = 10\n[fixed]\nsurface = "lava"', "unknown road"),
    "unknown metric": ('[sweep]\nstops = 10\nmetrics = ["fun"]', "unknown outcome 'fun'"),
    "not TOML": ("[sweep\nstops = ", "not valid TOML"),
    "fixed and varied": ('[sweep]\nstops = 10\n[fixed]\nmass = { value = 1, unit = "t" }\n'
                         '[vary]\nmass = { values = [1500], unit = "kg" }', "both fixed and varied"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_bad_spec_refused_before_anything_runs(case: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    text, message = BAD_SPECS[case]
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    assert main([str(spec), "--out", str(out), "--no-progress"]) == 2
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and cap.err.startswith(f"{PROG}: error: "), cap.err
    assert message in cap.err, cap.err
    assert not out.exists() and cap.out == ""


@pytest.mark.parametrize("argv, message", [
    ([], "give a sweep spec"),
    (["missing.toml"], "cannot read"),
    (["{spec}", "--workers", "0"], "--workers 0"),
    (["{spec}", "--workers", "two"], "invalid int value"),
    (["{spec}", "--scheduler", "localhost"], "expected tcp://HOST:PORT"),
    (["{spec}", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not allowed with"),
    (["{spec}", "--out", "{file}"], "not a folder"),
    (["--example", "nope"], "unknown (shipped"),
])
def test_bad_options_one_line_exit_2(argv: list[str], message: str, spec_path: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    args = [a.format(spec=spec_path, file=a_file) for a in argv]
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(args))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_store_of_another_spec_is_refused(spec_path: Path, tmp_path: Path) -> None:
    spec = load_spec(spec_path)
    ChunkStore(tmp_path, spec).open()
    other = parse_spec({"sweep": {"stops": 3}})
    with pytest.raises(Exception, match="another sweep spec"):
        ChunkStore(tmp_path, other).check()


# ---------------------------------------------------------------------------------------------- figures

def test_batch_peak_voltage_and_lock_match_the_scalar_run() -> None:
    """run_batch's peak command voltage is sim.offline's, vehicle by vehicle; no wheel locks under ABS."""
    surface = get_surface("wet_asphalt")
    v0 = np.array([7.0, 11.0])
    g1 = np.array([[0.5, -1.0], [0.2, 0.3], [-0.7, 1.0], [0.0, -0.4]])
    g2 = np.array([[-0.3, 1.0], [0.9, -1.0], [0.1, 0.2], [-1.0, 0.5]])
    res = batch.run_batch(surface, v0, g1, g2)
    for j in range(2):
        unc = StackUncertainty(tuple(g1[:, j]), tuple(g2[:, j]))  # type: ignore[arg-type]
        ref = run_offline(RunConfig(surface, float(v0[j]), plant=PlantParams(uncertainty=unc)))
        assert res.peak_voltage_v[j] == pytest.approx(ref.peak_voltage_v, rel=1e-9)
    assert np.all(res.longest_lock_s == 0.0)


def test_batch_longest_lock_of_an_unbraked_controller_is_seen() -> None:
    """A stack offset that the law cannot overcome at -350 V locks the wheels: the lock time is reported."""
    surface = get_surface("wet_jennite")
    v0 = np.array([20.0])
    g = np.full((4, 1), -1.0)
    res = batch.run_batch(surface, v0, g, g, ecu=replace(ControllerParams(), voltage_min_v=-1.0,
                                                             voltage_max_v=1.0))
    assert res.longest_lock_s[0] > 0.1 and res.stopped[0]


def test_spearman_ranks_ties_and_signs() -> None:
    x = np.arange(10.0)
    assert spearman(x, x**3) == pytest.approx(1.0)
    assert spearman(x, -x) == pytest.approx(-1.0)
    assert spearman(np.array([1.0, 1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0, 4.0])) > 0.9
    assert np.isnan(spearman(np.ones(5), x[:5]))


def test_table_and_summary(reference: dict[str, np.ndarray], spec_path: Path) -> None:
    spec = load_spec(spec_path)
    t = reference
    assert t["stop"].tolist() == list(range(spec.total_stops))
    assert set(t["surface"].tolist()) == {"dry_asphalt", "wet_asphalt"}
    assert np.all(t["stopped"]) and np.all(np.isfinite(t["distance_m"]))
    assert np.all((t["start_speed_mps"] >= 14 / 3.6) & (t["start_speed_mps"] <= 22 / 3.6))
    assert np.all(np.abs(t["gamma2_rl"]) <= 1.0) and np.all(t["supply_pressure_pa"] == 6.2e5)
    assert np.all((t["peak_voltage_v"] > 0) & (t["peak_voltage_v"] <= 350.0))
    # the two masses are one case each per surface, in grid order
    assert t["mass_kg"][:40].tolist() == [1400.0] * 40 and t["mass_kg"][40:80].tolist() == [1600.0] * 40
    # a plant parameter drawn per stop, inside one batch per chunk
    h = t["cg_height_m"]
    assert np.all((h >= 0.45) & (h <= 0.65)) and np.unique(h).shape[0] == spec.total_stops


def test_cli_writes_table_summary_plots(spec_path: Path, tmp_path: Path, reference: dict[str, np.ndarray],
                                        reference_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """On a copy of the reference's chunk store: nothing recomputed, table, summary and figures written."""
    out = tmp_path / "cli"
    shutil.copytree(reference_dir, out)
    assert main([str(spec_path), "--out", str(out), "--no-progress", "--format", "csv"]) == 0
    assert "0 chunk(s) computed (in-process), 8 resumed" in capsys.readouterr().out
    table = read_table(str(out / "results.csv"))
    assert rows_equal(table, reference)  # CSV keeps every digit (repr of the floats)
    for name in ("distributions.png", "worst.png", "sensitivity.png"):
        assert (out / name).stat().st_size > 5000
    import json

    s = json.loads((out / "summary.json").read_text())
    dry = s["per_surface"]["dry_asphalt"]
    assert dry["stops"] == 80 and len(dry["worst"]) == 10
    assert dry["sensitivity"][0]["parameter"] in s["varied"]
    worst = [w["decel_mps2"] for w in dry["worst"]]
    assert worst == sorted(worst) and worst[0] == pytest.approx(np.min(reference["decel_mps2"][:80]))
    if have_pyarrow():
        argv = [str(spec_path), "--out", str(out), "--no-progress", "--no-plots"]
        assert main(argv) == 0
        assert rows_equal(read_table(str(out / "results.parquet")), reference)


# ---------------------------------------------------------------------------------------------- execution

def test_interrupted_and_restarted_sweep_is_complete_and_identical(
        fine_spec_path: Path, tmp_path: Path, fine_reference: dict[str, np.ndarray]) -> None:
    """Ctrl-C on the command: exit 130 with the finished chunks stored; the rerun computes only the rest."""
    spec_path, chunks = fine_spec_path, 80
    out = tmp_path / "int"
    cmd = [sys.executable, "-m", "sim.sweep", str(spec_path), "--out", str(out), "--no-progress",
           "--no-plots"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120.0
    while len(list((out / "chunks").glob("chunk-*.npz"))) < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    stored = len(list((out / "chunks").glob("chunk-*.npz")))
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == f"{PROG}: interrupted", err
    assert 2 <= stored < chunks
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"{chunks - stored} chunk(s) computed (in-process" in again.stdout
    assert f"{stored} resumed from the store" in again.stdout
    assert rows_equal(read_table(str(next(out.glob("results.*")))), fine_reference)


def _listening_ips() -> tuple[str, ...]:
    import psutil

    return tuple(sorted({c.laddr.ip for c in psutil.Process().net_connections("inet")
                         if c.status == psutil.CONN_LISTEN}))


@pytest.mark.slow
def test_two_workers_equal_in_process_row_for_row(client: Any, spec_path: Path, tmp_path: Path,
                                                  reference: dict[str, np.ndarray]) -> None:
    addresses = [client.scheduler.address, *client.scheduler_info()["workers"]]
    assert len(addresses) == 3 and all(a.startswith("tcp://127.0.0.1:") for a in addresses)
    assert client.dashboard_link.startswith("http://127.0.0.1:")
    # every listening socket of the workers and of this process (scheduler, nannies, dashboard): loopback
    assert set(client.run(_listening_ips).values()) == {("127.0.0.1",)}
    assert set(_listening_ips()) <= {"127.0.0.1"}
    # the workers run without Dask's statistical profiler (sim.sweep.execute.WORKER_CONFIG)
    assert set(client.run(_worker_profiler_enabled).values()) == {False}
    table, _, stats = sweep(load_spec(spec_path), tmp_path, client=client)
    assert stats.chunks_computed == 8 and stats.where.startswith("dask tcp://127.0.0.1:")
    assert rows_equal(table, reference)


def _worker_profiler_enabled() -> bool:
    import dask

    return bool(dask.config.get("distributed.worker.profile.enabled"))


@pytest.mark.slow
def test_cli_local_cluster_listens_on_loopback_only(spec_path: Path, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """abs-sweep --workers 2: while chunks run, every listening TCP socket of this process and of all its
    child processes (scheduler, nannies, dashboard here; each worker's comm and HTTP endpoint): 127.0.0.1."""
    pytest.importorskip("distributed")
    import psutil

    from sim.sweep import cli

    before = {(c.laddr.ip, c.laddr.port) for c in psutil.Process().net_connections("inet")
              if c.status == psutil.CONN_LISTEN}
    older = {p.pid for p in psutil.Process().children(recursive=True)}  # e.g. the module's cluster
    seen: dict[int, set[tuple[str, int]]] = {}

    def inspect(index: int) -> None:
        new = [p for p in psutil.Process().children(recursive=True) if p.pid not in older]
        for proc in [psutil.Process(), *new]:
            with contextlib.suppress(psutil.NoSuchProcess):
                addrs = {(c.laddr.ip, c.laddr.port) for c in proc.net_connections("inet")
                         if c.status == psutil.CONN_LISTEN} - before
                if addrs:
                    seen.setdefault(proc.pid, set()).update(addrs)

    real = cli.run_chunks
    monkeypatch.setattr(cli, "run_chunks", lambda *a, **k: real(*a, **k, on_chunk=inspect))
    argv = [str(spec_path), "--out", str(tmp_path / "o"), "--no-progress", "--no-plots", "--workers", "2"]
    assert main(argv) == 0
    assert len(seen) == 3, seen  # this process and the two workers
    assert all(len(addrs) >= 2 for addrs in seen.values()), seen  # comm + HTTP (dashboard) at least
    assert {ip for addrs in seen.values() for ip, _ in addrs} == {"127.0.0.1"}, seen


def test_local_cluster_refuses_a_socket_beyond_loopback(monkeypatch: pytest.MonkeyPatch) -> None:
    """The check local_cluster runs after starting: a worker listening on 0.0.0.0 is an error, naming it."""
    from sim.sweep import execute

    class Client:
        def __init__(self, ip: str) -> None:
            self.ip = ip

        def run(self, fn: Any) -> dict[str, list[tuple[str, int]]]:
            return {"tcp://127.0.0.1:4001": [("127.0.0.1", 4001)], "tcp://127.0.0.1:4002": [(self.ip, 4003)]}

    monkeypatch.setattr(execute, "listening_addresses", lambda: [("127.0.0.1", 4000), ("0.0.0.0", 9)])
    execute.check_loopback_only(Client("127.0.0.1"), before={("0.0.0.0", 9)})  # port 9 was there before: fine
    with pytest.raises(RuntimeError, match=r"this process.*0\.0\.0\.0:9"):
        execute.check_loopback_only(Client("127.0.0.1"))
    with pytest.raises(RuntimeError, match=r"tcp://127.0.0.1:4002.*0\.0\.0\.0:4003"):
        execute.check_loopback_only(Client("0.0.0.0"), before={("0.0.0.0", 9)})


@pytest.mark.slow
def test_worker_killed_mid_sweep(client: Any, fine_spec_path: Path, tmp_path: Path,
                                 fine_reference: dict[str, np.ndarray]) -> None:
    """SIGKILL a worker busy on a chunk after the first one is stored: Dask reruns that chunk elsewhere."""
    pids = client.run(os.getpid)
    killed: list[int] = []

    def kill_busy_worker(index: int) -> None:
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(pids[busy[0]])

    spec = load_spec(fine_spec_path)
    store = ChunkStore(tmp_path, spec)
    stats = run_chunks(spec, store, client, progress=False, on_chunk=kill_busy_worker)
    assert killed and stats.chunks_computed == 80
    assert store.writes == 80  # every chunk stored once: nothing computed twice into the table
    assert rows_equal(assemble(spec, store), fine_reference)
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it
    assert killed[0] not in client.run(os.getpid).values()


@pytest.mark.slow
def test_dask_interrupted_then_resumed_in_process(client: Any, spec_path: Path, tmp_path: Path,
                                                  reference: dict[str, np.ndarray]) -> None:
    """A cluster sweep stopped after 3 chunks, finished in this process: the same table (scheduler-free)."""
    seen: list[int] = []

    def stop_after_three(index: int) -> None:
        seen.append(index)
        if len(seen) == 3:
            raise KeyboardInterrupt

    spec = load_spec(spec_path)
    with pytest.raises(KeyboardInterrupt):
        run_chunks(spec, ChunkStore(tmp_path, spec), client, progress=False, on_chunk=stop_after_three)
    table, _, stats = sweep(spec, tmp_path)
    assert stats.chunks_resumed == 3 and stats.chunks_computed == 5
    assert rows_equal(table, reference)


def test_readme_example_spec_is_valid(tmp_path: Path) -> None:
    """The spec in the README's sweep section loads (documentation stays true to the code)."""
    text = (ROOT / "README.md").read_text()
    block = text.split("```toml\n# sweep.toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "sweep.toml").write_text(block)
    spec = load_spec(tmp_path / "sweep.toml")
    assert len(spec.cases()) == 3 and spec.total_stops == 9000
    assert {"mass", "supply_pressure", "start_speed"} <= set(spec.dists)  # plant tolerances drawn per stop


@pytest.mark.slow
def test_cli_on_an_existing_scheduler(client: Any, spec_path: Path, tmp_path: Path,
                                      reference: dict[str, np.ndarray],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    """--scheduler ADDR uses the running cluster as it is (workers checked first), same table."""
    out = tmp_path / "remote"
    argv = [str(spec_path), "--out", str(out), "--no-progress", "--no-plots",
            "--scheduler", client.scheduler.address]
    assert main(argv) == 0
    assert f"8 chunk(s) computed (dask {client.scheduler.address}" in capsys.readouterr().out
    assert rows_equal(read_table(str(next(out.glob("results.*")))), reference)
    assert len(client.scheduler_info()["workers"]) == 2  # the cluster is left running, unchanged


def test_unreachable_scheduler_is_one_line(spec_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setattr("sim.sweep.execute.CONNECT_TIMEOUT_S", 0.5)
    argv = [str(spec_path), "--out", str(tmp_path / "o"), "--no-progress", "--scheduler", "tcp://127.0.0.1:9"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot connect" in err, err
    assert not (tmp_path / "o").exists()
