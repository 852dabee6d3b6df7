"""Bench group ``ur``: connecting to a Universal Robots controller (the loopback emulator, UR5e at 500 Hz).

``ur_connect_s``: `URBackend.connect` until the first measured cycle — the driver process
starts, checks the controller through the dashboard, opens ur-rtde's two interfaces, uploads
the script and arms the watchdog. Baseline ``bare_ur_rtde_connect``: constructing ur-rtde's
receive and control interfaces directly in this process, against the same controller.
``ur_missed_cycles_pct``: controller cycles that never reached `sync` while streaming a
reference for a few seconds; baseline: a bare ur-rtde loop polling the time stamp.
Needs the UR ports 29999, 30003 and 30004 on 127.0.0.1 free.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from kinteach_gui.backends.protocol import JointTarget
from kinteach_gui.backends.ur.backend import URBackend
from kinteach_gui.backends.ur.driver import OUTPUTS
from kinteach_gui.backends.ur.emulator_process import EmulatorProcess
from kinteach_gui.bench.results import BenchResult

ROBOT = "ur5e"


def _kinteach_connect() -> tuple[float, URBackend]:
    backend = URBackend(ROBOT, "127.0.0.1")
    started = time.perf_counter()
    backend.connect(20.0)
    return time.perf_counter() - started, backend


def _bare_connect() -> float:
    import rtde_control
    import rtde_receive

    started = time.perf_counter()
    receive = rtde_receive.RTDEReceiveInterface("127.0.0.1", 500.0, OUTPUTS)
    control = rtde_control.RTDEControlInterface("127.0.0.1", 500.0)
    elapsed = time.perf_counter() - started
    control.disconnect()
    receive.disconnect()
    return elapsed


def _missed_streaming(backend: URBackend, seconds: float) -> float:
    q0 = backend.sync().q
    stamps = []
    for i in range(int(seconds * 500)):
        backend.command(JointTarget.of(q0 + 0.05 * np.sin(i / 250.0)))
        stamps.append(backend.sync().t)
    steps = np.round(np.diff(stamps) * 500.0)
    return 100.0 * float(np.sum(steps - 1)) / float(np.sum(steps))


def _missed_bare(seconds: float) -> float:
    import rtde_receive

    receive = rtde_receive.RTDEReceiveInterface("127.0.0.1", 500.0, OUTPUTS)
    try:
        stamps = [receive.getTimestamp()]
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t = receive.getTimestamp()
            if t != stamps[-1]:
                stamps.append(t)
            time.sleep(0.0002)
    finally:
        receive.disconnect()
    steps = np.round(np.diff(stamps) * 500.0)
    return 100.0 * float(np.sum(steps - 1)) / float(np.sum(steps))


def run(repeat: int, quick: bool) -> Iterator[BenchResult]:
    seconds = 1.0 if quick else 4.0
    runs = 1 if quick else max(1, min(repeat, 3))
    with EmulatorProcess(ROBOT):
        ours, bare, missed = [], [], []
        for _ in range(runs):
            elapsed, backend = _kinteach_connect()
            ours.append(elapsed)
            try:
                missed.append(_missed_streaming(backend, seconds))
            finally:
                backend.disconnect()
            bare.append(_bare_connect())
        bare_missed = _missed_bare(seconds)
    yield BenchResult("ur_connect_s", min(ours), "s", "bare_ur_rtde_connect", min(bare),
                      {"robot": ROBOT, "runs": runs, "statistic": "best of runs"})
    yield BenchResult("ur_missed_cycles_pct", max(min(missed), 0.01), "%", "bare_ur_rtde_poll_loop",
                      max(bare_missed, 0.01), {"rate_hz": 500, "seconds": seconds, "floor": 0.01,
                                               "note": "the emulator is Python: its own jitter is in both numbers"})
