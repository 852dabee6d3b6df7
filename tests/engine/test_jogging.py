"""Jogging, a released jog, the way out of a tight spot, a live speed override and the cell reset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import EngineRefused, InputError, ValidationFailed
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind, RunOutcome
from kinteach_gui.engine.jogging import HOLD_REACH_JOINT_RAD, JogFrame, timed_path
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene
from kinteach_gui.robot.validation import PlanValidator
from tests.engine.test_engine import away_and_back, certify

UR5 = load_robot("ur5")
SCENE = default_scene()


@pytest.fixture
def engine(tmp_path: Path):
    made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    yield made
    made.shutdown()


def tcp(q: np.ndarray) -> np.ndarray:
    return IKSolver(UR5, SCENE.flange_T_tcp, SCENE.world_T_base).tcp_pose(q)


def near_the_table(gap_m: float) -> np.ndarray:
    """A configuration (from home, the tool lowered straight down) whose fingers are ``gap_m`` above the table."""
    ik, validator = IKSolver(UR5, SCENE.flange_T_tcp, SCENE.world_T_base), PlanValidator(UR5, SCENE)
    start = ik.tcp_pose(UR5.home)

    def lowered(dz: float) -> tuple[np.ndarray, float]:
        target = start.copy()
        target[2, 3] -= dz
        q = ik.solve(target, UR5.home).q
        return q, validator.clearance_at(q)[0]

    low, high = 0.0, 0.5  # the tool above, then into the table
    for _ in range(40):
        middle = (low + high) / 2
        low, high = (middle, high) if lowered(middle)[1] > gap_m else (low, middle)
    q, gap = lowered(low)
    assert abs(gap - gap_m) < 2e-4 and validator.clearance_at(q)[1] == ("tool:gripper_fingers", "table")
    return q


def test_a_joint_step_turns_that_joint_by_the_step_and_no_other(engine: Engine) -> None:
    q0 = engine.status.q.copy()
    result = engine.wait_for_run(engine.jog_joint(0, np.radians(5.0)), 30, heartbeat=False)
    assert result.outcome is RunOutcome.COMPLETED
    moved = result.final_q - q0
    assert abs(np.degrees(moved[0]) - 5.0) < 0.3 and np.abs(moved[1:]).max() < 0.005
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 5, heartbeat=False)  # a cycle after the result


@pytest.mark.parametrize(("axis", "frame"), [("z", JogFrame.BASE), ("x", JogFrame.TOOL)])
def test_a_tool_step_moves_the_tcp_straight_along_the_axis(engine: Engine, axis: str, frame: JogFrame) -> None:
    q0 = engine.status.q.copy()
    before = tcp(q0)
    run_id = engine.jog_tool(axis, 0.02, frame)
    result = engine.wait_for_run(run_id, 30, heartbeat=False)
    assert result.outcome is RunOutcome.COMPLETED
    after = tcp(result.final_q)
    k = "xyz".index(axis)
    direction = before[:3, k] if frame is JogFrame.TOOL else (SCENE.world_T_base[:3, :3] @ np.eye(3)[k])
    moved = after[:3, 3] - before[:3, 3]
    along = moved @ direction
    assert abs(along - 0.02) < 0.002 and np.linalg.norm(moved - along * direction) < 0.001
    turned = np.degrees(np.arccos(np.clip((np.trace(before[:3, :3].T @ after[:3, :3]) - 1) / 2, -1, 1)))
    assert turned < 0.3


def test_a_tool_turn_keeps_the_tcp_where_it_is(engine: Engine) -> None:
    before = tcp(engine.status.q)
    result = engine.wait_for_run(engine.jog_tool("rz", np.radians(10.0), JogFrame.TOOL), 30, heartbeat=False)
    after = tcp(result.final_q)
    assert result.outcome is RunOutcome.COMPLETED
    assert np.linalg.norm(after[:3, 3] - before[:3, 3]) < 0.002
    turned = np.degrees(np.arccos(np.clip((np.trace(before[:3, :3].T @ after[:3, :3]) - 1) / 2, -1, 1)))
    assert abs(turned - 10.0) < 0.5


def test_a_released_jog_halts_on_its_path_and_is_no_fault(engine: Engine) -> None:
    q0 = engine.status.q.copy()
    run_id = engine.jog_joint_held(0, +1)
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING and s.progress > 0.1, 30, heartbeat=False)
    engine.release(run_id)
    result = engine.wait_for_run(run_id, 30, heartbeat=False)
    assert result.outcome is RunOutcome.RELEASED and result.faults == ()
    assert engine.wait_until(lambda s: s.state is EngineState.IDLE, 5, heartbeat=False).faults == ()
    moved = result.final_q - q0
    assert 0.05 < moved[0] < HOLD_REACH_JOINT_RAD * 0.9  # stopped well before the held jog's end
    assert np.abs(moved[1:]).max() < 0.01  # on the path: only that joint turned
    engine.release(run_id)  # a second release of an ended jog changes nothing
    assert engine.wait_for_run(engine.jog_joint(0, -0.05), 30, heartbeat=False).completed


def test_only_a_jog_can_be_released(engine: Engine) -> None:
    plan = away_and_back(engine, [0.3, 0, 0, 0, 0, 0], duration=3.0)
    run_id = engine.execute(certify(engine, plan))
    engine.wait_until(lambda s: s.progress > 0.05, 30, heartbeat=False)
    since = engine.event_count
    engine.release(run_id)
    refused = engine.wait_for_event(lambda e: e.kind is EventKind.REFUSED, 10, since=since, heartbeat=False)
    assert "only a jog can be released" in refused.detail
    assert engine.wait_for_run(run_id, 60, heartbeat=False).completed


def test_a_joint_at_its_limit_jogs_only_away_from_it(engine: Engine) -> None:
    q = UR5.home.copy()
    q[0] = UR5.upper[0] - 0.004  # inside the 0.01 rad margin, as freedrive can leave it
    engine.reset_cell(q)
    engine.wait_until(lambda s: abs(s.q[0] - q[0]) < 1e-6, 10, heartbeat=False)
    with pytest.raises(InputError, match="at its upper limit"):
        engine.jog_joint(0, 0.05)
    result = engine.wait_for_run(engine.jog_joint(0, -0.05), 30, heartbeat=False)
    assert result.completed and result.final_q[0] < q[0] - 0.04


def test_a_jog_out_of_a_tight_spot_passes_and_one_further_in_does_not(engine: Engine) -> None:
    q = near_the_table(0.003)  # the fingers 3 mm above the table: closer than the 5 mm clearance
    engine.reset_cell(q)
    engine.wait_until(lambda s: np.abs(s.q - q).max() < 1e-6, 10, heartbeat=False)
    with pytest.raises(ValidationFailed, match="may not bring them closer"):
        engine.jog_tool("z", -0.002, JogFrame.BASE)
    verdict = engine.validate(away_and_back(engine, [0.0, -0.1, 0, 0, 0, 0]))  # a plan from here: full clearance
    assert not verdict.ok and verdict.report.first_violation.sample == 0
    assert "more than 5.1" in verdict.report.first_violation.message
    result = engine.wait_for_run(engine.jog_tool("z", 0.02, JogFrame.BASE), 30, heartbeat=False)
    assert result.completed
    assert PlanValidator(UR5, SCENE).clearance_at(result.final_q)[0] > 0.01
    # Sideways along the table is no way out either: the fingers would not get closer, but a plan that does
    # (down and back up) is refused even as a move.
    engine.reset_cell(q)
    engine.wait_until(lambda s: np.abs(s.q - q).max() < 1e-6, 10, heartbeat=False)
    down_up = np.array([q, q, q])
    down_up[1, 1] += 0.01  # shoulder down: the fingers toward the table
    with pytest.raises(ValidationFailed, match="may not bring them closer"):
        engine._run_jog(down_up, lambda path: timed_path(UR5, path, 0.2), held=False, gate=engine._require_gate())


def test_a_live_speed_override_slows_the_running_plan_on_its_path(engine: Engine) -> None:
    plan = away_and_back(engine, [0.4, -0.2, 0, 0, 0, 0], duration=2.0)
    certified = certify(engine, plan)
    fast = engine.wait_for_run(engine.execute(certified), 60, heartbeat=False)
    run_id = engine.execute(certify(engine, plan))
    engine.wait_until(lambda s: s.progress > 0.2, 30, heartbeat=False)
    engine.set_speed(run_id, 0.25)
    slow = engine.wait_for_run(run_id, 60, heartbeat=False)
    assert fast.completed and slow.completed
    # The rest (< 80 %) at a quarter of the speed: at least 2.2× longer in all; the arm stays on the path.
    assert slow.duration_s > 2.2 * fast.duration_s
    assert slow.max_tracking_error < 0.01
    with pytest.raises(InputError, match=r"\[0.01, 1\]"):
        engine.set_speed(run_id, 1.5)


def test_the_cell_resets_only_an_idle_simulation(engine: Engine) -> None:
    engine.wait_for_run(engine.jog_joint(1, -0.1), 30, heartbeat=False)
    plan = away_and_back(engine, [0.3, 0, 0, 0, 0, 0], duration=3.0)
    run_id = engine.execute(certify(engine, plan))
    engine.wait_until(lambda s: s.progress > 0.05, 30, heartbeat=False)
    since = engine.event_count
    engine.reset_cell()
    refused = engine.wait_for_event(lambda e: e.kind is EventKind.REFUSED, 10, since=since, heartbeat=False)
    assert "only while the robot is idle" in refused.detail and "executing" in refused.detail
    engine.wait_for_run(run_id, 60, heartbeat=False)
    engine.reset_cell()
    engine.wait_until(lambda s: np.abs(s.q - UR5.home).max() < 1e-9, 10, heartbeat=False)
    with pytest.raises(InputError, match="6 finite joint positions"):
        engine.reset_cell(np.zeros(5))


def test_a_jog_is_slow_and_refuses_a_faster_speed(engine: Engine) -> None:
    with pytest.raises(InputError, match="slow, as the safety rules require"):
        engine.jog_joint(0, 0.1, speed=0.5)
    with pytest.raises(InputError, match="direction"):
        engine.jog_joint_held(0, 2)
    with pytest.raises(InputError, match="one of x, y, z, rx, ry, rz"):
        engine.jog_tool("w", 0.01)


def test_stop_during_a_held_jog_holds_the_arm_and_voids_it(engine: Engine) -> None:
    run_id = engine.jog_tool_held("z", +1, JogFrame.BASE)
    engine.wait_until(lambda s: s.progress > 0.05, 30, heartbeat=False)
    engine.stop()
    result = engine.wait_for_run(run_id, 10, heartbeat=False)
    assert result.outcome is RunOutcome.STOPPED
    engine.release(run_id)  # the button let go after STOP: nothing happens
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 10, heartbeat=False)


def test_a_real_robot_cannot_be_reset() -> None:
    from kinteach_gui.backends.ur.backend import URBackend

    with pytest.raises(EngineRefused, match="cannot be reset"):
        URBackend.reset_cell(object.__new__(URBackend), UR5.home)


def test_a_held_jog_toward_the_table_moves_until_close_instead_of_not_at_all(engine: Engine) -> None:
    """Held down from home the 0.3 m reach goes into the table: the jog is shortened, not refused."""
    before = tcp(engine.status.q)
    run_id = engine.jog_tool_held("z", -1, JogFrame.BASE)
    result = engine.wait_for_run(run_id, 60, heartbeat=False)  # never let go: it ends where it was shortened to
    assert result.completed
    assert before[2, 3] - tcp(result.final_q)[2, 3] > 0.15
    assert PlanValidator(UR5, SCENE).clearance_at(result.final_q)[0] > 0.005


def test_a_certificate_of_a_jog_cannot_be_executed_as_a_plan(engine: Engine) -> None:
    from kinteach_gui.engine.events import RunKind

    plan = timed_path(UR5, np.array([engine.status.q, engine.status.q + [0.1, 0, 0, 0, 0, 0]]), 0.2)
    certified = engine._require_gate().check(plan, engine.epoch, RunKind.MOVE).certified
    with pytest.raises(ValidationFailed, match="for a jog or an approach, not a plan"):
        engine.execute(certified)


def test_releasing_a_queued_plan_is_refused(engine: Engine) -> None:
    plan = away_and_back(engine, [0.2, 0, 0, 0, 0, 0], duration=2.0)
    certified = certify(engine, plan)
    engine.wait_for_run(engine.jog_joint(0, -0.2), 30, heartbeat=False)  # away from the plan's start
    ticket = engine.move_to_start(certified)
    since = engine.event_count
    engine.release(ticket.plan_id)  # queued behind its approach, and not a jog
    refused = engine.wait_for_event(lambda e: e.kind is EventKind.REFUSED, 10, since=since, heartbeat=False)
    assert "only a jog can be released" in refused.detail
    assert engine.wait_for_run(ticket.plan_id, 60, heartbeat=False).completed


@pytest.mark.parametrize(("q", "problem"), [(UR5.upper + 0.1, "outside its limits"), (None, "inside each other")])
def test_the_cell_is_never_reset_into_an_impossible_configuration(engine: Engine, q, problem: str) -> None:
    if q is None:  # the tool 10 mm into the table
        ik = IKSolver(UR5, SCENE.flange_T_tcp, SCENE.world_T_base)
        target = ik.tcp_pose(near_the_table(0.003))
        target[2, 3] -= 0.013
        q = ik.solve(target, UR5.home).q
    with pytest.raises(InputError, match=problem):
        engine.reset_cell(q)


@pytest.mark.parametrize(("call", "problem"), [
    (lambda e: e.jog_joint("x", 0.1), "by its index 0 to 5"),
    (lambda e: e.jog_joint(0, "a"), "number of radians"),
    (lambda e: e.jog_tool("x", 0.01, "BASE"), "one of base, tool"),
    (lambda e: e.jog_tool("x", float("nan")), "non-zero finite"),
])
def test_bad_jog_arguments_are_explained(engine: Engine, call, problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        call(engine)


def test_the_jog_time_law_keeps_its_acceleration_share_and_starts_and_ends_at_rest() -> None:
    from kinteach_gui.engine.jogging import ACCELERATION_SHARE, joint_jog_path, tool_jog_path

    paths = [(joint_jog_path(UR5, UR5.home, 0, np.radians(90), 0.01), (0.0, 0.0)),
             (joint_jog_path(UR5, UR5.home, 2, np.radians(5), 0.01), (0.0, 0.0))]
    paths += [(tool_jog_path(UR5, SCENE, UR5.home, axis, 0.1, JogFrame.BASE)[0], (0.1, 0.0)) for axis in ("x", "z")]
    for path, tool in paths:
        plan = timed_path(UR5, path, 0.2, tool_distance=tool)
        velocity = np.diff(plan.positions, axis=0) / np.diff(plan.times)[:, None]
        acceleration = np.diff(velocity, axis=0) / ((plan.times[2:] - plan.times[:-2]) / 2)[:, None]
        assert np.max(np.abs(acceleration) / UR5.acceleration_limits) < ACCELERATION_SHARE * 1.1  # was 0.72–0.86
        assert np.max(np.abs(velocity[[0, -1]]) / UR5.velocity_limits) < 0.01  # from rest, to rest
        assert np.max(np.abs(velocity) / UR5.velocity_limits) <= 0.2 + 1e-9
    with pytest.raises(InputError, match="does not move"):
        timed_path(UR5, np.array([UR5.home, UR5.home]), 0.2)


def test_a_jog_queued_behind_another_is_cancelled_by_its_release(engine: Engine) -> None:
    """Not reachable from the Move tab today (one jog at a time), kept sound for sequences of jogs."""
    from kinteach_gui.engine.engine import _QueuedRun
    from kinteach_gui.engine.events import RunKind
    from kinteach_gui.engine.jogging import joint_jog_path

    first_path = joint_jog_path(UR5, engine.status.q, 0, 0.3, 0.01)
    plans = [timed_path(UR5, first_path, 0.1), timed_path(UR5, joint_jog_path(UR5, first_path[-1], 0, 0.3, 0.01), 0.1)]
    gate, epoch = engine._require_gate(), engine.epoch
    runs = [_QueuedRun(run_id, RunKind.MOVE, gate.admit(gate.check(plan, epoch, RunKind.MOVE).certified, epoch)[0], 1.0,
                       gate=gate)
            for run_id, plan in zip((9001, 9002), plans, strict=True)]
    engine._queue_runs(runs, epoch)
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING and s.progress > 0.1, 30, heartbeat=False)
    engine.release(9002)
    second = engine.wait_for_run(9002, 10, heartbeat=False)
    assert second.outcome is RunOutcome.RELEASED and second.cycles == 0
    assert engine.wait_for_run(9001, 30, heartbeat=False).completed
    engine.wait_until(lambda s: s.state is EngineState.IDLE, 5, heartbeat=False)
    with pytest.raises(InputError, match="whole number"):
        engine.release("9001")
    with pytest.raises(InputError, match=r"\[0.01, 1\]"):
        engine.set_speed(9001, True)
