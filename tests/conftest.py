"""Shared fixtures: the controller core's backends (controller.core.backend), and fake time.

``core`` runs a test once per core this machine built: the Python reference always, the board's C
(``real_t`` = double, bit-identical) where the extension is built (otherwise that case is skipped with
the reason). One set of tests for both forms of the law, as panda runs its safety tests against the C.

``safety_backend`` runs a test once per form of the supervised node: the Python node on the Python
safety (``safety_python``), the Python node on the board's C safety (``safety_c``), and the board's whole C
node (``ecu_c``, controller._cnode: shell, supervision and core in C). Every :class:`controller.node.EcuNode`
the test builds -- directly, through tests/ecu_bench.py or inside the runtime -- reads ``ABS_SAFETY_BACKEND``
and ``ABS_ECU_BACKEND`` at construction, so the behaviour tests of the supervision run unchanged on all three
(a compiled form is skipped with the reason where it is not built).

``ecu_backend`` runs a test once per node backend (controller.ecu_backend): the Python node (``ecu_python``)
and the C node (``ecu_c``).

``fake_clock``: the fake time source of the real-time loops (tests/fakes.py, the one fake clock the
runtime tests share).

The run's header lists every backend this process runs by default and why (``BACKEND`` / ``BACKEND_REASON``
of each selection module): a C extension that failed to build at install time shows there as a Python
fallback with its reason, not only as skipped tests.
"""

from __future__ import annotations

import pytest
from fakes import FakeClock

from controller import ecu_backend as ecu_backend_mod
from controller.core import backend
from controller.safety import backend as safety_backend_mod

#: Backends a behavioural core test runs on; the float32 build has its own tolerance tests.
CORE_BACKENDS = [
    pytest.param("python", id="python"),
    pytest.param("c", id="c", marks=pytest.mark.skipif(not backend.available("c"),
                                                        reason=backend.unavailable_reason("c"))),
]


@pytest.fixture(params=CORE_BACKENDS)
def core(request: pytest.FixtureRequest) -> backend.Core:
    """The :class:`controller.core.backend.Core` of one backend (immutable: safe to share across examples)."""
    return backend.core(request.param)


_NO_CNODE = pytest.mark.skipif(not ecu_backend_mod.available(), reason=ecu_backend_mod.unavailable_reason())
#: Forms of the supervised node a behavioural safety test runs on: (safety backend, node backend).
SAFETY_BACKENDS = [
    pytest.param(("python", "python"), id="safety_python"),
    pytest.param(("c", "python"), id="safety_c", marks=pytest.mark.skipif(
        not safety_backend_mod.available(), reason=safety_backend_mod.unavailable_reason())),
    pytest.param(("c", "c"), id="ecu_c", marks=_NO_CNODE),
]
#: Node backends a node-level test runs on.
ECU_BACKENDS = [pytest.param("python", id="ecu_python"), pytest.param("c", id="ecu_c", marks=_NO_CNODE)]


@pytest.fixture(params=SAFETY_BACKENDS)
def safety_backend(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """The safety backend of every node built in the test (``ABS_SAFETY_BACKEND`` and ``ABS_ECU_BACKEND`` for
    the test's duration); returns the safety backend's name."""
    safety, node = request.param
    monkeypatch.setenv(safety_backend_mod.BACKEND_ENV, safety)
    monkeypatch.setenv(ecu_backend_mod.BACKEND_ENV, node)
    return str(safety)


@pytest.fixture(params=ECU_BACKENDS)
def ecu_backend(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """The node backend of every node built in the test (``ABS_ECU_BACKEND`` for the test's duration)."""
    monkeypatch.setenv(ecu_backend_mod.BACKEND_ENV, request.param)
    return str(request.param)


def pytest_report_header() -> list[str]:
    """One line per backend selection module: what runs by default in this process and why."""
    import importlib

    lines = ["backends (default in this process; setup.py warns at build time for a failed extension):"]
    for name in ("dbc.codec", "controller.core.backend", "controller.safety.backend",
                 "controller.ecu_backend", "piezo_amp.backend", "sim.batch"):
        mod = importlib.import_module(name)
        lines.append(f"  {name}: {mod.BACKEND} ({mod.BACKEND_REASON})")
    return lines


@pytest.fixture
def fake_clock() -> FakeClock:
    """A fresh :class:`fakes.FakeClock` (each read advances 1 us; sleeps advance by their duration)."""
    return FakeClock()
