"""A motion that presses, taught by a scripted demonstration and run on the simulation: what the arm did, cycle by cycle."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from kinteach_gui import cli
from kinteach_gui.backends.protocol import CartesianTarget, ControlMode, WrenchSource
from kinteach_gui.backends.simulation import SimulationBackend
from kinteach_gui.core.errors import RobotConnectionError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.gate import CompliantLimits
from kinteach_gui.motion.contact_force import pressing_force
from kinteach_gui.motion.dtw import dtw
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, load_scene
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.teaching.learning import LearnParameters, learn
from kinteach_gui.teaching.planning import PlanRequest, plan_timed

UR5E = load_robot("ur5e")
LIMITS = CompliantLimits(tube_m=0.05, max_force_n=60.0)


@dataclasses.dataclass
class Taught:
    times: np.ndarray  # the demonstration's, from 0 [s]
    force: np.ndarray  # its pressing force [N]
    tcp: np.ndarray  # its TCP path (N, 3) [m]
    plan: JointPlan
    scene: Path  # the scene it was taught, checked and run in


def teach(folder: Path, demo: str, scene: Path, seconds: float) -> Taught:
    """Record the scripted ``demo`` on the UR5e, learn it with its contact force (100 bases), plan it at 2 ms."""
    out = folder / demo
    assert cli.main(["record", "--robot", "ur5e", "--demo", demo, "--out", str(out), "--seconds", str(seconds),
                     "--scene", str(scene)]) == 0
    demonstration = load_demonstration(out, UR5E.joint_names)
    result = learn(demonstration, LearnParameters(force=True, n_bases=100), UR5E, load_scene(scene))
    plan = plan_timed(result.motion, PlanRequest(dt=0.002), UR5E, load_scene(scene)).plan
    return Taught(result.times, result.demonstrated_force, result.demonstrated_tcp, plan, scene)


class PressingRun:
    """One execution of ``taught``'s plan, checked in its own scene and run in ``world`` (default: the same scene):
    the cell's model and the world differ where a test moves a surface. ``settings`` go to `Engine.execute_compliant`;
    ``bias`` [N] is a force on the tool no controller knows of; ``on_cycle(backend, engine)`` runs before each cycle."""

    def __init__(self, tmp_path: Path, taught: Taught, settings=None, world: Scene | None = None, on_cycle=None,
                 bias: np.ndarray | None = None) -> None:
        made: list[SimulationBackend] = []

        def factory(_settings):
            made.append(SimulationBackend("ur5e", world or load_scene(taught.scene), q0=taught.plan.positions[0],
                                          tcp_force_bias=bias))
            return made[-1]

        engine = Engine(factory, require_heartbeat=False)
        engine.connect(ConnectionSettings("ur5e", "sim", workspace=tmp_path, scene=taught.scene))
        try:
            verdict = engine.validate(taught.plan, limits=LIMITS)
            assert verdict.ok, verdict.report.first_violation
            backend = made[0]
            started: list[float] = []  # the backend's time of the run's first command
            command = backend.command

            def commanded(target):
                if not started and isinstance(target, CartesianTarget):
                    started.append(backend.latest_state().t)
                command(target)

            backend.command = commanded
            if on_cycle is not None:
                original = backend.sync

                def sync():
                    on_cycle(backend, engine)
                    return original()

                backend.sync = sync
            self.result = engine.wait_for_run(engine.execute_compliant(verdict.certified, hybrid=settings), 300,
                                              heartbeat=False)
        finally:
            engine.shutdown()
        start = started[0]
        states = [s for s in made[0].samples_since(start - 1e-9) if s.t <= start + self.result.duration_s + 0.01]
        self.t = np.array([s.t for s in states]) - states[0].t
        self.tcp = np.array([s.tcp_pose for s in states])
        self.force = pressing_force(self.tcp, np.array([s.wrench for s in states]))

    def aligned(self, taught: Taught, axes: slice = slice(0, 3)) -> tuple[float, float, np.ndarray, np.ndarray]:
        """Force RMS [N] and position RMS [m] after DTW on the TCP path's ``axes`` (every 5th sample), the aligned
        pairs' force errors [N] and their times in the demonstration [s]."""
        warping = dtw(self.tcp[::5, axes], taught.tcp[::5, axes])
        i, j = warping.path[:, 0], warping.path[:, 1]
        error = self.force[::5][i] - taught.force[::5][j]
        return float(np.sqrt(np.mean(error**2))), warping.rms, error, taught.times[::5][j]


def edges(taught: Taught) -> np.ndarray:
    """The demonstration's touch-downs and lift-offs [s]."""
    pressing = (taught.force > 0.5).astype(int)
    return taught.times[np.flatnonzero(np.diff(pressing))]


def steady(taught: Taught, when: np.ndarray, margin_s: float = 0.3) -> np.ndarray:
    """Which of the demonstration's times ``when`` are in steady contact: pressing, ``margin_s`` from any edge."""
    return (np.min(np.abs(when[:, None] - edges(taught)[None, :]), axis=1) > margin_s) & (
        np.interp(when, taught.times, taught.force) > 0.5)


class Sensorless:
    """The simulation, told to have no force-controlled axis, or no force sensor, or a sensor that fails mid-run, or
    one that reads 3 N of pressing that is not there."""

    def __init__(self, backend: SimulationBackend, change: str) -> None:
        self._backend, self._change, self._cycles = backend, change, 0

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def connect(self, *args, **kwargs):
        info = self._backend.connect(*args, **kwargs)
        if self._change == "no_force_axis":
            return dataclasses.replace(info, control_modes=info.control_modes - {ControlMode.FORCE_AXIS})
        if self._change == "no_sensor":
            return dataclasses.replace(info, wrench_source=WrenchSource.NONE)
        return info

    def command(self, target) -> None:
        """Without a force-controlled axis the robot refuses a target that asks for one (the engine must not send it)."""
        if self._change == "no_force_axis" and getattr(target, "force_axis", None) is not None:
            raise RobotConnectionError("this robot has no force-controlled axis")
        self._backend.command(target)

    def sync(self):
        state = self._backend.sync()
        self._cycles += 1
        if self._change == "nan" and self._cycles > 1500:
            return dataclasses.replace(state, wrench=np.full(6, np.nan))
        if self._change == "offset":  # a sensor 3 N off, as if pressed (the tool points down)
            return dataclasses.replace(state, wrench=state.wrench + np.array([0.0, 0.0, 3.0, 0.0, 0.0, 0.0]))
        return state
