"""The engine: recording scripted demos, the validation gate, execution, STOP, a held arm, the heartbeat."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.backends.protocol import Mode
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine, EngineState
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, scene_from_dict
from kinteach_gui.robot.validation import PlanValidator
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter

UR5 = load_robot("ur5")
PEN_SCENE = Path(__file__).resolve().parents[2] / "resources" / "scenes" / "pen.yaml"


class Events:
    def __init__(self) -> None:
        self.events: list[tuple[str, str]] = []
        self.states: list[EngineState] = []

    def engine_status(self, status) -> None:
        self.states.append(status.state)

    def engine_event(self, kind: str, detail: str) -> None:
        self.events.append((kind, detail))


@pytest.fixture
def engine(tmp_path: Path):
    events = Events()
    made = Engine(lambda s: create_backend(s, realtime=False), events, require_heartbeat=True)
    made.events = events
    made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    yield made
    made.shutdown()


def certified(plan: JointPlan, scene=None):
    report = PlanValidator(UR5, scene or default_scene()).validate(plan)
    assert report.ok, report.first_violation
    return report.certificate


def away_and_back(engine: Engine, offset, duration: float = 2.0) -> JointPlan:
    q0 = engine.status.q
    t = np.linspace(0.0, duration, int(duration * 100) + 1)
    s = np.sin(np.pi * t / duration) ** 2  # out and back, from rest to rest
    return JointPlan(t, q0 + np.outer(s, offset), UR5.joint_names)


@pytest.mark.parametrize(("name", "scene"), [("pick_place", None), ("curve", None), ("write", PEN_SCENE)])
def test_a_scripted_demonstration_is_recorded_at_500_hz(tmp_path: Path, name: str, scene) -> None:
    made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path, scene=scene))
    try:
        writer = RecordingWriter(tmp_path / name, RecordingInfo("ur5", UR5.joint_names, 500.0))
        made.run_demo(name, 4.0, seed=3, sink=writer)
        made.wait_until(lambda s: s.message == "demonstration finished", 120, heartbeat=False)
    finally:
        made.shutdown()
    demo = load_demonstration(tmp_path / name)
    expected = (4.0 + 1.5) * 500  # the approach, then the demonstration
    assert abs(len(demo.times) - expected) <= 2
    assert np.allclose(np.diff(demo.times), 0.002, atol=1e-9)  # no dropped sample
    assert demo.notes == ()
    assert np.max(np.ptp(demo.tcp_pose[:, :3], axis=0)) > 0.05  # the hand moved the arm
    if name == "write":
        writing = demo.times > 2.0
        assert np.mean(demo.wrench[writing, 2]) > 0.5  # the table pushes back on the pen
        assert np.abs(demo.tcp_pose[writing, 2]).max() < 0.01  # the pen stays on the table


def test_demonstrations_are_deterministic(tmp_path: Path) -> None:
    runs = []
    for k in range(2):
        made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
        made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
        try:
            writer = RecordingWriter(tmp_path / f"run{k}", RecordingInfo("ur5", UR5.joint_names, 500.0))
            made.run_demo("curve", 2.0, seed=7, sink=writer)
            made.wait_until(lambda s: s.message == "demonstration finished", 60, heartbeat=False)
        finally:
            made.shutdown()
        runs.append(load_demonstration(tmp_path / f"run{k}").positions)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_validated_plan_executes_with_small_tracking_error(engine: Engine) -> None:
    plan = away_and_back(engine, [0.4, -0.3, 0.3, 0.4, 0.4, 0.5])
    engine.execute(plan, certified(plan))
    engine.wait_until(lambda s: s.message == "execution finished", 60)
    result = engine.last_result
    assert result.completed and result.max_tracking_error < 0.01 and result.stalled_cycles == 0
    assert np.abs(engine.status.q - plan.positions[-1]).max() < 0.01


def test_unchecked_edited_and_stale_start_plans_are_refused(engine: Engine) -> None:
    plan = away_and_back(engine, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValidationFailed, match="was not checked"):
        engine.execute(plan, None)
    certificate = certified(plan)
    edited = JointPlan(plan.times, plan.positions + np.r_[0, 0, 0, 0, 0, 1e-6], plan.joint_names)
    with pytest.raises(ValidationFailed, match="changed after it was checked"):
        engine.execute(edited, certificate)
    elsewhere = JointPlan(plan.times, plan.positions + 0.05, plan.joint_names)
    with pytest.raises(ValidationFailed, match="not at the plan's start .* move to the start first"):
        engine.execute(elsewhere, certified(elsewhere))
    pen = scene_from_dict({"schema_version": 1, "table": {"size": [1.0, 1.0]}})
    with pytest.raises(ValidationFailed, match="another robot model, scene"):
        engine.execute(plan, certified(plan, pen))
    unsafe = JointPlan(plan.times, np.tile([0, -0.3, 1.6, -1.57, -1.57, 0], (len(plan.times), 1)), plan.joint_names)
    with pytest.raises(ValidationFailed, match="not safe"):
        engine.execute(unsafe, certificate)
    assert engine.status.state is EngineState.IDLE  # nothing moved


def test_move_to_start_then_execute(engine: Engine) -> None:
    plan = away_and_back(engine, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    elsewhere = JointPlan(plan.times, plan.positions + np.r_[0.3, -0.1, 0.1, 0, 0, 0], plan.joint_names)
    approach = engine.move_to_start(elsewhere, then_execute=certified(elsewhere))
    assert approach.duration >= 1.0
    engine.wait_until(lambda s: s.message == "execution finished" and engine.last_result.samples > 600, 60)
    assert np.abs(engine.status.q - elsewhere.positions[-1]).max() < 0.01


def test_stop_halts_within_one_cycle(engine: Engine) -> None:
    plan = away_and_back(engine, [0.8, 0.0, 0.0, 0.0, 0.0, 0.0], duration=4.0)
    engine.execute(plan, certified(plan))
    engine.wait_until(lambda s: s.progress > 0.2, 30)
    stopped_at = engine.status.t
    engine.stop()
    engine.wait_until(lambda s: s.state is EngineState.STOPPING or s.message == "stopped", 10)
    engine.wait_until(lambda s: s.message == "stopped", 10)
    assert engine.status.state is EngineState.IDLE
    after = engine.samples_since(stopped_at)
    first_hold = next(i for i, s in enumerate(after) if s.mode is Mode.HOLD)
    assert first_hold <= 12  # the stop is seen within a cycle; the GUI's view lags by up to its 0.02 s update
    assert ("execution_stopped", "stopped by STOP") in engine.events.events
    engine.wait_until(lambda s: s.t > stopped_at + 0.5, 10)
    assert np.abs(engine.samples_since(stopped_at + 0.4)[-1].qd).max() < 0.02


def test_a_held_arm_stalls_the_plan_which_resumes_on_release(engine: Engine) -> None:
    plan = away_and_back(engine, [0.6, 0.0, 0.0, 0.0, 0.0, 0.0], duration=3.0)
    engine.execute(plan, certified(plan))
    engine.wait_until(lambda s: s.progress > 0.15, 30)
    grip = engine.samples_since(0.0)[-1].tcp_pose[:3]
    engine.set_hand(grip, stiffness=20000.0)  # someone grabs the tool and holds it
    engine.wait_until(lambda s: engine.last_result is None and s.tracking_error > 0.04, 30)
    held = engine.status.progress
    t_held = engine.status.t
    engine.wait_until(lambda s: s.t > t_held + 1.0, 30)
    assert engine.status.progress == pytest.approx(held, abs=0.02)  # waited instead of pulling
    engine.set_hand(None)  # let go
    engine.wait_until(lambda s: s.message == "execution finished", 60)
    assert engine.last_result.completed and engine.last_result.stalled_cycles > 100
    assert np.abs(engine.status.q - plan.positions[-1]).max() < 0.01


def test_a_missing_heartbeat_stops_motion(engine: Engine) -> None:
    # Long enough that the watchdog (HEARTBEAT_TIMEOUT of wall time; the simulation runs unpaced) fires mid-plan.
    plan = away_and_back(engine, [0.5, 0.0, 0.0, 0.0, 0.0, 0.0], duration=60.0)
    engine.execute(plan, certified(plan))
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING, 10)
    status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
    assert status.faults == ("heartbeat lost",) and not engine.last_result.completed
    with pytest.raises(ValidationFailed, match="in a fault .heartbeat lost.; acknowledge it"):
        engine.execute(plan, certified(plan))  # nothing runs until the operator acknowledges
    assert engine.status.state is EngineState.FAULT  # and nothing resumes by itself
    engine.reset_fault()
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 10)


def test_a_backend_fault_is_shown_and_not_cleared(engine: Engine) -> None:
    engine._backend.fault("protective stop")
    status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10)
    assert "protective stop" in status.message
    engine.set_freedrive(True)
    engine.wait_until(lambda s: any(k == "refused" for k, _ in engine.events.events), 10)
    assert engine.status.state is EngineState.FAULT
    engine.reset_fault()
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 10)


class _ScaledSimulation:
    """The simulation, reporting the controller speed scaling a test sets (as a UR's slider would)."""

    def __init__(self, backend) -> None:
        self._backend = backend
        self.scaling = 1.0

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def sync(self):
        return dataclasses.replace(self._backend.sync(), speed_scaling=self.scaling)


def test_the_plan_time_advances_with_the_controllers_speed_scaling(tmp_path: Path) -> None:
    backends = []

    def factory(settings):
        backends.append(_ScaledSimulation(create_backend(settings, realtime=False)))
        return backends[0]

    engine = Engine(factory, require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    try:
        backend = backends[0]
        plan = away_and_back(engine, [0.3, 0, 0, 0, 0, 0], duration=1.0)
        backend.scaling = 0.5
        engine.execute(plan, certified(plan))
        engine.wait_until(lambda s: s.message == "execution finished", 60, heartbeat=False)
        half = engine.last_result.samples
        backend.scaling = 0.0  # slider at 0: the plan's time stands still, no reference jumps ahead
        engine.execute(plan, certified(plan))
        engine.wait_until(lambda s: s.state is EngineState.EXECUTING, 5, heartbeat=False)
        time.sleep(0.3)
        frozen = engine.status
        assert frozen.progress == 0.0 and np.abs(frozen.q - plan.positions[0]).max() < 2e-3
        backend.scaling = 1.0
        engine.wait_until(lambda s: s.message == "execution finished", 60, heartbeat=False)
        result = engine.last_result
    finally:
        engine.shutdown()
    assert abs(half - 1000) < 60  # 1 s of plan at half the speed: about 1,000 cycles of 2 ms
    assert result.completed and result.max_tracking_error < 0.01


def test_a_fault_during_execution_ends_the_run_with_its_cause(engine: Engine) -> None:
    plan = away_and_back(engine, [0.4, 0, 0, 0, 0, 0], duration=4.0)
    engine.execute(plan, certified(plan))
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING and s.progress > 0.1, 30)
    engine._backend.fault("protective stop: joint 2 torque")
    engine.wait_until(lambda s: s.state is EngineState.FAULT, 10)
    result = engine.last_result
    assert result is not None and not result.completed
    assert result.reason == "robot fault: protective stop: joint 2 torque"
    assert ("execution_stopped", result.reason) in engine.events.events  # the screens learn that the run ended
