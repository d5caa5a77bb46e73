"""Shared fixtures: the controller core's backends (controller.core.backend), and fake time.

``core`` runs a test once per core this machine built: the Python reference always, the board's C
(``real_t`` = double, bit-identical) where the extension is built (otherwise that case is skipped with
the reason). One set of tests for both forms of the law, as panda runs its safety tests against the C.

``safety_backend`` runs a test once per safety backend (controller.safety.backend): every
:class:`controller.node.EcuNode` the test builds -- directly, through tests/ecu_bench.py or inside the
runtime -- reads ``ABS_SAFETY_BACKEND`` at construction, so the behaviour tests of the supervision run
unchanged on the Python reference and on the board's C (skipped with the reason where it is not built).

``fake_clock``: the fake time source of the real-time loops (tests/fakes.py, the one fake clock the
runtime tests share).
"""

from __future__ import annotations

import pytest
from fakes import FakeClock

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


#: Backends a behavioural safety test runs on (the C one where its extension is built from the tree).
SAFETY_BACKENDS = [
    pytest.param("python", id="safety_python"),
    pytest.param("c", id="safety_c", marks=pytest.mark.skipif(not safety_backend_mod.available(),
                                                               reason=safety_backend_mod.unavailable_reason())),
]


@pytest.fixture(params=SAFETY_BACKENDS)
def safety_backend(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """The safety backend of every node built in the test (``ABS_SAFETY_BACKEND`` for the test's duration)."""
    monkeypatch.setenv(safety_backend_mod.BACKEND_ENV, request.param)
    return str(request.param)


@pytest.fixture
def fake_clock() -> FakeClock:
    """A fresh :class:`fakes.FakeClock` (each read advances 1 us; sleeps advance by their duration)."""
    return FakeClock()
