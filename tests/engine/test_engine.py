"""The engine: recording scripted demos, the validation gate, execution, STOP, a held arm, the heartbeat."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.backends.operator import APPROACH_S, SETTLE_S, WRITE_APPROACH_S
from kinteach_gui.backends.protocol import Mode
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import EngineRefused, RobotConnectionError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind, RunOutcome
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter

UR5 = load_robot("ur5")
PEN_SCENE = Path(__file__).resolve().parents[2] / "resources" / "scenes" / "pen.yaml"


class Events:
    def __init__(self) -> None:
        self.events = []
        self.states: list[EngineState] = []

    def engine_status(self, status) -> None:
        self.states.append(status.state)

    def engine_event(self, event) -> None:
        self.events.append(event)

    def kinds(self) -> list[EventKind]:
        return [e.kind for e in self.events]


@pytest.fixture
def engine(tmp_path: Path):
    events = Events()
    made = Engine(lambda s: create_backend(s, realtime=False), events, require_heartbeat=True)
    made.events = events
    made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    yield made
    made.shutdown()


def certify(engine: Engine, plan: JointPlan):
    verdict = engine.validate(plan)
    assert verdict.ok, verdict.report.first_violation
    return verdict.certified


def away_and_back(engine: Engine, offset, duration: float = 2.0) -> JointPlan:
    q0 = engine.status.q
    t = np.linspace(0.0, duration, int(duration * 100) + 1)
    s = np.sin(np.pi * t / duration) ** 2  # out and back, from rest to rest
    return JointPlan(t, q0 + np.outer(s, offset), UR5.joint_names)


def out_to(engine: Engine, offset, duration: float = 2.0) -> JointPlan:
    q0 = engine.status.q
    t = np.linspace(0.0, duration, int(duration * 100) + 1)
    f = t / duration
    s = 10 * f**3 - 15 * f**4 + 6 * f**5
    return JointPlan(t, q0 + np.outer(s, offset), UR5.joint_names)


@pytest.mark.parametrize(("name", "scene"), [("pick_place", None), ("curve", None), ("write", PEN_SCENE)])
def test_a_scripted_demonstration_is_recorded_at_500_hz(tmp_path: Path, name: str, scene) -> None:
    made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path, scene=scene))
    try:
        writer = RecordingWriter(tmp_path / name, RecordingInfo("ur5", UR5.joint_names, 500.0))
        since = made.event_count
        made.run_demo(name, 4.0, seed=3, sink=writer)
        ended = made.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 120, since=since, heartbeat=False)
    finally:
        made.shutdown()
    assert ended.recording.ok and ended.recording.samples_written == ended.recording.samples_recorded
    demo = load_demonstration(tmp_path / name)
    approach = WRITE_APPROACH_S if name == "write" else APPROACH_S
    expected = (approach + 4.0 + SETTLE_S) * 500  # the approach, the demonstration, the hold at its end
    assert abs(len(demo.times) - expected) <= 2 and len(demo.times) == ended.recording.samples_written
    assert np.allclose(np.diff(demo.times), 0.002, atol=1e-9)  # no dropped sample
    assert demo.notes == ()
    assert np.max(np.ptp(demo.tcp_pose[:, :3], axis=0)) > 0.05  # the hand moved the arm
    if name == "write":
        pressed = demo.wrench[:, 2] > 0.5  # the table pushes back on the pen ...
        assert np.abs(demo.tcp_pose[pressed, 2]).max() < 0.002  # ... where it is on the table
        touch_downs = np.flatnonzero(np.diff(pressed.astype(int)) == 1)
        assert len(touch_downs) == 3 and np.all(np.diff(demo.times[touch_downs]) > 0.5)  # three strokes, lifted between
        assert demo.tcp_pose[pressed.argmax() - 500:pressed.argmax() - 250, 2].min() > 0.001  # in the air before


def test_demonstrations_are_deterministic(tmp_path: Path) -> None:
    runs = []
    for k in range(2):
        made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
        made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
        try:
            writer = RecordingWriter(tmp_path / f"run{k}", RecordingInfo("ur5", UR5.joint_names, 500.0))
            since = made.event_count
            made.run_demo("curve", 2.0, seed=7, sink=writer)
            made.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 60, since=since, heartbeat=False)
        finally:
            made.shutdown()
        runs.append(load_demonstration(tmp_path / f"run{k}").positions)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_certified_plan_executes_with_small_tracking_error(engine: Engine) -> None:
    plan = away_and_back(engine, [0.4, -0.3, 0.3, 0.4, 0.4, 0.5])
    result = engine.wait_for_run(engine.execute(certify(engine, plan)), 60)
    assert result.completed and result.max_tracking_error < 0.01 and result.stalled_cycles == 0
    assert result.samples_executed == result.samples_total == len(plan.times)
    assert np.abs(engine.status.q - plan.positions[-1]).max() < 0.01
    # The run's result is an event; the status snapshot that says IDLE is published just after it.
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 10)


def test_the_plan_runs_in_the_robots_joint_order_whatever_the_columns(engine: Engine) -> None:
    """A plan with the bag's alphabetical columns: the gate orders it once, and that is what runs."""
    plan = out_to(engine, [0.3, -0.2, 0.25, 0.1, -0.15, 0.2])
    order = np.argsort(plan.joint_names)  # elbow, shoulder_lift, shoulder_pan, wrist_1, wrist_2, wrist_3
    shuffled = JointPlan(plan.times, plan.positions[:, order], tuple(np.array(plan.joint_names)[order]))
    certified = certify(engine, shuffled)
    assert certified.plan.joint_names == UR5.joint_names
    np.testing.assert_array_equal(certified.plan.positions, plan.positions)
    result = engine.wait_for_run(engine.execute(certified), 60)
    assert result.completed
    goal_by_name = dict(zip(shuffled.joint_names, shuffled.positions[-1], strict=True))
    final_by_name = dict(zip(result.joint_names, result.final_q, strict=True))
    assert max(abs(final_by_name[n] - goal_by_name[n]) for n in UR5.joint_names) < 0.01


def test_a_checked_plan_cannot_change_after_the_check(engine: Engine) -> None:
    plan_array = out_to(engine, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0]).positions.copy()
    times = np.linspace(0.0, 2.0, len(plan_array))
    original = plan_array.copy()
    plan = JointPlan(times, plan_array, UR5.joint_names)
    certified = certify(engine, plan)
    plan_array[:, 1:3] = [-0.3, 1.6]  # the caller writes into the array the plan was made of: forearm into the table
    np.testing.assert_array_equal(certified.plan.positions, original)  # the plan owns a copy
    np.testing.assert_array_equal(plan.positions, original)
    certified.plan.positions.setflags(write=True)  # deliberately, through numpy
    certified.plan.positions[-1, 0] += 0.2
    with pytest.raises(ValidationFailed, match="changed after it was checked"):
        engine.execute(certified)
    assert engine.status.state is EngineState.IDLE


def test_unchecked_forged_foreign_and_stale_start_plans_are_refused(engine: Engine, tmp_path: Path) -> None:
    plan = away_and_back(engine, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValidationFailed, match="was not checked"):
        engine.execute(plan)
    certified = certify(engine, plan)
    forged = dataclasses.replace(certified, seal="0" * 64)
    with pytest.raises(ValidationFailed, match="not certified by this robot's gate"):
        engine.execute(forged)
    other = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    other.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    try:
        with pytest.raises(ValidationFailed, match="not certified by this robot's gate"):
            engine.execute(certify(other, plan))
    finally:
        other.shutdown()
    pen = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    pen.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path, scene=PEN_SCENE))
    try:
        with pytest.raises(ValidationFailed, match="another robot model, scene"):
            engine.execute(certify(pen, plan))
    finally:
        pen.shutdown()
    elsewhere = JointPlan(plan.times, plan.positions + 0.05, plan.joint_names)
    with pytest.raises(ValidationFailed, match="not at the plan's start .* move to the start first"):
        engine.execute(certify(engine, elsewhere))
    unsafe = JointPlan(plan.times, np.tile([0, -0.3, 1.6, -1.57, -1.57, 0], (len(plan.times), 1)), plan.joint_names)
    verdict = engine.validate(unsafe)
    assert not verdict.ok and verdict.certified is None and "table" in verdict.report.first_violation.message
    assert engine.status.state is EngineState.IDLE  # nothing moved


def test_move_to_start_then_execute(engine: Engine) -> None:
    plan = away_and_back(engine, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    elsewhere = JointPlan(plan.times, plan.positions + np.r_[0.3, -0.1, 0.1, 0, 0, 0], plan.joint_names)
    ticket = engine.move_to_start(certify(engine, elsewhere))
    assert ticket.approach.duration >= 1.0
    approach = engine.wait_for_run(ticket.approach_id, 60)
    result = engine.wait_for_run(ticket.plan_id, 60)
    assert approach.completed and approach.kind.value == "approach" and result.completed
    assert np.abs(engine.status.q - elsewhere.positions[-1]).max() < 0.01


def test_a_jog_is_a_checked_slow_move(engine: Engine) -> None:
    target = engine.status.q + np.r_[0.2, 0.0, 0.0, 0.0, 0.0, 0.3]
    result = engine.wait_for_run(engine.move_to(target), 60)
    assert result.completed and np.abs(engine.status.q - target).max() < 0.01
    with pytest.raises(ValidationFailed, match="move to the target is not safe"):
        engine.move_to(np.array([0, -0.3, 1.6, -1.57, -1.57, 0]))  # the forearm in the table


def test_stop_halts_within_one_cycle_and_the_certificate_is_void(engine: Engine) -> None:
    plan = away_and_back(engine, [0.8, 0.0, 0.0, 0.0, 0.0, 0.0], duration=4.0)
    certified = certify(engine, plan)
    run_id = engine.execute(certified)
    engine.wait_until(lambda s: s.progress > 0.2, 30)
    stopped_at = engine.status.t
    engine.stop()
    result = engine.wait_for_run(run_id, 10)
    assert result.outcome is RunOutcome.STOPPED
    engine.wait_for_event(lambda e: e.kind is EventKind.AT_REST, 10)
    assert engine.status.state is EngineState.IDLE
    after = engine.samples_since(stopped_at)
    first_hold = next(i for i, s in enumerate(after) if s.mode is Mode.HOLD)
    assert first_hold <= 12  # the stop is seen within a cycle; the GUI's view lags by up to its 0.02 s update
    engine.wait_until(lambda s: s.t > stopped_at + 0.5, 10)
    assert np.abs(engine.samples_since(stopped_at + 0.4)[-1].qd).max() < 0.02
    with pytest.raises(EngineRefused, match="STOP was pressed after this plan was checked"):
        engine.move_to_start(certified)  # nothing checked before STOP runs after it


class _Gated:
    """The simulation, whose cycles a test can hold back: commands then wait in the engine's queue."""

    def __init__(self, backend) -> None:
        import threading

        self._backend = backend
        self.go = threading.Event()
        self.go.set()
        self.held = threading.Event()  # set while a cycle waits for `go`
        self.tracking_cycles = 0

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def sync(self):
        self.held.set()
        self.go.wait(10)
        self.held.clear()
        state = self._backend.sync()
        self.tracking_cycles += state.mode is Mode.TRACKING
        return state

    def hold(self) -> None:
        """Until `go` is set again, the engine thread waits at its next cycle: commands wait in its queue."""
        self.go.clear()
        self.held.clear()
        assert self.held.wait(30), "the engine thread did not reach its next cycle in 30 s"


def _gated_engine(tmp_path: Path) -> tuple[Engine, _Gated]:
    backends: list[_Gated] = []

    def factory(settings):
        backends.append(_Gated(create_backend(settings, realtime=False)))
        return backends[-1]

    engine = Engine(factory, require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    return engine, backends[0]


def test_stop_voids_commands_already_queued_ten_times_of_ten(tmp_path: Path) -> None:
    engine, backend = _gated_engine(tmp_path)
    try:
        q0 = engine.status.q.copy()
        for _ in range(10):
            plan = out_to(engine, [0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
            certified = certify(engine, plan)
            backend.hold()
            run_id = engine.execute(certified)
            engine.stop()
            backend.go.set()
            result = engine.wait_for_run(run_id, 10, heartbeat=False)
            assert result.outcome is RunOutcome.CANCELLED and "before STOP" in result.reason
            engine.wait_until(lambda s: s.state is EngineState.IDLE, 10, heartbeat=False)
        time.sleep(0.2)
        assert backend.tracking_cycles == 0  # not a single reference reached the robot
        assert np.abs(engine.status.q - q0).max() < 1e-3
    finally:
        engine.shutdown()


def test_stop_racing_execute_from_another_thread_never_moves_the_robot(tmp_path: Path) -> None:
    import threading

    engine, _ = _gated_engine(tmp_path)
    rng = np.random.default_rng(4)
    try:
        for trial in range(20):
            plan = out_to(engine, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
            certified = certify(engine, plan)
            outcome: list[object] = []

            def job() -> None:  # a background job that executes what was checked, a little later
                time.sleep(float(rng.uniform(0, 0.004)))
                try:
                    outcome.append(engine.execute(certified))
                except EngineRefused as exc:
                    outcome.append(exc)

            worker = threading.Thread(target=job)
            worker.start()
            time.sleep(float(rng.uniform(0, 0.004)))
            engine.stop()
            stopped_at = engine.status.t
            worker.join()
            if isinstance(outcome[0], int):
                result = engine.wait_for_run(outcome[0], 30, heartbeat=False)
                engine.wait_until(lambda s: s.state is EngineState.IDLE, 30, heartbeat=False)
                if result.outcome is RunOutcome.CANCELLED:
                    continue
                # The execute was applied before STOP: STOP then ended it.
                assert result.outcome is RunOutcome.STOPPED, result
                later = [s for s in engine.samples_since(stopped_at) if s.t > stopped_at + 0.05]
                assert all(s.mode is not Mode.TRACKING for s in later)
            else:
                assert "STOP was pressed" in str(outcome[0])
            # whatever the order, the next move needs a new check
            with pytest.raises(EngineRefused, match="STOP"):
                engine.execute(certified)
            back = engine.move_to(plan.positions[0])
            engine.wait_for_run(back, 30, heartbeat=False)
    finally:
        engine.shutdown()


def test_execute_is_refused_while_a_motion_runs_or_the_robot_stops(engine: Engine) -> None:
    plan = out_to(engine, [0.4, 0.0, 0.0, 0.0, 0.0, 0.0], duration=3.0)
    certified = certify(engine, plan)
    first = engine.execute(certified)
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING, 10)
    second = engine.execute(certify(engine, out_to(engine, [0.0, 0.1, 0.0, 0.0, 0.0, 0.0])))
    refused = engine.wait_for_run(second, 10)
    assert refused.outcome is RunOutcome.CANCELLED and "a motion is running" in refused.reason
    assert engine.wait_for_run(first, 60).completed


def test_a_held_arm_stalls_the_plan_which_resumes_on_release(engine: Engine) -> None:
    plan = away_and_back(engine, [0.6, 0.0, 0.0, 0.0, 0.0, 0.0], duration=3.0)
    run_id = engine.execute(certify(engine, plan))
    engine.wait_until(lambda s: s.progress > 0.15, 30)
    grip = engine.samples_since(0.0)[-1].tcp_pose[:3]
    engine.set_hand(grip, stiffness=20000.0)  # someone grabs the tool and holds it
    engine.wait_until(lambda s: s.tracking_error > 0.04, 30)
    held = engine.status.progress
    t_held = engine.status.t
    engine.wait_until(lambda s: s.t > t_held + 1.0, 30)
    assert engine.status.progress == pytest.approx(held, abs=0.02)  # waited instead of pulling
    engine.set_hand(None)  # let go
    result = engine.wait_for_run(run_id, 60)
    assert result.completed and result.stalled_cycles > 100
    assert np.abs(engine.status.q - plan.positions[-1]).max() < 0.01


class _Instrumented:
    """The simulation with a log of every reference and measured state, and an optional fault in the command path."""

    def __init__(self, backend, corrupt=None) -> None:
        self._backend = backend
        self.corrupt = corrupt
        self.log: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t, reference sent after this state, q)
        self.stopped_at: list[float] = []
        self._state = None

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def sync(self):
        self._state = self._backend.sync()
        return self._state

    def command(self, target):
        self.log.append((self._state.t, target.q.copy(), self._state.q.copy()))
        if self.corrupt is not None:
            target = dataclasses.replace(target, q=self.corrupt(target.q))
        self._backend.command(target)

    def stop(self):
        if self._state is not None:
            self.stopped_at.append(self._state.t)
        self._backend.stop()


def _instrumented_engine(tmp_path: Path, corrupt=None, **limits) -> tuple[Engine, list]:
    from kinteach_gui.engine.tracker import TrackingLimits

    made: list[_Instrumented] = []

    def factory(settings):
        made.append(_Instrumented(create_backend(settings, realtime=False), corrupt))
        return made[-1]

    engine = Engine(factory, require_heartbeat=False, limits=TrackingLimits(**limits))
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    return engine, made


def test_a_diverging_robot_is_a_following_error_fault_within_half_a_second(tmp_path: Path) -> None:
    # The drive gets the shoulder's reference for the elbow: the arm cannot follow its plan.
    def swapped(q):
        q = q.copy()
        q[1], q[2] = q[2], q[1]
        return q

    engine, backends = _instrumented_engine(tmp_path, corrupt=swapped)
    try:
        plan = out_to(engine, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], duration=2.0)
        result = engine.wait_for_run(engine.execute(certify(engine, plan)), 60, heartbeat=False)
        status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
    finally:
        engine.shutdown()
    limit = engine.limits.following_error
    assert result.outcome is RunOutcome.FOLLOWING_ERROR
    assert status.faults[0].startswith("following error: ") and "rad from its reference (above" in result.reason
    assert any(f"following error: {name} is" in result.reason for name in UR5.joint_names)
    log = backends[0].log
    first_over = next(t for (t, reference, q), (t_next, _, q_next) in zip(log, log[1:], strict=False)
                      if np.max(np.abs(reference - q_next)) > limit)
    fault_at = backends[0].stopped_at[0]
    print(f"following error: over the limit at t = {first_over:.3f} s, robot stopped at {fault_at:.3f} s")
    assert 0 <= fault_at - first_over <= 0.5
    assert np.abs(result.final_q - plan.positions[0]).max() < 1.0  # stopped long before the arm went far


def test_a_blocked_arm_is_a_fault_once_the_hold_limit_is_exceeded(tmp_path: Path) -> None:
    engine, backends = _instrumented_engine(tmp_path, hold_timeout=1.0)
    try:
        plan = out_to(engine, [0.6, 0.0, 0.0, 0.0, 0.0, 0.0], duration=3.0)
        run_id = engine.execute(certify(engine, plan))
        engine.wait_until(lambda s: s.progress > 0.1, 30, heartbeat=False)
        engine.set_hand(engine.samples_since(0.0)[-1].tcp_pose[:3], stiffness=50000.0)  # blocked, and stays blocked
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
        status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
        engine.set_hand(None)
    finally:
        engine.shutdown()
    assert result.outcome is RunOutcome.HELD_TOO_LONG and "held for 1 s" in status.message
    assert result.stalled_cycles >= 500 - 1  # 1 s of stalled cycles at 500 Hz, then the fault
    log = backends[0].log
    stall_started = next(t for (t, reference, q) in log if np.max(np.abs(reference - q)) > 0.05 * 0.95)
    assert backends[0].stopped_at[0] - stall_started <= 1.0 + 0.5


def test_a_missing_heartbeat_stops_motion(engine: Engine) -> None:
    # Long enough that the watchdog (HEARTBEAT_TIMEOUT of wall time; the simulation runs unpaced) fires mid-plan.
    plan = away_and_back(engine, [0.5, 0.0, 0.0, 0.0, 0.0, 0.0], duration=300.0)
    certified = certify(engine, plan)
    run_id = engine.execute(certified)
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING, 10)
    status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10, heartbeat=False)
    assert status.faults == ("heartbeat lost",)
    assert engine.wait_for_run(run_id, 5).outcome is RunOutcome.HEARTBEAT_LOST
    with pytest.raises(ValidationFailed, match="in a fault .heartbeat lost.; acknowledge it"):
        engine.execute(certified)  # nothing runs until the operator acknowledges
    assert engine.status.state is EngineState.FAULT  # and nothing resumes by itself
    engine.reset_fault()
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 10)


def test_a_backend_fault_is_shown_and_not_cleared(engine: Engine) -> None:
    engine._backend.fault("protective stop")
    status = engine.wait_until(lambda s: s.state is EngineState.FAULT, 10)
    assert "protective stop" in status.message
    since = engine.event_count
    engine.set_freedrive(True)
    refused = engine.wait_for_event(lambda e: e.kind is EventKind.REFUSED, 10, since=since)
    assert "in a fault" in refused.detail and "acknowledge" in refused.detail
    assert engine.status.state is EngineState.FAULT
    engine.reset_fault()
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 10)


class _ScaledSimulation:
    """The simulation, reporting the controller speed scaling a test sets (as a UR's slider would)."""

    def __init__(self, backend) -> None:
        self._backend = backend
        self.scaling = 1.0
        self.syncs = 0

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def sync(self):
        state = dataclasses.replace(self._backend.sync(), speed_scaling=self.scaling)
        self.syncs += 1
        return state

    def set_scaling(self, scaling: float) -> None:
        """Set the scaling and wait until the engine has read it: like a real controller's report, the state the
        engine holds when a command arrives is one cycle old."""
        self.scaling = scaling
        seen = self.syncs
        deadline = time.monotonic() + 10.0
        while self.syncs < seen + 2:
            assert time.monotonic() < deadline, "the engine stopped reading the robot's state"
            time.sleep(0.001)


def test_the_plan_time_advances_with_the_controllers_speed_scaling(tmp_path: Path) -> None:
    backends = []

    def factory(settings):
        backends.append(_ScaledSimulation(create_backend(settings, realtime=False)))
        return backends[0]

    from kinteach_gui.engine.tracker import TrackingLimits

    # A speed scaling of 0 for longer than the hold limit is a fault (tests/engine/test_adversarial.py); here the
    # unpaced simulation runs minutes of robot time during the test's 0.3 s of waiting.
    engine = Engine(factory, require_heartbeat=False, limits=TrackingLimits(hold_timeout=3600.0))
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    try:
        backend = backends[0]
        plan = away_and_back(engine, [0.3, 0, 0, 0, 0, 0], duration=1.0)
        backend.scaling = 0.5
        half = engine.wait_for_run(engine.execute(certify(engine, plan)), 60, heartbeat=False).cycles
        backend.set_scaling(0.0)  # slider at 0: the plan's time stands still, no reference jumps ahead
        run_id = engine.execute(certify(engine, plan))
        engine.wait_until(lambda s: s.state is EngineState.EXECUTING, 5, heartbeat=False)
        time.sleep(0.3)
        frozen = engine.status
        assert frozen.progress == 0.0 and np.abs(frozen.q - plan.positions[0]).max() < 2e-3
        backend.scaling = 1.0
        result = engine.wait_for_run(run_id, 60, heartbeat=False)
    finally:
        engine.shutdown()
    assert abs(half - 1000) < 60  # 1 s of plan at half the speed: about 1,000 cycles of 2 ms
    assert result.completed and result.max_tracking_error < 0.01


def test_a_fault_during_execution_ends_the_run_with_its_cause(engine: Engine) -> None:
    plan = away_and_back(engine, [0.4, 0, 0, 0, 0, 0], duration=4.0)
    run_id = engine.execute(certify(engine, plan))
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING and s.progress > 0.1, 30)
    engine._backend.fault("protective stop: joint 2 torque")
    engine.wait_until(lambda s: s.state is EngineState.FAULT, 10)
    result = engine.wait_for_run(run_id, 10)
    assert result.outcome is RunOutcome.FAULT and result.reason == "protective stop: joint 2 torque"
    assert result.faults == ("protective stop: joint 2 torque",)
    assert any(e.kind is EventKind.RUN_ENDED and e.run_id == run_id for e in engine.events.events)


def test_the_state_machine_refuses_what_a_state_does_not_allow() -> None:
    from kinteach_gui.engine.states import Action, next_state

    assert next_state(EngineState.IDLE, Action.RUN) is EngineState.EXECUTING
    with pytest.raises(EngineRefused, match="cannot run a motion: the robot is stopping; wait until it is at rest"):
        next_state(EngineState.STOPPING, Action.RUN)
    with pytest.raises(EngineRefused, match=r"cannot freedrive on: the robot is in a fault.*allowed now: .*acknowledge"):
        next_state(EngineState.FAULT, Action.FREEDRIVE_ON)
    assert next_state(EngineState.FAULT, Action.STOP) is EngineState.FAULT  # STOP never clears a fault


def test_demonstrations_need_a_simulated_operator(tmp_path: Path) -> None:
    from kinteach_gui.backends.protocol import Capability

    class _NoHand:
        def __init__(self, backend) -> None:
            self._backend = backend

        def __getattr__(self, name):
            return getattr(self._backend, name)

        def connect(self, timeout_s, cancel=None):
            info = self._backend.connect(timeout_s, cancel)
            return dataclasses.replace(info, capabilities=info.capabilities - {Capability.SIMULATED_OPERATOR})

        @property
        def info(self):
            info = self._backend.info
            return dataclasses.replace(info, capabilities=info.capabilities - {Capability.SIMULATED_OPERATOR})

    engine = Engine(lambda s: _NoHand(create_backend(s, realtime=False)), require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    try:
        with pytest.raises(EngineRefused, match="need the simulated operator; ur5 here offers freedrive"):
            engine.run_demo("curve", 2.0, 0)
        with pytest.raises(EngineRefused, match="no simulated hand"):
            engine.set_hand(np.zeros(3))
    finally:
        engine.shutdown()


def test_a_seven_joint_arm_executes_like_any_other(tmp_path: Path) -> None:
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.connect(ConnectionSettings("panda", "sim", workspace=tmp_path))
    try:
        assert engine.info.dof == 7
        q0 = engine.status.q
        t = np.linspace(0, 2, 201)
        f = t / 2
        plan = JointPlan(t, q0 + np.outer(10 * f**3 - 15 * f**4 + 6 * f**5, [0.3, 0.2, -0.2, 0.3, 0.2, 0.2, 0.4]),
                         engine.model.joint_names)
        result = engine.wait_for_run(engine.execute(certify(engine, plan)), 60, heartbeat=False)
    finally:
        engine.shutdown()
    assert result.completed and len(result.final_q) == 7
    assert np.abs(result.final_q - plan.positions[-1]).max() < 0.01 and result.max_tracking_error < 0.02


def test_connecting_with_a_mismatched_scene_or_robot_fails_clearly(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\ntable: {size: [1.0]}\n")
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    with pytest.raises(RobotConnectionError, match="bad.yaml"):
        engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path, scene=bad))
    assert engine.status.state is EngineState.DISCONNECTED
