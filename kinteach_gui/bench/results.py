"""Timing helpers and the JSON line every benchmark prints."""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True, slots=True)
class BenchResult:
    """One measurement next to its baseline, measured in the same run on the same input.

    ``ratio`` is ``baseline_value / value``: above 1 means faster than the baseline (for times).
    """

    name: str
    value: float
    unit: str
    baseline: str
    baseline_value: float
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def ratio(self) -> float:
        return self.baseline_value / self.value if self.value else float("inf")

    def to_json(self) -> str:
        return json.dumps(
            {
                "name": self.name,
                "value": round(self.value, 6),
                "unit": self.unit,
                "baseline": self.baseline,
                "baseline_value": round(self.baseline_value, 6),
                "ratio": float(f"{self.ratio:.4g}"),  # 4 significant digits: a ratio of 0.04 keeps 0.1 %
                "params": self.params,
            }
        )


def median_ms(action: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``action`` over ``repeat`` runs [ms]."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        action()
        times.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(times)


def best_seconds(action: Callable[[], object], repeat: int) -> float:
    """Shortest wall time of ``action`` over ``repeat`` runs [s] (the least disturbed run)."""
    best = float("inf")
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        action()
        best = min(best, time.perf_counter() - start)
    return best
