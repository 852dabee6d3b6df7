"""What an adversarial review of the execution core found, each as a test that failed before its fix.

Look-alike plans and limits, a command that outlives its session, an acknowledge of a fault it
never saw, fast jogs, a stuck recorder at disconnect, a speed scaling that never quite reaches 0.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import InputError, RobotConnectionError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind, RunOutcome
from kinteach_gui.engine.gate import CompliantLimits
from kinteach_gui.engine.states import EngineState
from kinteach_gui.engine.tracker import TrackingLimits
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter


class _Wrapped:
    """The simulation with hooks: ``on_sync`` runs before each cycle, every command is counted."""

    def __init__(self, backend) -> None:
        self._backend = backend
        self.on_sync = None
        self.commands = 0
        self.scaling = 1.0

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def sync(self):
        if self.on_sync is not None:
            self.on_sync()
        return dataclasses.replace(self._backend.sync(), speed_scaling=self.scaling)

    def command(self, target):
        self.commands += 1
        self._backend.command(target)


def _engine(tmp_path: Path, wrap=_Wrapped, **kwargs) -> tuple[Engine, list]:
    """An engine on the unpaced simulation, each backend it makes wrapped in ``wrap``."""
    made: list = []

    def factory(settings):
        made.append(wrap(create_backend(settings, realtime=False)))
        return made[-1]

    engine = Engine(factory, require_heartbeat=False, **kwargs)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    return engine, made


def _out(engine: Engine, offset, duration: float = 2.0) -> JointPlan:
    q0 = engine.status.q
    t = np.linspace(0.0, duration, int(duration * 100) + 1)
    f = t / duration
    return JointPlan(t, q0 + np.outer(10 * f**3 - 15 * f**4 + 6 * f**5, offset), engine.model.joint_names)


def _certify(engine: Engine, plan: JointPlan, limits=None):
    verdict = engine.validate(plan, limits=limits)
    assert verdict.ok, verdict.report.first_violation
    return verdict.certified


class _ReadsDifferently:
    """A number that reads as the certified value the first time and as another one after."""

    def __init__(self, first: float, later: float) -> None:
        self.first, self.later, self.reads = first, later, 0

    def __float__(self) -> float:
        self.reads += 1
        return self.first if self.reads == 1 else self.later


def test_a_plan_that_reads_differently_the_second_time_is_not_streamed(tmp_path: Path) -> None:
    engine, _ = _engine(tmp_path)
    try:
        certified = _certify(engine, _out(engine, [0.4, 0, 0, 0, 0, 0]))
        positions = certified.plan.positions
        tricky = np.empty(positions.shape, dtype=object)
        for index, value in np.ndenumerate(positions):
            tricky[index] = _ReadsDifferently(float(value), float(value) - 0.8)

        @dataclasses.dataclass
        class LookAlike:
            times: object
            positions: object
            joint_names: tuple

        forged = dataclasses.replace(certified, plan=LookAlike(certified.plan.times, tricky, certified.plan.joint_names))
        with pytest.raises(ValidationFailed, match="not checked"):
            engine.execute(forged)
        assert engine.status.state is EngineState.IDLE
    finally:
        engine.shutdown()


def test_compliant_limits_changed_after_the_check_are_refused_and_the_engine_keeps_its_own(tmp_path: Path) -> None:
    engine, _ = _engine(tmp_path)
    try:
        limits = CompliantLimits(tube_m=0.02, max_force_n=150.0)
        certified = _certify(engine, _out(engine, [0.3, 0, 0, 0, 0, 0]), limits)
        object.__setattr__(certified.limits, "tube_m", 0.05)  # widened behind the gate's back
        with pytest.raises(ValidationFailed, match="not certified by this robot's gate"):
            engine.execute_compliant(certified)
        object.__setattr__(certified.limits, "tube_m", 0.5)  # beyond what any tube may be
        with pytest.raises(ValidationFailed, match="compliance limits changed after the check"):
            engine.execute_compliant(certified)
        object.__setattr__(certified.limits, "tube_m", 0.02)
        run_id = engine.execute_compliant(certified)
        object.__setattr__(certified.limits, "tube_m", 0.5)  # and after it was admitted
        engine.wait_until(lambda s: s.progress > 0.2, 30, heartbeat=False)
        tcp = engine.samples_since(0.0)[-1].tcp_pose[:3]
        engine.set_hand(tcp + [0.0, 0.0, 0.15], stiffness=200.0, on_tool=True)
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
        engine.set_hand(None)
    finally:
        engine.shutdown()
    assert result.outcome is RunOutcome.TUBE and "limit 20 mm" in result.reason


def test_a_motion_queued_when_the_session_ended_does_not_run_after_the_next_connect(tmp_path: Path) -> None:
    engine, made = _engine(tmp_path)
    try:
        q0 = engine.status.q.copy()
        certified = _certify(engine, _out(engine, [0.5, 0, 0, 0, 0, 0]))
        gate, entered = threading.Event(), threading.Event()

        def lose_the_link() -> None:
            entered.set()
            gate.wait(10)
            raise RobotConnectionError("link lost")

        made[0].on_sync = lose_the_link
        assert entered.wait(10)  # the engine thread is inside its cycle: the run waits in the queue
        run_id = engine.execute(certified)
        engine.set_freedrive(True)
        gate.set()
        engine.wait_until(lambda s: s.state is EngineState.DISCONNECTED, 10, heartbeat=False)
        result = engine.wait_for_run(run_id, 5, heartbeat=False)
        assert result.outcome is RunOutcome.CANCELLED and "the connection ended" in result.reason
        engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
        time.sleep(0.3)
        assert made[1].commands == 0 and engine.status.state is EngineState.IDLE  # no freedrive either
        assert np.abs(engine.status.q - q0).max() < 1e-3
    finally:
        engine.shutdown()


def test_commands_given_while_disconnected_do_not_act_on_connect(tmp_path: Path) -> None:
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.set_freedrive(True)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    try:
        time.sleep(0.2)
        assert engine.status.state is EngineState.IDLE
    finally:
        engine.shutdown()


def test_an_acknowledge_clears_only_the_fault_it_saw(tmp_path: Path) -> None:
    engine, made = _engine(tmp_path)
    try:
        engine.reset_fault()  # no fault: nothing to acknowledge, nothing queued
        made[0]._backend.fault("protective stop one")
        engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
        first = engine.status.fault_id
        engine.reset_fault()
        engine.wait_until(lambda s: s.state is EngineState.IDLE, 10, heartbeat=False)
        # an acknowledge of fault `first`, delivered after a second fault came: it must not clear the second
        held, entered = threading.Event(), threading.Event()

        def pause() -> None:
            entered.set()
            held.wait(10)

        made[0]._backend.fault("protective stop two")
        engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
        second = engine.status.fault_id
        assert second == first + 1
        made[0].on_sync = pause
        assert entered.wait(10)
        from kinteach_gui.engine.commands import CommandKind

        engine._commands.put(CommandKind.RESET_FAULT, first)  # what a stale acknowledge button would send
        made[0].on_sync = None
        held.set()
        refused = engine.wait_for_event(lambda e: e.kind is EventKind.REFUSED, 10, heartbeat=False)
        assert "no longer the robot's fault" in refused.detail
        assert engine.status.state is EngineState.FAULT and engine.status.fault_id == second
    finally:
        engine.shutdown()


@pytest.mark.parametrize("speed", [0.9, 0.25, 1e-12])
def test_jogs_and_approaches_are_slow(tmp_path: Path, speed: float) -> None:
    engine, made = _engine(tmp_path)
    try:
        target = engine.status.q + np.r_[0.3, 0, 0, 0, 0, 0]
        with pytest.raises(InputError, match="runs at 0.01 to 0.2 of the velocity limits"):
            engine.move_to(target, speed=speed)
        elsewhere = _certify(engine, JointPlan([0.0, 1.0], [target, target], engine.model.joint_names))
        with pytest.raises(InputError, match="runs at 0.01 to 0.2"):
            engine.move_to_start(elsewhere, approach_speed=speed)
        assert made[0].commands == 0
    finally:
        engine.shutdown()


class _StuckWriter(RecordingWriter):
    """A bag on a disk that hangs until ``release`` is set."""

    release = threading.Event()

    def write_block(self, *args, **kwargs) -> None:
        self.release.wait(60)


@pytest.fixture
def stuck_writer():
    _StuckWriter.release = threading.Event()
    yield _StuckWriter
    _StuckWriter.release.set()


def test_a_recorder_stuck_at_disconnect_delays_shutdown_boundedly_and_no_second_engine_runs_beside_it(
        tmp_path: Path, stuck_writer) -> None:
    release = stuck_writer.release
    engine, made = _engine(tmp_path)
    try:
        engine.start_recording(stuck_writer(tmp_path / "stuck", RecordingInfo("ur5", engine.model.joint_names, 500.0)))
        engine.wait_until(lambda s: s.recording, 10, heartbeat=False)
        time.sleep(0.2)
        engine.shutdown(timeout_s=1.0)  # the old thread may still be finishing its recording
        assert engine.status.state is not EngineState.IDLE or engine._thread is not None
        engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path), timeout_s=30)  # waits for the old thread
        alive = [t for t in threading.enumerate() if t.name == "kinteach-engine"]
        assert len(alive) == 1
        assert engine.status.state is EngineState.IDLE
    finally:
        release.set()
        engine.shutdown()


def test_a_speed_scaling_just_above_zero_is_a_fault_after_the_hold_limit(tmp_path: Path) -> None:
    engine, made = _engine(tmp_path, limits=TrackingLimits(hold_timeout=1.0))
    try:
        made[0].scaling = 1e-4  # a speed slider left at 0.01 %
        run_id = engine.execute(_certify(engine, _out(engine, [0.3, 0, 0, 0, 0, 0])))
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
        status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
    finally:
        engine.shutdown()
    assert result.outcome is RunOutcome.HELD_TOO_LONG and "speed scaling is 0.01 %" in status.message


def test_an_unpaced_recording_whose_disk_hangs_is_ended_within_seconds(tmp_path: Path, stuck_writer) -> None:
    """An unpaced simulation waits for its writer, but not for ever: STOP and the loop go on."""
    release = stuck_writer.release
    engine, made = _engine(tmp_path)
    try:
        since = engine.event_count
        engine.start_recording(stuck_writer(tmp_path / "stuck", RecordingInfo("ur5", engine.model.joint_names, 500.0)))
        engine.wait_until(lambda s: s.recording, 10, heartbeat=False)
        engine.wait_until(lambda s: not s.recording, 30, heartbeat=False)  # the queue filled; the wait gave up
        t = engine.status.t
        engine.wait_until(lambda s: s.t > t + 1.0, 10, heartbeat=False)  # the simulation runs on
        release.set()
        ended = engine.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 30, since=since, heartbeat=False)
    finally:
        release.set()
        engine.shutdown()
    assert "did not keep up" in ended.recording.error


def test_a_compliant_paths_orientation_never_flips_between_samples(tmp_path: Path, monkeypatch) -> None:
    """A tool pointing down has w ≈ 0: forward kinematics returns q or −q from one sample to the next."""
    from kinteach_gui.engine import engine as engine_module

    exact = engine_module.matrices_to_poses

    def flipping(transforms):
        poses = exact(transforms)
        poses[1::2, 3:] *= -1.0  # the same rotations, every other one written as −q
        return poses

    monkeypatch.setattr(engine_module, "matrices_to_poses", flipping)
    engine, made = _engine(tmp_path)
    try:
        certified = _certify(engine, _out(engine, [0.3, 0, 0, 0, 0, 0]), CompliantLimits(tube_m=0.05))
        queued = engine._admit(certified, 1.0)
        path = queued.tcp_path[:, 3:]
        assert np.einsum("ij,ij->i", path[1:], path[:-1]).min() > 0.99
        result = engine.wait_for_run(engine.execute_compliant(certified), 60, heartbeat=False)
    finally:
        engine.shutdown()
    assert result.completed, result.reason


class _Late:
    """The simulation as a robot whose client is late now and then: every ``every`` cycles,
    ``missed`` cycles arrive at once (the robot holding the last reference meanwhile)."""

    def __init__(self, backend, every: int = 20, missed: int = 6) -> None:
        self._backend = backend
        self.every, self.missed = every, missed
        self._waiting: list = []
        self._reference = None
        self.applied: list[np.ndarray] = []  # the reference in force at each robot cycle
        self.cycles: list[float] = []
        self._late = 0

    def __getattr__(self, name):
        return getattr(self._backend, name)

    @property
    def behind(self) -> int:
        return len(self._waiting)

    def sync(self):
        if not self._waiting:
            self._late += 1
            for _ in range(self.missed if self._late % self.every == 0 else 1):
                if self._reference is not None:
                    self.applied.append(self._reference)
                self._waiting.append(self._backend.sync())
                self.cycles.append(self._waiting[-1].t)
        return self._waiting.pop(0)

    def command(self, target):
        self._reference = np.array(target.q, copy=True)
        self._backend.command(target)


def test_a_late_client_acts_on_the_newest_cycle_and_never_sends_a_jump(tmp_path: Path) -> None:
    engine, made = _engine(tmp_path, wrap=_Late)
    try:
        plan = _out(engine, [0.5, -0.3, 0.3, 0.2, -0.2, 0.5])
        certified = _certify(engine, plan)
        result = engine.wait_for_run(engine.execute(certified), 30, heartbeat=False)
        seen = [s.t for s in engine.samples_since(made[0].cycles[0] - 1.0)]
    finally:
        engine.shutdown()
    late = made[0]
    assert result.outcome is RunOutcome.COMPLETED, result.reason
    # The plan's largest step in one cycle of the robot, and the steps the robot was given.
    dt = 1.0 / late.info.rate_hz
    largest = np.max(np.abs(np.diff(plan.positions, axis=0))) / np.min(np.diff(plan.times)) * dt
    steps = np.abs(np.diff(np.array(late.applied), axis=0)).max(axis=1)
    assert steps.max() <= 1.05 * largest + 1e-9, (steps.max(), largest)
    # Every cycle the robot measured was taken in (the ring, and so a recording, misses none).
    assert set([t for t in late.cycles if t <= max(seen)][-200:]) <= set(seen)
