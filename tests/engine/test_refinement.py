"""Refinement by pushing, end to end on the simulation: a scripted person bends a learned path, then
teaches a slower middle third; the new version follows the person's path, runs at their speed, and
retraces itself backwards. Also STOP, undo and the refusals of a refinement run."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.backends.corrective_intent import CorrectiveIntent, SpeedRequest, SteadyPush
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import KinTeachError, ValidationFailed
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind, RefineMode, RunKind, RunOutcome
from kinteach_gui.engine.refinement import REFINE_LIMITS, TUBE_MARGIN_M, RefineSettings
from kinteach_gui.motion import ReversibleDMP
from kinteach_gui.motion.refinement import distances_to_path
from kinteach_gui.storage.motion_file import MotionFile, load_motion, save_motion
from kinteach_gui.teaching.planning import PlanRequest, plan_timed
from kinteach_gui.teaching.primitives import motion_from_primitive
from kinteach_gui.teaching.refining import held_tcp_path, path_for_refinement, refined_motion, refined_path

BEND_M = 0.02


def _engine(tmp_path: Path) -> Engine:
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
    return engine


def _motion(engine: Engine, duration: float = 5.0) -> MotionFile:
    """A reversible joint motion from where the arm stands: a 0.8 rad turn of the base, starting and ending at rest."""
    t = np.linspace(0.0, duration, int(duration / 0.008) + 1)
    f = t / duration
    joints = engine.status.q + np.outer(10 * f**3 - 15 * f**4 + 6 * f**5, [0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
    return motion_from_primitive(ReversibleDMP(6).imitate(t, joints), "turn", engine.model.joint_names, "ur5")


def _bent(tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path a person wants: ``tcp`` (N, 3) lifted by up to 20 mm over the middle third of its length; and where."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tcp, axis=0), axis=1))]) / \
        np.linalg.norm(np.diff(tcp, axis=0), axis=1).sum()
    middle = (arc > 1 / 3) & (arc < 2 / 3)
    lift = np.where(middle, np.sin((arc - 1 / 3) * 3 * np.pi) ** 2, 0.0)
    return tcp + BEND_M * lift[:, None] * np.array([0.0, 0.0, 1.0]), middle


@dataclass
class Refined:
    motion: MotionFile
    new: MotionFile
    held_tcp: np.ndarray
    target: np.ndarray
    middle: np.ndarray
    history: tuple
    at_speed_pass: np.ndarray
    segment: SpeedRequest
    reason: str
    outcome: RunOutcome
    kind: RunKind
    model: object
    scene: object


@pytest.fixture(scope="module")
def refined(tmp_path_factory) -> Refined:
    """Three passes bending the path, then a speed pass at half speed over the middle third of the phase."""
    engine = _engine(tmp_path_factory.mktemp("refine"))
    try:
        model, scene = engine.model, engine.scene
        motion = _motion(engine)
        plan = path_for_refinement(motion, model, scene)
        held = held_tcp_path(plan, model, scene)[:, :3]
        target, middle = _bent(held)
        verdict = engine.validate(plan, limits=REFINE_LIMITS)
        assert verdict.ok, verdict.report.first_violation
        run_id = engine.refine(verdict.certified)
        for intent in (CorrectiveIntent(target, 1000.0, 40.0, 3), None):
            if intent is None:  # the speed pass: back along the path (3 passes ended at its end)
                engine.set_refinement_mode(run_id, RefineMode.SPEED)
                engine.wait_until(lambda s: engine.refinement.mode is RefineMode.SPEED, 30, heartbeat=False)
                at_speed_pass = engine.refinement.weights.copy()
                u = (plan.times - plan.times[0]) / (plan.times[-1] - plan.times[0])
                arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(held, axis=0), axis=1))])
                ends = [float(np.interp(f, u, arc) / arc[-1]) for f in (1 / 3, 2 / 3)]
                segment = SpeedRequest(ends[0], ends[1], 0.5)
                intent = CorrectiveIntent(target, 1000.0, 40.0, 1, speed=segment, direction=-1)
            since = engine.event_count
            engine.guide(intent)
            engine.wait_for_event(lambda e: e.kind is EventKind.DEMO_FINISHED, 300, since=since, heartbeat=False)
        engine.finish_refinement(run_id)
        result = engine.wait_for_run(run_id, 30, heartbeat=False)
        snapshot = result.refinement
        path = refined_path(plan, snapshot.weights, model, scene, REFINE_LIMITS.tube_m - TUBE_MARGIN_M)
        new = refined_motion(motion, path, model, snapshot.speed_samples, snapshot.passes)
    finally:
        engine.shutdown()
    return Refined(motion, new, held, target, middle, snapshot.history, at_speed_pass, segment, result.reason, result.outcome,
                   result.kind, model, scene)


def _planned_tcp(refined: Refined, request: PlanRequest = PlanRequest()) -> tuple[np.ndarray, np.ndarray]:
    plan = plan_timed(refined.new, request, refined.model, refined.scene).plan
    return plan.times, held_tcp_path(plan, refined.model, refined.scene)[:, :3]


def test_three_passes_bend_the_planned_path_onto_the_persons_and_leave_the_rest(refined: Refined) -> None:
    assert refined.outcome is RunOutcome.COMPLETED and refined.kind is RunKind.REFINE
    assert "refinement finished after 4 passes" in refined.reason
    _, planned = _planned_tcp(refined, PlanRequest(speed_profile=False))
    to_target = distances_to_path(refined.target, planned)
    rms, worst = float(np.sqrt(np.mean(to_target**2))), float(to_target.max())
    before = distances_to_path(refined.target, refined.held_tcp)
    print(f"wanted path → new plan: RMS {rms * 1000:.2f} mm, max {worst * 1000:.2f} mm (before: max "
          f"{before.max() * 1000:.1f} mm)")
    assert before.max() > 0.99 * BEND_M and rms < 1.5e-3 and worst < 4e-3
    # Outside the bend the path has not moved (from the new path to the held one); within two basis widths of
    # it (a basis is 2 % of the progress, 3 % of the length where the path is fastest) a little of the bend spills.
    rest = distances_to_path(planned[_outside(planned, refined, 0.0)], refined.held_tcp)
    far = distances_to_path(planned[_outside(planned, refined, 0.08)], refined.held_tcp)
    print(f"outside the bend the path moved at most {rest.max() * 1000:.2f} mm, 8 % of its length away "
          f"{far.max() * 1000:.2f} mm")
    assert rest.max() < 1e-3 and far.max() < 0.75e-3
    assert refined.new.parent_version == refined.motion.version and "refined from v001" in refined.new.notes


def _outside(planned: np.ndarray, refined: Refined, margin: float) -> np.ndarray:
    """Samples of ``planned`` whose nearest wanted point is outside the bent third, widened by ``margin`` (a
    fraction of the path's length) on each side."""
    target = refined.target[::4]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(target, axis=0), axis=1))])
    fraction = arc / arc[-1]
    bent = np.flatnonzero(refined.middle[::4])
    low, high = fraction[bent[0]] - margin, fraction[bent[-1]] + margin
    nearest = np.argmin(np.linalg.norm(planned[:, None, :] - target[None], axis=2), axis=1)
    return (fraction[nearest] < low) | (fraction[nearest] > high)


def test_the_speed_pass_keeps_the_path_and_teaches_half_speed_over_the_middle_third(refined: Refined) -> None:
    np.testing.assert_array_equal(refined.history[-1], refined.at_speed_pass)  # the speed pass moved nothing
    own_times, own = _planned_tcp(refined, PlanRequest(speed_profile=False))
    times, taught = _planned_tcp(refined)

    def middle_third(t: np.ndarray, tcp: np.ndarray) -> float:
        # where each sample is along the wanted path, as a fraction of its length
        ab = np.diff(refined.target, axis=0)
        lengths = np.linalg.norm(ab, axis=1)
        arc = np.concatenate([[0.0], np.cumsum(lengths)])
        index = np.argmin(np.linalg.norm(tcp[:, None, :] - refined.target[None, :-1], axis=2), axis=1)
        fraction = arc[index] / arc[-1]
        inside = (fraction >= refined.segment.start) & (fraction <= refined.segment.end)
        return float(t[np.flatnonzero(inside)[-1]] - t[np.flatnonzero(inside)[0]])

    ratio = middle_third(times, taught) / middle_third(own_times, own)
    print(f"the middle third takes {ratio:.3f}× as long at the taught speed")
    assert ratio == pytest.approx(2.0, rel=0.05)
    assert "speed taught along the path" in refined.new.notes


def test_the_refined_motion_runs_backwards_along_its_own_path(refined: Refined) -> None:
    _, forward = _planned_tcp(refined, PlanRequest(speed_profile=False))
    _, backward = _planned_tcp(refined, PlanRequest(reverse=True, speed_profile=False))
    off = distances_to_path(backward, forward)
    print(f"backwards the refined path is retraced within {off.max() * 1000:.2f} mm")
    assert off.max() < 1e-3 and np.linalg.norm(backward[-1] - forward[0]) < 1e-3


def test_stop_ends_a_refinement_and_the_person_lets_go_and_undo_restores_the_path(tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        model, scene = engine.model, engine.scene
        plan = path_for_refinement(_motion(engine, 3.0), model, scene)
        target, _ = _bent(held_tcp_path(plan, model, scene)[:, :3])
        with pytest.raises(ValidationFailed, match="check it with compliance limits"):
            engine.refine(engine.validate(plan).certified)
        certified = engine.validate(plan, limits=REFINE_LIMITS).certified
        run_id = engine.refine(certified)
        engine.guide(CorrectiveIntent(target, 1000.0, 40.0, 5))
        engine.wait_until(lambda s: engine.refinement is not None and engine.refinement.passes >= 1, 120,
                          heartbeat=False)
        learned = engine.refinement.weights.copy()
        engine.undo_refinement_pass(run_id)
        engine.wait_until(lambda s: engine.refinement.passes == 0, 30, heartbeat=False)
        undone = engine.refinement
        since = engine.event_count
        engine.stop()
        result = engine.wait_for_run(run_id, 30, heartbeat=False)
        engine.wait_for_event(lambda e: e.kind is EventKind.DEMO_FINISHED, 30, since=since, heartbeat=False)
        with pytest.raises(KinTeachError, match="not at the plan's start"):
            engine.refine(engine.validate(plan, limits=REFINE_LIMITS).certified)
    finally:
        engine.shutdown()
    assert np.abs(learned).max() > 5e-3  # the first pass had bent the path
    assert np.abs(undone.weights).max() < 2e-3  # undo went back before it (what was learned since, at most)
    assert result.outcome is RunOutcome.STOPPED and result.refinement is not None


def _cli_files(tmp_path: Path, operator: str) -> tuple[Path, Path]:
    engine = _engine(tmp_path)
    try:
        motion = _motion(engine, 3.0)
        held = held_tcp_path(path_for_refinement(motion, engine.model, engine.scene), engine.model, engine.scene)
    finally:
        engine.shutdown()
    save_motion(motion, tmp_path / "turn.yaml")
    target, _ = _bent(held[:, :3])
    np.savetxt(tmp_path / "wanted.csv", target[::4], delimiter=",", header="x,y,z", comments="")
    (tmp_path / "operator.yaml").write_text(operator)
    return tmp_path / "turn.yaml", tmp_path / "operator.yaml"


def test_the_command_line_refines_a_motion_file_with_a_scripted_person(tmp_path: Path, capsys) -> None:
    motion, operator = _cli_files(tmp_path, "target_csv: wanted.csv\nstiffness: 1000\nmax_force: 40\npasses: 2\n")
    out = tmp_path / "turn-v2.yaml"
    code = cli.main(["refine", str(motion), "--robot", "ur5", "--operator", str(operator), "--out", str(out), "--json"])
    document = json.loads(capsys.readouterr().out)
    assert code == 0 and document["refined"] and out.is_file()
    distances = [p["max_m"] for p in document["passes"]]
    assert len(distances) == 3 and distances[0] > 0.019 and distances[-1] < 0.25 * distances[0]
    new = load_motion(out)
    assert new.parent_version == 1 and new.formulation == "reversible" and document["planned"]["max_m"] < 0.006
    code = cli.main(["refine", str(motion), "--robot", "ur5", "--operator", str(operator), "--out", str(out)])
    assert code == 2 and "exists" in capsys.readouterr().err  # never overwrites


@pytest.mark.parametrize(("operator", "csv", "expected"), [
    ("target_csv: wanted.csv\nstiffness: 1000\nmax_force: 40\n", None, "passes: expected a whole number"),
    ("target_csv: wanted.csv\nstiffness: 1000\nmax_force: 90\npasses: 1\n", None, "below the refinement's force limit"),
    ("target_csv: wanted.csv\nstiffness: soft\nmax_force: 40\npasses: 1\n", None, "stiffness: expected a number"),
    ("target_csv: wanted.csv\nstiffness: 1000\nmax_force: 40\npasses: 1\nhand: left\n", None, "unknown key 'hand'"),
    ("target_csv: wanted.csv\nstiffness: 1000\nmax_force: 40\npasses: 1\nspeed: {from: 0.6, to: 0.3, scale: 0.5}\n",
     None, "from (0.6) must be below to (0.3)"),
    ("target_csv: wanted.csv\nstiffness: 1000\nmax_force: 40\npasses: 1\n", "x,y\n0,0\n", "header x,y,z"),
    ("target_csv: wanted.csv\nstiffness: 1000\nmax_force: 40\npasses: 1\n", "x,y,z\n0,0,nan\n1,1,1\n",
     "line 2, column z: 'nan' is not a position"),
    ("target_csv: missing.csv\nstiffness: 1000\nmax_force: 40\npasses: 1\n", None, "missing.csv"),
])
def test_a_bad_operator_file_is_refused_with_what_is_expected(tmp_path: Path, capsys, operator, csv, expected) -> None:
    (tmp_path / "operator.yaml").write_text(operator)
    (tmp_path / "wanted.csv").write_text(csv or "x,y,z\n0.3,0.1,0.4\n0.4,0.1,0.4\n")
    (tmp_path / "turn.yaml").write_text(_tiny_motion().to_yaml())
    code = cli.main(["refine", str(tmp_path / "turn.yaml"), "--robot", "ur5", "--operator", str(tmp_path / "operator.yaml"),
                     "--out", str(tmp_path / "new.yaml")])
    err = capsys.readouterr().err
    assert code == 2 and expected in err and "Traceback" not in err, err
    assert not (tmp_path / "new.yaml").exists()


def _tiny_motion() -> MotionFile:
    t = np.linspace(0.0, 1.0, 126)
    return motion_from_primitive(ReversibleDMP(6).imitate(t, np.outer(t, np.ones(6)) * 0.1), "tiny",
                                 ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                                  "wrist_2_joint", "wrist_3_joint"), "ur5")


def test_inspection_holds_the_tool_to_the_path_like_a_fixture_and_flags_a_push_through_it(tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        plan = path_for_refinement(_motion(engine, 3.0), engine.model, engine.scene)
        run_id = engine.refine(engine.validate(plan, limits=REFINE_LIMITS).certified, RefineSettings(mode=RefineMode.INSPECT))
        since = engine.event_count
        engine.guide(SteadyPush([0.0, 0.0, 5.0], 3.0))  # 5 N up, across the (level) path
        engine.wait_for_event(lambda e: e.kind is EventKind.DEMO_FINISHED, 120, since=since, heartbeat=False)
        held = engine.refinement
        t_push = engine.status.t
        engine.guide(SteadyPush([0.0, 0.0, 10.0], 1.0))  # beyond the fixture's peak (6.1 N at r)
        engine.wait_until(lambda s: s.t > t_push + 3.0, 120, heartbeat=False)  # let go, and back on the path
        samples = engine.samples_since(t_push)
        after = engine.refinement
        engine.finish_refinement(run_id)
        result = engine.wait_for_run(run_id, 30, heartbeat=False)
    finally:
        engine.shutdown()
    print(f"a 5 N push holds the tool {held.displacement * 1000:.2f} mm off the path")
    assert held.displacement == pytest.approx(0.010, rel=0.2)
    assert not np.any(held.weights) and held.segments == ()  # inspection alone changes nothing
    start_z = samples[0].tcp_pose[2]
    crossed = next(s.t for s in samples if s.tcp_pose[2] - start_z + held.displacement > 0.04)
    print(f"pushed through 2r at {crossed:.3f} s, flagged at {after.penetrated_at:.3f} s")
    assert 0.0 <= after.penetrated_at - crossed <= 0.2
    assert len(after.segments) == 1 and not after.modifying and np.abs(after.weights).max() > 0.005
    assert result.completed and result.refinement.segments == after.segments
