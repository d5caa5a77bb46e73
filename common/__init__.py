"""Conventions shared by every program of the project (ECU, plant, launcher, benchmarks, tools).

``cli`` (one-line errors, exit 2), ``outputs`` (output paths checked before any work, atomic writes),
``extensions`` (guarded import of a compiled backend, its source hash and default-backend report),
``realtime`` (the ``Ratekeeper`` both runtimes keep their period with) and ``canbus`` (bus and log opening,
send-and-log); ``c/`` holds the board utilities both nodes' C uses (wrap-safe clock, SPSC receive ring).

Neutral ground: it imports nothing of ``controller``, ``plant_sim``, ``sim``, ``bench`` or ``dbc``, so both
processes may use it (tests/test_architecture.py).
"""
