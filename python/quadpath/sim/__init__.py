"""Simulation on the core: closed-loop flights (``simulate``), the batch battery / power helpers, the paper's
experiments (``quadpath.sim.experiments``, ``quadpath-experiments``) and the mission energy planner
(``quadpath.sim.planner``, ``quadpath-plan``).

Layering (tests/python/test_layers.py): imports the core (``quadpath._core``, ``quadpath.paths``),
``quadpath.errors``, ``quadpath.parallel`` and io's file helpers; ``quadpath.sim.results`` holds what the figures
draw (``TableResult``). The experiments and the planner are console-script modules on top (they use
``quadpath.energy``, ``quadpath.plotting`` and ``quadpath.report``); nothing below imports them.
"""
from .simulation import (  # noqa: F401
    RECORD_COLUMNS,
    SETUPS,
    FlightResult,
    battery_discharge,
    make_profile,
    make_setup,
    make_vehicle_config,
    power_from_speed,
    simulate,
)
from .sweep import expand_grid, sweep  # noqa: F401

__all__ = ["FlightResult", "simulate", "make_vehicle_config", "make_profile", "make_setup", "battery_discharge",
           "power_from_speed", "RECORD_COLUMNS", "SETUPS", "sweep", "expand_grid"]
