"""Bench group ``sim``: how much faster than real time the engine loop runs, headless.

``sim_realtime_factor``: a UR5 in freedrive guided by the simulated hand through the
pick-and-place demonstration, recorded — physics, controller, operator and recorder (an
in-memory sink, as the engine hands samples to a recorder thread) — simulated seconds per
wall second. Baseline ``bare_mj_step``: MuJoCo stepping the same model alone. A bag on disk is
a separate number (``storage`` group), since writing runs in its own thread.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import mujoco

from kinteach_gui.backends.registry import create_backend
from kinteach_gui.backends.simulation import TIMESTEP
from kinteach_gui.bench.results import BenchResult
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.robot.mjcf import build_mjcf
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene


class _CountingSink:
    def __init__(self) -> None:
        self.samples = 0

    def write_sample(self, *args, **kwargs) -> None:
        self.samples += 1

    def close(self) -> None:
        pass


def engine_factor(seconds: float) -> tuple[float, int]:
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=Path.cwd()))
    sink = _CountingSink()
    try:
        started = time.perf_counter()
        engine.run_demo("pick_place", seconds, 1, sink)
        engine.wait_until(lambda s: s.message == "demonstration finished", 600, heartbeat=False)
        wall = time.perf_counter() - started
    finally:
        engine.shutdown()
    return sink.samples * TIMESTEP / wall, sink.samples


def bare_factor(seconds: float) -> float:
    model = mujoco.MjModel.from_xml_string(build_mjcf(load_robot("ur5"), default_scene(), TIMESTEP))
    data = mujoco.MjData(model)
    data.qpos[:] = load_robot("ur5").home
    steps = int(seconds / TIMESTEP)
    started = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps * TIMESTEP / (time.perf_counter() - started)


def run(repeat: int, quick: bool = False) -> Iterator[BenchResult]:
    seconds = 2.0 if quick else 10.0
    runs = [engine_factor(seconds) for _ in range(max(1, repeat // 2))]
    value, samples = max(runs)
    baseline = max(bare_factor(seconds) for _ in range(max(1, repeat // 2)))
    yield BenchResult("sim_realtime_factor", value, "x", "bare_mj_step", baseline,
                      {"robot": "ur5", "simulated_s": samples * TIMESTEP, "rate_hz": 1 / TIMESTEP, "statistic": "best",
                       "note": "ratio = baseline/value: how many times slower than MuJoCo alone"})
