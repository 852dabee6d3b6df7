"""Bench group ``refine``.

* ``rls_update_<n>d_us``: one recursive-least-squares update of a path correction (`RecursiveRefiner.update`,
  50 bases, 6 and 7 dimensions: a pose and a 7-joint arm), against refitting the same correction by batch
  least squares over the samples seen so far (500: 5 s at the 100 Hz the refinement updates at), which is
  what an update would cost without the recursion. The refinement updates at 100 Hz: the budget is 50 µs.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kinteach_gui.bench.results import BenchResult, best_seconds
from kinteach_gui.motion.refinement import RecursiveRefiner, ridge_correction


def run(repeat: int, quick: bool) -> Iterator[BenchResult]:
    rng = np.random.default_rng(5)
    updates = 200 if quick else 2000
    seen = 500
    for dims in (6, 7):
        refiner = RecursiveRefiner(dims, 50)
        u = rng.uniform(0.0, 1.0, updates)
        d = rng.normal(scale=1e-3, size=(updates, dims))

        def updates_run() -> None:
            for k in range(updates):
                refiner.update(u[k], d[k])

        per_update = best_seconds(updates_run, repeat) / updates
        history_u, history_d = rng.uniform(0.0, 1.0, seen), rng.normal(scale=1e-3, size=(seen, dims))
        best = best_seconds(lambda: ridge_correction(history_u, history_d, 50, 1.0), repeat)  # noqa: B023
        yield BenchResult(f"rls_update_{dims}d_us", per_update * 1e6, "us", "batch_refit_500_samples", best * 1e6,
                          {"dimensions": dims, "bases": 50, "updates": updates, "budget_us": 50, "statistic": "best"})
