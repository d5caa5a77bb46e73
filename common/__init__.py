"""Conventions shared by every program of the project (ECU, plant, launcher, benchmarks, tools).

Neutral ground: it imports nothing of ``controller``, ``plant_sim``, ``sim``, ``bench`` or ``dbc``, so both
processes may use it (tests/test_architecture.py).
"""
