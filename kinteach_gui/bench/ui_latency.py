"""Bench group ``ui_latency``: how late the GUI's event loop runs while recording at 500 Hz.

The app's main window (Record tab in front) records the scripted pick-and-place from the
real-time simulation; a 10 ms precise timer measures how late each of its ticks fires
(``lateness = interval - 10 ms``). ``ui_latency_p99_ms`` / ``_p50_ms`` with every live plot on
(joints, wrench, TCP path, robot view) against the same recording with the Record tab's live
plots off, in the same run. Each measurement runs `kinteach_gui.ui.latency` in a process of
its own on the platform of this one (``QT_QPA_PLATFORM``; offscreen by default).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator

import numpy as np

from kinteach_gui.bench.results import BenchResult


def lateness(seconds: float, live_plots: bool) -> np.ndarray:
    """Lateness [s] of each 10 ms tick while recording, plots on or off."""
    env = {**os.environ, "QT_QPA_PLATFORM": os.environ.get("QT_QPA_PLATFORM", "offscreen")}
    done = subprocess.run([sys.executable, "-m", "kinteach_gui.ui.latency", str(seconds), "on" if live_plots else "off"],
                          capture_output=True, text=True, timeout=120 + 4 * seconds, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"the latency probe failed: {done.stderr.strip()[-2000:]}")
    return np.array(json.loads(done.stdout.strip().splitlines()[-1]))


def run(repeat: int, quick: bool) -> Iterator[BenchResult]:
    seconds = 3.0 if quick else 8.0
    on, off = lateness(seconds, True), lateness(seconds, False)
    params = {"seconds": seconds, "tick_ms": 10.0, "robot": "ur5e", "rate_hz": 500, "ticks": len(on),
              "platform": os.environ.get("QT_QPA_PLATFORM", "offscreen")}
    for q in (50, 99):
        yield BenchResult(f"ui_latency_p{q}_ms", float(np.percentile(on, q) * 1000), "ms", f"plots_off_p{q}_ms",
                          float(np.percentile(off, q) * 1000), params)
