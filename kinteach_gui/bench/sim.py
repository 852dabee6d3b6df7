"""Bench group ``sim``: how much faster than real time the engine loop runs, headless.

``sim_realtime_factor``: a UR5 in freedrive guided by the simulated hand through the
pick-and-place demonstration and recorded into a bag on disk — physics, controller,
operator, engine and the recorder thread writing the bag — simulated seconds per wall
second, until the bag is closed. Baseline ``bare_mj_step``: MuJoCo stepping the same model
alone, in the same run.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import mujoco

from kinteach_gui.backends.registry import create_backend
from kinteach_gui.backends.simulation import TIMESTEP
from kinteach_gui.bench.results import BenchResult
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind
from kinteach_gui.robot.mjcf import build_mjcf
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter


def engine_factor(seconds: float) -> tuple[float, int]:
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    with tempfile.TemporaryDirectory() as folder:
        engine.connect(ConnectionSettings("ur5", "sim", workspace=Path(folder)))
        writer = RecordingWriter(Path(folder) / "bench", RecordingInfo("ur5", engine.model.joint_names, 1 / TIMESTEP))
        try:
            since = engine.event_count
            started = time.perf_counter()
            engine.run_demo("pick_place", seconds, 1, writer)
            ended = engine.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 600, since=since, heartbeat=False)
            wall = time.perf_counter() - started
        finally:
            engine.shutdown()
    samples = ended.recording.samples_written
    return samples * TIMESTEP / wall, samples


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
                       "recorder": "bag on disk (sqlite3)",
                       "note": "ratio = baseline/value: how many times slower than MuJoCo alone"})
