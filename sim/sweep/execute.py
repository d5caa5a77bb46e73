"""Running a sweep: in this process (default), on a Dask ``LocalCluster`` or on an existing cluster.

The work is the list of chunks (:func:`sim.sweep.chunk.tasks`) minus those already in the chunk store.
In-process they run one after the other with the progress bar fed per stopped vehicle; on Dask each
chunk is one task (``compute_chunk``), results come back to this process as they finish and are stored at
once.  A worker lost mid-task is handled by Dask (the task is rerun on another worker, from the same seed:
same result); an interrupt (Ctrl-C) cancels the remaining tasks and leaves every finished chunk stored.

``LocalCluster`` here binds its scheduler, workers, nannies and dashboard to 127.0.0.1 only (checked once
started: :func:`check_loopback_only`) and runs one
single-threaded worker process per requested worker: a chunk keeps one core busy (the C batch loop
releases the GIL, but the numpy fallback and the Python between its blocks hold it).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from tqdm import tqdm

from common.cli import UsageError
from sim import batch
from sim.sweep.chunk import ChunkTask, compute_chunk, estimated_cost, tasks
from sim.sweep.spec import SweepSpec
from sim.sweep.store import ChunkStore, code_digest

CONNECT_TIMEOUT_S = 10.0  # to reach an existing scheduler
#: Dask configuration of the LocalCluster's workers (an existing cluster's are left as they are): no
#: statistical profiler (the dashboard's profile page stays empty)
WORKER_CONFIG: dict[str, Any] = {"distributed.worker.profile.enabled": False}


@dataclass(slots=True)
class RunStats:
    """What one invocation did: chunks computed now vs found stored, and the time computing took.

    ``compute_wall_s``: from the first chunk started to the last one stored (this process's clock);
    ``chunk_cpu_s`` / ``chunk_wall_s``: CPU and wall seconds summed over the chunks where they ran (their
    ratio is the share of a core the workers got: below 1 when other processes compete for the cores).
    """

    chunks_total: int
    chunks_computed: int
    chunks_resumed: int
    stops_computed: int
    compute_wall_s: float
    where: str
    chunk_cpu_s: float = 0.0
    chunk_wall_s: float = 0.0

    @property
    def stops_per_s(self) -> float:
        return self.stops_computed / self.compute_wall_s if self.compute_wall_s > 0 else float("nan")


def check_scheduler_address(address: str) -> str:
    """``tcp://HOST:PORT`` (or tls://) or UsageError."""
    parts = urlsplit(address)
    ok = parts.scheme in ("tcp", "tls") and parts.hostname and parts.port
    if not ok or parts.path not in ("", "/"):
        raise UsageError(f"--scheduler {address!r}: expected tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786)")
    return address


@contextlib.contextmanager
def local_cluster(workers: int) -> Iterator[Any]:
    """A Dask client on a new ``LocalCluster`` of ``workers`` single-threaded processes, all on 127.0.0.1."""
    import dask
    from distributed import Client, LocalCluster

    before = set(listening_addresses())
    # the workers' statistical profiler samples every thread's stack each 10 ms: 2-3 % of a worker's CPU
    # time over a sweep (bench.monte_carlo, CPU seconds of the worker processes outside the chunks); the
    # nannies pass this configuration to the worker processes they start
    with dask.config.set(WORKER_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               scheduler_port=0, dashboard_address="127.0.0.1:0",
                               worker_dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            check_loopback_only(client, before)
            yield client
        finally:
            # the workers' heartbeats race the scheduler's shutdown and log it as an error: not one
            with contextlib.suppress(Exception):
                client.run(_quiet_shutdown)
            client.close()
    finally:
        cluster.close()


def listening_addresses() -> list[tuple[str, int]]:
    """(IP, port) of every TCP socket this process listens on (psutil: a dependency of distributed)."""
    import psutil

    return sorted((c.laddr.ip, c.laddr.port) for c in psutil.Process().net_connections("inet")
                  if c.status == psutil.CONN_LISTEN)


def check_loopback_only(client: Any, before: set[tuple[str, int]] | None = None) -> None:
    """RuntimeError unless every listening socket of the cluster (the scheduler, nannies and dashboard in this
    process, each worker's comm and HTTP endpoints in its own) is on 127.0.0.1.

    The addresses are set explicitly above; this check keeps them so whatever a Dask configuration file or a
    future Dask default says (a ``dask worker --no-dashboard`` still listens on 0.0.0.0, see README).
    ``before``: this process's listening sockets before the cluster started (not the cluster's).
    """
    here = [a for a in listening_addresses() if a not in (before or set())]
    seen = {"this process": here, **client.run(listening_addresses)}
    wide = {who: [f"{ip}:{port}" for ip, port in addrs if ip != "127.0.0.1"] for who, addrs in seen.items()}
    wide = {who: addrs for who, addrs in wide.items() if addrs}
    if wide:
        raise RuntimeError(f"the LocalCluster listens beyond 127.0.0.1: {wide}")


def _quiet_shutdown() -> None:
    """In a LocalCluster worker before teardown: only critical log records from here on."""
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


@contextlib.contextmanager
def remote_client(address: str) -> Iterator[Any]:
    """A Dask client on the existing cluster at ``address``; its workers must run this simulator version."""
    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        check_workers(client)
        yield client
    finally:
        client.close()


def check_workers(client: Any) -> None:
    """UsageError unless every worker can import this package and runs the same simulator sources."""
    local = code_digest()
    try:
        seen = client.run(code_digest)
    except Exception as exc:
        raise UsageError(f"the cluster's workers cannot run the sweep ({type(exc).__name__}: {exc}); "
                         f"install this piezo-abs on them") from None
    if not seen:
        raise UsageError("the cluster has no workers")
    other = sorted(w for w, d in seen.items() if d != local)
    if other:
        raise UsageError(f"worker {other[0]} runs another version of the simulator than this client "
                         f"({len(other)} of {len(seen)} workers; or another batch backend, this client's is "
                         f"{batch.BACKEND}); install the same piezo-abs on them, with a C compiler")


def timed_chunk(task: ChunkTask, progress: Callable[[int], None] | None = None
                ) -> tuple[dict[str, Any], float, float]:
    """:func:`compute_chunk` with its CPU time (this thread) and wall time, s: what a worker runs."""
    c0, t0 = time.thread_time(), time.perf_counter()
    cols = compute_chunk(task, progress)
    return cols, time.thread_time() - c0, time.perf_counter() - t0


def run_chunks(spec: SweepSpec, store: ChunkStore, client: Any | None = None, progress: bool = True,
               on_chunk: Callable[[int], None] | None = None) -> RunStats:
    """Compute the chunks missing from ``store`` (in-process, or on ``client``) and store each one.

    ``on_chunk(index)`` is called after each chunk is stored (tests use it to interrupt or kill).
    """
    store.open()
    all_tasks = tasks(spec)
    done = store.done()
    todo = [t for t in all_tasks if t.index not in done]
    stored_stops = sum(t.size for t in all_tasks if t.index in done)
    where = "in-process" if client is None else f"dask {client.scheduler.address}"
    bar = tqdm(total=spec.total_stops, initial=stored_stops, unit="stop", desc=spec.name,
               disable=not progress, dynamic_ncols=True)
    t0 = time.perf_counter()
    finished: list[tuple[ChunkTask, float, float]] = []
    try:
        if client is None:
            for t in todo:
                finished.append((t, *_run_here(t, store, bar)))
                if on_chunk is not None:
                    on_chunk(t.index)
        else:
            _run_dask(client, todo, store, bar, on_chunk, spec.digest()[:12], finished)
    finally:
        wall = time.perf_counter() - t0
        bar.close()
    return RunStats(len(all_tasks), len(finished), len(done), sum(t.size for t, _, _ in finished), wall,
                    where, sum(c for _, c, _ in finished), sum(w for _, _, w in finished))


def _run_here(t: ChunkTask, store: ChunkStore, bar: tqdm) -> tuple[float, float]:
    seen = [0]

    def tick(k: int) -> None:
        seen[0] += k
        bar.update(k)

    cols, cpu_s, wall_s = timed_chunk(t, progress=tick)
    store.put(t.index, cols)
    bar.update(t.size - seen[0])  # stops that ran out of time are not reported by run_batch's callback
    return cpu_s, wall_s


def _run_dask(client: Any, todo: list[ChunkTask], store: ChunkStore, bar: tqdm,
              on_chunk: Callable[[int], None] | None, tag: str,
              finished: list[tuple[ChunkTask, float, float]]) -> None:
    from distributed import as_completed

    # costly chunks first (priority: higher runs earlier), so no long chunk is left for the end alone
    cost = {t.index: estimated_cost(t) for t in todo}
    order = sorted(todo, key=lambda t: -cost[t.index])
    rank = {t.index: len(order) - i for i, t in enumerate(order)}
    futures = {client.submit(timed_chunk, t, key=f"abs-sweep-{tag}-chunk-{t.index:06d}",
                             priority=rank[t.index]): t for t in order}
    try:
        for fut in as_completed(list(futures)):
            t = futures.pop(fut)
            cols, cpu_s, wall_s = fut.result()
            store.put(t.index, cols)
            fut.release()
            bar.update(t.size)
            finished.append((t, cpu_s, wall_s))
            if on_chunk is not None:
                on_chunk(t.index)
    finally:
        if futures:
            client.cancel(list(futures))
