"""The engine's recorder when the disk fails or falls behind, compliant motions within their tube, connecting."""

from __future__ import annotations

import dataclasses
import errno
import threading
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind, RunOutcome
from kinteach_gui.engine.gate import CompliantLimits
from kinteach_gui.engine.states import EngineState
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter


class _DiskFillsUp(RecordingWriter):
    """A recording whose disk is full after ``blocks`` writes (as ENOSPC would say)."""

    def __init__(self, path: Path, info: RecordingInfo, blocks: int) -> None:
        super().__init__(path, info)
        self.blocks = blocks

    def write_block(self, *args, **kwargs) -> None:
        if self.blocks <= 0:
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        self.blocks -= 1
        super().write_block(*args, **kwargs)


def _engine(tmp_path: Path, paced: bool = False, robot: str = "ur5") -> Engine:
    def factory(settings):
        backend = create_backend(settings, realtime=False)
        if paced:  # as a real robot: the control loop never waits for the disk
            backend = _Paced(backend)
        return backend

    engine = Engine(factory, require_heartbeat=False)
    engine.connect(ConnectionSettings(robot, "sim", workspace=tmp_path))
    return engine


class _Paced:
    def __init__(self, backend) -> None:
        self._backend = backend

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def connect(self, timeout_s, cancel=None):
        return dataclasses.replace(self._backend.connect(timeout_s, cancel), paced=True)

    @property
    def info(self):
        return dataclasses.replace(self._backend.info, paced=True)


def test_a_full_disk_ends_the_recording_with_the_reason_and_keeps_what_was_written(tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        writer = _DiskFillsUp(tmp_path / "full", RecordingInfo("ur5", engine.model.joint_names, 500.0), blocks=8)
        since = engine.event_count
        engine.run_demo("curve", 3.0, 0, writer)
        ended = engine.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 60, since=since, heartbeat=False)
        t_failed = engine.status.t
        engine.wait_until(lambda s: s.t > t_failed + 0.5, 30, heartbeat=False)  # the engine runs on
        status = engine.status
    finally:
        engine.shutdown()
    result = ended.recording
    assert not result.ok and "No space left on device" in result.error and str(tmp_path / "full") in result.error
    assert result.samples_written == 8 * 25 and "were written and kept" in ended.detail
    assert status.state is not EngineState.FAULT and not status.recording
    kept = load_demonstration(tmp_path / "full")
    assert len(kept.times) == 8 * 25


def test_a_disk_that_falls_behind_a_robot_ends_the_recording_not_the_control_loop(tmp_path: Path) -> None:
    release = threading.Event()

    class _Stuck(RecordingWriter):
        def write_block(self, *args, **kwargs) -> None:
            release.wait(60)  # a disk that hangs

    engine = _engine(tmp_path, paced=True)
    try:
        since = engine.event_count
        engine.start_recording(_Stuck(tmp_path / "stuck", RecordingInfo("ur5", engine.model.joint_names, 500.0)))
        t0 = engine.status.t
        engine.wait_until(lambda s: s.t > t0 + 12.0, 60, heartbeat=False)  # 12 s of cycles while the disk hangs
        assert not engine.status.recording
        release.set()
        ended = engine.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 30, since=since, heartbeat=False)
    finally:
        release.set()
        engine.shutdown()
    assert "did not keep up" in ended.recording.error
    assert ended.recording.samples_recorded <= 10 * 500 + 25  # the backlog was bounded at 10 s of samples


def test_the_cli_says_when_a_recording_could_not_be_written(tmp_path: Path, monkeypatch, capsys) -> None:
    calls = {"n": 0}
    original = RecordingWriter.write_block

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 4:
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(RecordingWriter, "write_block", failing)
    code = cli.main(["record", "--robot", "ur5", "--demo", "curve", "--out", str(tmp_path / "r"), "--seconds", "2"])
    captured = capsys.readouterr()
    assert code == 3 and "recorded" not in captured.out
    assert "No space left on device" in captured.err and "100 of" in captured.err and "written and kept" in captured.err


def _path_plan(engine: Engine, offset, duration: float = 3.0) -> JointPlan:
    q0 = engine.status.q
    t = np.linspace(0.0, duration, int(duration * 100) + 1)
    f = t / duration
    return JointPlan(t, q0 + np.outer(10 * f**3 - 15 * f**4 + 6 * f**5, offset), engine.model.joint_names)


def test_a_compliant_motion_follows_its_path_and_gives_way_within_its_tube(tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        plan = _path_plan(engine, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
        limits = CompliantLimits(tube_m=0.05, max_force_n=40.0)
        verdict = engine.validate(plan, limits=limits)
        assert verdict.ok, verdict.report.first_violation
        run_id = engine.execute_compliant(verdict.certified)
        engine.wait_until(lambda s: s.progress > 0.3, 30, heartbeat=False)
        tcp = engine.samples_since(0.0)[-1].tcp_pose[:3]
        engine.set_hand(tcp + [0.0, 0.0, 0.02], stiffness=500.0, on_tool=True)  # a person lifts the tool a little
        engine.wait_until(lambda s: s.progress > 0.6, 30, heartbeat=False)
        lifted = engine.samples_since(0.0)[-1].tcp_pose[2] - tcp[2]
        engine.set_hand(None)
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
    finally:
        engine.shutdown()
    assert 0.003 < lifted < 0.02  # the arm gave way: compliant (1000 N/m against the hand's 500 N/m)
    assert result.completed and result.kind.value == "compliant"


def test_pushing_a_compliant_motion_out_of_its_tube_stops_it_as_a_fault(tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        plan = _path_plan(engine, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0], duration=4.0)
        verdict = engine.validate(plan, limits=CompliantLimits(tube_m=0.02, max_force_n=150.0))
        run_id = engine.execute_compliant(verdict.certified)
        engine.wait_until(lambda s: s.progress > 0.2, 30, heartbeat=False)
        tcp = engine.samples_since(0.0)[-1].tcp_pose[:3]
        engine.set_hand(tcp + [0.0, 0.0, 0.15], stiffness=200.0, on_tool=True)  # pulled steadily off the path
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
        status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
        engine.set_hand(None)
    finally:
        engine.shutdown()
    assert result.outcome is RunOutcome.TUBE and "left its tube" in result.reason and "limit 20 mm" in result.reason
    assert "left its tube" in status.faults[0]


def test_a_compliant_motion_stops_when_the_force_on_the_tool_exceeds_its_limit(tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        plan = _path_plan(engine, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0], duration=4.0)
        verdict = engine.validate(plan, limits=CompliantLimits(tube_m=0.1, max_force_n=10.0))
        run_id = engine.execute_compliant(verdict.certified)
        engine.wait_until(lambda s: s.progress > 0.2, 30, heartbeat=False)
        tcp = engine.samples_since(0.0)[-1].tcp_pose[:3]
        engine.set_hand(tcp + [0.0, 0.0, 0.05], stiffness=2000.0, on_tool=True)
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
        engine.set_hand(None)
    finally:
        engine.shutdown()
    assert result.outcome is RunOutcome.TUBE and "force on the tool reached" in result.reason


def test_compliant_limits_are_bounded_by_the_safety_rules() -> None:
    with pytest.raises(InputError, match=r"tube_m must be in \(0, 0.1\]"):
        CompliantLimits(tube_m=0.3)
    with pytest.raises(InputError, match=r"max_speed_mps must be in \(0, 0.25\]"):
        CompliantLimits(max_speed_mps=0.5)


def test_a_compliant_path_keeps_its_tool_clear_of_the_scene_by_its_tube(tmp_path: Path) -> None:
    """With the shoulder lowered by 0.5 rad the gripper's fingers are 36 mm above the table."""
    engine = _engine(tmp_path)
    try:
        q = engine.model.home + np.r_[0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
        plan = JointPlan([0.0, 1.0], [q, q], engine.model.joint_names)
        stiff = engine.validate(plan)
        narrow = engine.validate(plan, limits=CompliantLimits(tube_m=0.02))  # needs 25 mm
        wide = engine.validate(plan, limits=CompliantLimits(tube_m=0.04))  # needs 45 mm
    finally:
        engine.shutdown()
    assert stiff.ok and narrow.ok
    assert not wide.ok and wide.certified is None
    assert "gripper_fingers and table come within 36" in wide.report.first_violation.message


class _Hangs:
    """A backend whose connect hangs until cancelled, and then until the test lets it go."""

    def __init__(self) -> None:
        self.entered = threading.Event()
        self.proceed = threading.Event()
        self.proceeded_in_time: bool | None = None

    def connect(self, timeout_s, cancel=None):
        from kinteach_gui.core.errors import ConnectionCancelled

        self.entered.set()
        cancel.wait(30)
        # A cancel_connect that waited for this thread would keep the test from setting `proceed`.
        self.proceeded_in_time = self.proceed.wait(5)
        raise ConnectionCancelled("cancelled while connecting")

    def disconnect(self) -> None:
        pass


def test_cancel_returns_at_once_and_the_attempt_reports_its_end(tmp_path: Path) -> None:
    backend = _Hangs()
    engine = Engine(lambda s: backend, require_heartbeat=False)
    heard: list[str] = []
    done = threading.Event()

    class Listener:
        def connection_progress(self, text):
            pass

        def connection_succeeded(self, summary):
            heard.append("succeeded")
            done.set()

        def connection_failed(self, reason):
            heard.append(f"failed: {reason}")
            done.set()

        def connection_cancelled(self):
            heard.append("cancelled")
            done.set()

    engine.start_connect(ConnectionSettings("ur5", "sim", workspace=tmp_path), Listener())
    assert backend.entered.wait(30)
    engine.cancel_connect()
    backend.proceed.set()  # reached only when cancel_connect returned without waiting for the attempt
    assert done.wait(30) and heard == ["cancelled"]
    assert backend.proceeded_in_time
    assert engine.status.state is EngineState.DISCONNECTED
    engine.shutdown()
