"""New safety settings of the cell through the engine: applied only while idle, every earlier certificate void,
the simulation rebuilt around the arm, the speed limit obeyed by plans, jogs and approaches, and read on connect."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import InputError, RobotConnectionError, ValidationFailed
from kinteach_gui.engine.cell import cell_options
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind, RunOutcome
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, scene_from_dict
from kinteach_gui.robot.validation import ValidationOptions, safety_digest
from kinteach_gui.storage.cell_settings import FILE_NAME, CellSettings, write_cell_settings
from tests.engine.test_engine import away_and_back, certify

UR5 = load_robot("ur5")
POST = {"name": "post", "type": "box", "size": [0.1, 0.1, 0.5], "xyz": [-0.4, -0.3, 0.25]}


def _engine(workspace: Path, **settings) -> Engine:
    made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    made.connect(ConnectionSettings("ur5", "sim", workspace=workspace, **settings))
    return made


@pytest.fixture
def engine(tmp_path: Path):
    made = _engine(tmp_path)
    yield made
    made.shutdown()


def with_post():
    source = dict(default_scene().source)
    source["obstacles"] = [POST]
    return scene_from_dict(source)


def apply(engine: Engine, scene, options: ValidationOptions):
    since = engine.event_count
    engine.apply_cell(scene, options)
    return engine.wait_for_event(lambda e: e.kind is EventKind.CELL_CHANGED
                                 or (e.kind is EventKind.REFUSED and e.command == "cell"), 10, since=since)


def test_new_settings_void_every_earlier_certificate_and_rebuild_the_simulation(engine: Engine) -> None:
    before = certify(engine, away_and_back(engine, [0.2, 0, 0, 0, 0, 0]))
    checksum = engine.status.safety
    assert checksum == engine.safety_checksum == safety_digest(default_scene().digest, ValidationOptions())
    q, t = engine.status.q.copy(), engine.status.t
    scene, options = with_post(), ValidationOptions(clearance_m=0.01, speed_limit=0.5)
    event = apply(engine, scene, options)
    assert event.kind is EventKind.CELL_CHANGED
    assert engine.scene is scene and engine.gate_options == options
    assert engine.status.safety == safety_digest(scene.digest, options) != checksum
    with pytest.raises(ValidationFailed, match="another robot model, scene or set of limits|not certified by this"):
        engine.execute(before)
    # The simulated world holds the post now, and the arm stood still through the rebuild (its clock too).
    backend = engine._backend
    assert [o.name for o in backend.scene.obstacles] == ["post"]
    status = engine.wait_until(lambda s: s.t > t + 0.05, 5)
    assert np.max(np.abs(status.q - q)) < 1e-3
    after = certify(engine, away_and_back(engine, [0.2, 0, 0, 0, 0, 0], duration=4.0))
    assert after.certificate.safety_sha256 == engine.status.safety
    assert engine.wait_for_run(engine.execute(after), 30).completed


def test_settings_are_refused_while_the_robot_moves_and_the_old_ones_stay(engine: Engine) -> None:
    run_id = engine.execute(certify(engine, away_and_back(engine, [0.3, 0, 0, 0, 0, 0], duration=3.0)))
    engine.wait_until(lambda s: s.state is EngineState.EXECUTING, 10)
    old = engine.status.safety
    event = apply(engine, with_post(), ValidationOptions(clearance_m=0.02))
    assert event.kind is EventKind.REFUSED and "only while the robot is idle; it is executing" in event.detail
    assert engine.status.safety == old and engine.gate_options == ValidationOptions()
    assert engine.wait_for_run(run_id, 30).completed


def test_a_plan_checked_before_the_settings_changed_never_runs_after_them(engine: Engine) -> None:
    """The race: the new settings and an execute in the same cycle. Whichever the engine takes first, the plan
    checked under the old settings does not stream under the new ones."""
    for _ in range(5):
        certified = certify(engine, away_and_back(engine, [0.1, 0, 0, 0, 0, 0]))
        since = engine.event_count
        engine.apply_cell(with_post(), ValidationOptions(clearance_m=0.006))
        try:
            run_id = engine.execute(certified)
        except ValidationFailed:
            pass  # the new gate came first: refused at once
        else:
            result = engine.wait_for_run(run_id, 30)
            assert result.outcome is RunOutcome.CANCELLED and "safety settings changed" in result.reason
            assert result.cycles == 0
        engine.wait_for_event(lambda e: e.kind is EventKind.CELL_CHANGED, 10, since=since)
        apply(engine, default_scene(), ValidationOptions())


def test_the_speed_limit_slows_jogs_and_moves_and_its_plans_pass_the_gate(engine: Engine) -> None:
    apply(engine, default_scene(), ValidationOptions(speed_limit=0.1))
    q0 = engine.status.q.copy()
    for start in (lambda: engine.jog_joint(0, -0.3), lambda: engine.move_to(q0)):
        result = engine.wait_for_run(start(), 60)
        assert result.completed, result.reason
    # What streamed (the engine's own, certified copies) kept to 10 % of the rated limits.
    samples = engine.samples_since(0.0)
    qd = np.array([s.qd for s in samples])
    assert np.max(np.abs(qd) / UR5.velocity_limits) < 0.1 * 1.2  # measured: the tracking adds a little


def test_settings_with_per_check_switches_or_of_the_wrong_type_are_refused(engine: Engine) -> None:
    for options in (ValidationOptions(find_all=True), ValidationOptions(escape_start=True),
                    ValidationOptions(tool_clearance_m=0.05)):
        with pytest.raises(InputError, match="chosen per check, not for the cell"):
            engine.apply_cell(default_scene(), options)
    with pytest.raises(InputError, match="a Scene and ValidationOptions"):
        engine.apply_cell(default_scene().source, ValidationOptions())


def test_connecting_reads_the_workspaces_settings_and_its_scene(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    source = dict(default_scene().source, name="press cell", obstacles=[POST])
    (tmp_path / "scenes" / "press.yaml").write_text(yaml.safe_dump(source))
    stored = CellSettings(scene="press.yaml", clearance_m=0.008, speed_limit=0.7)
    write_cell_settings(tmp_path, stored)
    made = _engine(tmp_path)
    try:
        assert made.scene.name == "press cell" and made.gate_options == cell_options(stored)
        assert [o.name for o in made._backend.scene.obstacles] == ["post"]  # the simulation's world too
    finally:
        made.shutdown()


@pytest.mark.parametrize(("text", "problem"), [("schema_version: 1\nclearance_m: 2\n", "clearance_m must be a number"),
                                               ("schema_version: 1\nscene: gone.yaml\n", "name the scene 'gone.yaml'")])
def test_damaged_settings_fail_the_connection_saying_why(tmp_path: Path, text: str, problem: str) -> None:
    (tmp_path / FILE_NAME).write_text(text)
    made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    try:
        with pytest.raises(RobotConnectionError, match=problem):
            made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path))
        assert made.status.state is EngineState.DISCONNECTED
    finally:
        made.shutdown()


def test_the_simulation_rebuilt_for_a_new_scene_keeps_the_arm_and_its_clock(tmp_path: Path) -> None:
    from kinteach_gui.backends.simulation import SimulationBackend

    backend = SimulationBackend("ur5")
    backend.connect()
    for _ in range(50):
        before = backend.sync()
    backend.set_scene(with_post())
    after = backend.sync()
    assert after.t > before.t and np.max(np.abs(after.q - before.q)) < 1e-4
    assert "post" in {backend._mj.geom(i).name.split(":")[-1] for i in range(backend._mj.ngeom)}
    backend.disconnect()
    with pytest.raises(RobotConnectionError, match="not connected"):
        backend.set_scene(default_scene())


def test_a_scene_the_arm_stands_in_is_refused_and_the_arm_stays_still(engine: Engine) -> None:
    from kinteach_gui.robot.kinematics import tcp_poses

    q = engine.status.q.copy()
    tool = tcp_poses(UR5, q[None], default_scene().flange_T_tcp, default_scene().world_T_base)[0][:3, 3]
    source = dict(default_scene().source)
    source["obstacles"] = [{"name": "crate", "type": "box", "size": [0.3, 0.3, 0.3], "xyz": [float(v) for v in tool]}]
    event = apply(engine, scene_from_dict(source), ValidationOptions())
    assert event.kind is EventKind.REFUSED and "the arm stands inside the new scene" in event.detail
    assert "crate" in event.detail and engine.scene.obstacles == ()
    t = engine.status.t
    status = engine.wait_until(lambda s: s.t > t + 1.0, 10)
    assert np.max(np.abs(status.q - q)) < 1e-3


def test_the_simulated_hand_still_demonstrates_after_new_settings(engine: Engine) -> None:
    apply(engine, with_post(), ValidationOptions(clearance_m=0.006))
    since = engine.event_count
    engine.run_demo("pick_place", 1.0, 0)
    assert engine.wait_for_event(lambda e: e.kind is EventKind.DEMO_FINISHED, 60, since=since)


def test_a_scene_chosen_at_connect_replaces_the_cells_only_for_a_safety_administrator(tmp_path: Path,
                                                                                     monkeypatch) -> None:
    from kinteach_gui.core.roles import Role
    from kinteach_gui.storage.accounts import AccountBook

    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "press.yaml").write_text(yaml.safe_dump(dict(default_scene().source, obstacles=[POST])))
    other = tmp_path / "elsewhere.yaml"
    other.write_text(yaml.safe_dump(default_scene().source))
    write_cell_settings(tmp_path, CellSettings(scene="press.yaml"))
    monkeypatch.setenv("KINTEACH_ACCOUNTS", str(tmp_path / "accounts.yaml"))
    book = AccountBook()
    book.add("admin", Role.SAFETY_ADMIN, "admin-secret")
    book.add("prog", Role.PROGRAMMER, "programmer-secret")
    for identity in (book.verify("prog", "programmer-secret"), None):
        made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
        try:
            with pytest.raises(RobotConnectionError, match=r"this cell's scene is set by its safety administrator "
                                                           r"\(press.yaml, in safety.yaml\); leave the scene empty"):
                made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path, scene=other, identity=identity))
        finally:
            made.shutdown()
    for identity, scene in ((book.verify("prog", "programmer-secret"), tmp_path / "scenes" / "press.yaml"),
                            (book.verify("admin", "admin-secret"), other)):
        made = _engine(tmp_path, scene=scene, identity=identity)
        try:
            assert made.scene.digest == scene_from_dict(yaml.safe_load(scene.read_text())).digest
        finally:
            made.shutdown()
