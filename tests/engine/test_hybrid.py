"""Writing with a force: a scripted demonstration with touch-downs, learned with its contact force and run by the
hybrid controller on the simulation with a calibration error, a lowered board, and a person holding the arm."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.backends.simulation import SimulationBackend
from kinteach_gui.core.errors import EngineRefused, InputError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.resources import resource_path
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import RunKind, RunOutcome
from kinteach_gui.engine.gate import Gate
from kinteach_gui.engine.hybrid import HybridSettings
from kinteach_gui.motion.contact_force import pressing_force
from kinteach_gui.robot.scene import load_scene, scene_from_dict
from tests.engine.pressing_rig import LIMITS, UR5E, PressingRun, Sensorless, Taught, steady, teach
from kinteach_gui.storage.demonstration import load_demonstration

pytestmark = pytest.mark.slow

PEN = resource_path("scenes", "pen.yaml")
#: A payload 0.2 kg lighter than the controller believes: 2 N down on the tool that only the force loop sees.
BIAS = np.array([0.0, 0.0, -2.0])


@pytest.fixture(scope="module")
def writing(tmp_path_factory) -> Taught:
    return teach(tmp_path_factory.mktemp("write"), "write", PEN, 12)


def test_writing_follows_the_taught_force_and_path_despite_a_calibration_error(tmp_path: Path, writing: Taught) -> None:
    on = PressingRun(tmp_path / "on", writing, bias=BIAS)
    assert on.result.outcome is RunOutcome.COMPLETED, on.result.reason
    force_rms, position_rms, error, when = on.aligned(writing)
    assert position_rms <= 0.002  # seed 003: 8.5 mm
    assert on.result.duration_s <= 1.05 * writing.times[-1]
    assert force_rms <= 0.8  # measured 0.50 N (seed 003: 0.39 N on its own demonstration)
    raw = np.sqrt(np.mean((np.interp(writing.times, on.t, on.force) - writing.force) ** 2))
    assert raw <= 1.3  # without alignment (seed 003: 1.3 N); measured 0.86 N
    # In steady contact, 0.3 s from any touch-down or lift-off, the force stays with the demonstration's.
    assert np.sqrt(np.mean(error[steady(writing, when)] ** 2)) <= 1.0
    # Without the force loop the calibration error shows: at least twice as far from the demonstration.
    off = PressingRun(tmp_path / "off", writing, HybridSettings(force_loop=False), bias=BIAS)
    assert off.result.outcome is RunOutcome.COMPLETED, off.result.reason
    assert off.aligned(writing)[0] >= 2 * force_rms


def test_a_lowered_board_is_found_by_approaching_at_the_set_speed(tmp_path: Path, writing: Taught) -> None:
    source = copy.deepcopy(load_scene(PEN).source)
    source["table"]["top"] = -0.02  # the board is 20 mm lower than the cell (and the check) believe
    lowered = PressingRun(tmp_path, writing, world=scene_from_dict(source), bias=BIAS)
    assert lowered.result.outcome is RunOutcome.COMPLETED, lowered.result.reason
    first = writing.times[np.argmax(writing.force > 0.5)]  # the demonstration's first touch-down
    wanted = lowered.t[np.argmax(np.interp(lowered.t, writing.plan.times, writing.plan.force) > 0.5)]
    touched = lowered.t[np.argmax(lowered.force > 0.5)]
    assert touched - wanted <= 1.3, (first, wanted, touched)
    speed = -np.diff(lowered.tcp[:, 2]) / np.diff(lowered.t)
    looking = (lowered.t[1:] > wanted + 0.2) & (lowered.t[1:] < touched - 0.05)
    assert np.all(speed[looking] <= 0.02 * 1.2) and np.median(speed[looking]) >= 0.02 * 0.8
    assert lowered.force.max() <= writing.force.max() + 2.0
    assert lowered.tcp[:, 2].min() < -0.015  # it wrote on the board where it was


def test_a_board_much_higher_than_taught_ends_the_run_resting_on_it(tmp_path: Path, writing: Taught) -> None:
    """40 mm higher, beyond the 30 mm an approach may travel: the pen rests on it until the path is 30 mm below, then
    the run ends saying so, instead of pressing toward the path."""
    source = copy.deepcopy(load_scene(PEN).source)
    source["table"]["top"] = 0.04
    raised = PressingRun(tmp_path, writing, world=scene_from_dict(source), bias=BIAS)
    assert raised.result.outcome is RunOutcome.TUBE, raised.result.reason
    assert "the surface is higher than taught" in raised.result.reason and "(at most 30 mm)" in raised.result.reason
    # The pen strikes the board at its travel speed (nothing slows a path for a surface the cell does not have), then
    # rests on it: 1 N and the unmodelled 2 N, not the path's impedance or its velocity pushing it in.
    touched = raised.t[np.argmax(raised.force > 0.5)]
    assert raised.force[raised.t > touched + 0.3].max() <= 1.0 + 2.0 + 0.5
    assert raised.tcp[:, 2].min() > 0.035


def test_holding_the_arm_in_the_air_stalls_the_motion_and_it_resumes_on_its_path(tmp_path: Path, writing: Taught) -> None:
    free = PressingRun(tmp_path / "free", writing, bias=BIAS)
    # [s from the run's first cycle]: the pen in the air, gripped at 4 cm/s on its way down (the plan would take it to
    # 20 cm/s), and (2 s later than planned) between the first two strokes.
    holds = [(0.6, 2.6), (9.0, 11.0)]
    seen: dict[str, list] = {"progress": [], "hand": []}

    def person(backend, engine) -> None:
        if not start and engine.status.contact is None:
            return  # the run has not begun: the holds are timed from its first cycle, whatever the machine's load
        if not start:
            start.append(backend.latest_state().t)
        t = backend.latest_state().t - start[0]
        holding = any(a <= t < b for a, b in holds)
        hand = backend.operator.hand
        if holding and not hand.active:
            backend.operator.hold(backend.latest_state().tcp_pose[:3], stiffness=4000.0)
        elif not holding and hand.active:
            backend.operator.stop()
        if hand.active:
            seen["hand"].append(float(np.linalg.norm(hand.force(backend.latest_state().tcp_pose[:3], np.zeros(3)))))
        seen["progress"].append((t, engine.status.progress))

    start: list[float] = []
    held = PressingRun(tmp_path / "held", writing, on_cycle=person, bias=BIAS)
    assert held.result.outcome is RunOutcome.COMPLETED, held.result.reason
    progress = np.array(seen["progress"])
    for a, b in holds:
        during = progress[(progress[:, 0] >= a + 0.3) & (progress[:, 0] < b)]  # once the hand has taken it
        assert np.ptp(during[:, 1]) <= 0.01, (a, b, np.ptp(during[:, 1]))
    assert max(seen["hand"]) <= 20.0
    # After the last release the arm goes on along the path it would have taken.
    after = held.tcp[held.t > holds[-1][1] + 0.5, :3][::5]
    gaps = np.min(np.linalg.norm(after[:, None, :] - free.tcp[None, ::5, :3], axis=2), axis=1)
    assert np.max(gaps) <= 0.001


def test_a_pressing_plan_needs_a_declared_contact_and_a_compliant_check(writing: Taught) -> None:
    pen = load_scene(PEN)
    gate = Gate(UR5E, pen)
    assert gate.check(writing.plan, 0, RunKind.COMPLIANT, LIMITS).ok
    with pytest.raises(InputError, match="compliant motion"):
        gate.check(writing.plan, 0)
    source = copy.deepcopy(pen.source)
    del source["contact"]
    with pytest.raises(ValidationFailed, match="declares no contact"):
        Gate(UR5E, scene_from_dict(source)).check(writing.plan, 0, RunKind.COMPLIANT, LIMITS)
    # The declared contact is for motions that press: the same path without its force touches the table.
    untouched = JointPlan(writing.plan.times, writing.plan.positions, writing.plan.joint_names)
    report = gate.check(untouched, 0, RunKind.COMPLIANT, LIMITS).report
    assert not report.ok and set(report.first_violation.pair) == {"tool:tip", "table"}
    # Every other pair keeps its clearance: with the table 12 mm higher the pen's body reaches it.
    source = copy.deepcopy(pen.source)
    source["table"]["top"] = 0.012
    report = Gate(UR5E, scene_from_dict(source)).check(writing.plan, 0, RunKind.COMPLIANT, LIMITS).report
    assert not report.ok and set(report.first_violation.pair) == {"tool:pen", "table"}


@pytest.mark.parametrize(("contact", "message"), [
    ({"tool": "nib", "surface": "table"}, "valid: pen, tip"),
    ({"tool": "tip", "surface": "wall"}, "valid: table"),
    ({"tool": "tip"}, "surface"),
])
def test_a_declared_contact_names_a_tool_shape_and_a_surface_of_the_scene(contact: dict, message: str) -> None:
    source = copy.deepcopy(load_scene(PEN).source)
    source["contact"] = contact
    with pytest.raises(InputError, match=message):
        scene_from_dict(source)


@pytest.mark.parametrize(("change", "message"), [
    ({"contact_off_n": 0.6}, "must end below"),
    ({"force_gain": -1.0}, "force_gain"),
    ({"stiffness": (1.0, 2.0)}, "6 values"),
    ({"stall_full_m": 0.001, "stall_start_m": 0.002}, "must stop"),
])
def test_hybrid_settings_say_what_is_wrong(change: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        HybridSettings(**change)


def test_the_command_line_learns_plans_checks_and_runs_a_pressing_motion(tmp_path: Path, capsys) -> None:
    demo, motion, plan, run = (tmp_path / n for n in ("write", "write.yaml", "write.csv", "run"))
    assert cli.main(["record", "--robot", "ur5e", "--demo", "write", "--out", str(demo), "--seconds", "6"]) == 0
    assert cli.main(["learn", str(demo), "--force", "--robot", "ur5e", "--scene", str(PEN), "--out", str(motion)]) == 0
    assert "contact force RMS" in capsys.readouterr().out
    assert cli.main(["plan", str(motion), "--out", str(plan)]) == 0
    assert plan.read_text().splitlines()[0].endswith(",force_z")
    assert cli.main(["check", str(plan), "--robot", "ur5e", "--scene", str(PEN)]) == 0
    capsys.readouterr()
    assert cli.main(["check", str(plan), "--robot", "ur5e"]) == 1  # not safe there: the built-in cell declares no contact
    assert "declares no contact" in capsys.readouterr().err
    assert cli.main(["execute", str(plan), "--robot", "ur5e", "--scene", str(PEN), "--speed", "1", "--record", str(run),
                     "--json", "--workspace", str(tmp_path)]) == 0
    assert '"completed": true' in capsys.readouterr().out
    executed = load_demonstration(run, UR5E.joint_names)
    pressed = pressing_force(executed.tcp_pose, executed.wrench)
    assert pressed.max() > 2.0 and executed.tcp_pose[:, 2].min() < 0.002  # it wrote: pressed on the table
    # Several recordings learn without the force channel, and other formulations have none.
    assert cli.main(["learn", str(demo), str(demo), "--force", "--out", str(tmp_path / "x.yaml")]) == 2
    assert cli.main(["learn", str(demo), "--force", "--formulation", "cartesian", "--robot", "ur5e",
                     "--out", str(tmp_path / "y.yaml")]) == 2
    assert "joint formulation" in capsys.readouterr().err


@pytest.mark.parametrize(("change", "message"), [("no_force_axis", "force_axis"), ("no_sensor", "no force/torque sensor"),
                                                 ("nan", "not a number")])
def test_bad_force_input_stops_or_refuses_the_motion_with_the_reason(tmp_path: Path, writing: Taught, change: str,
                                                                     message: str) -> None:
    made: list = []

    def factory(_settings):
        made.append(Sensorless(SimulationBackend("ur5e", load_scene(PEN), q0=writing.plan.positions[0]), change))
        return made[-1]

    engine = Engine(factory, require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5e", "sim", workspace=tmp_path, scene=PEN))
    try:
        verdict = engine.validate(writing.plan, limits=LIMITS)
        assert verdict.ok
        if change != "nan":
            with pytest.raises(EngineRefused, match=message):
                engine.execute_compliant(verdict.certified)
            return
        result = engine.wait_for_run(engine.execute_compliant(verdict.certified), 120, heartbeat=False)
        assert not result.completed and message in result.reason and result.duration_s < 5.0
    finally:
        engine.shutdown()
