"""What the simulation produces for the figures and tables to draw: ``TableResult``, one reproduced table of the
paper (``quadpath.sim.experiments``). Defined here, below ``quadpath.plotting``, so that the figures draw it
without importing the experiments that make it (the flights themselves are ``quadpath.sim.FlightResult``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .simulation import FlightResult

__all__ = ["TableResult"]


@dataclass
class TableResult:
    """One reproduced table: rows (simulated, each with the paper's comparable values and the ratios), the
    paper's rows, trend checks, the headline and the flights."""

    name: str
    title: str
    rows: list[dict[str, Any]]
    paper: Any
    trends: list[dict[str, Any]]
    flights: dict[str, FlightResult] = field(default_factory=dict, repr=False)
    notes: list[str] = field(default_factory=list)
    headline: str = ""
    scan: list[tuple[float, float]] = field(default_factory=list)  # (V_d, RMSE) of the equal-RMSE search

    @property
    def reproduced(self) -> bool:
        return all(t["ok"] for t in self.trends)
