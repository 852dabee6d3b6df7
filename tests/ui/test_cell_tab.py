"""The Settings tab on the real-time simulation: the cell's scene, clearance, joint margin and speed limit,
tried before they apply, stored in the workspace, applied to the gate, and shown everywhere they matter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from kinteach_gui.engine.events import EventKind
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.storage.cell_settings import FILE_NAME, read_cell_settings
from tests.ui.test_workflow import _learned
from tests.ui.workflow import App

pytestmark = pytest.mark.slow


def _tried(app: App) -> None:
    cell = app.cell
    app.wait(lambda: "At the arm's present pose" in cell.problem_label.text()
             and not (cell._preview_job and cell._preview_job.running) and not cell._timer.isActive())


def _applied(app: App) -> None:
    cell = app.cell
    cell.apply()
    app.wait(lambda: "Applied" in cell.result_label.text() or "ot applied" in cell.result_label.text())
    assert "Applied" in cell.result_label.text(), cell.result_label.text()


def test_an_obstacle_and_limits_set_on_the_tab_are_stored_and_every_check_runs_under_them(app: App) -> None:
    cell = app.cell
    app.window.tabs.setCurrentWidget(cell)
    app.hold_still()
    old = app.engine.status.safety
    assert app.window.safety_label.text() == f"Safety settings {old[:8]}"
    cell.editor.add_obstacle("cylinder")
    cell.editor.obstacle_name.setText("post")
    cell.editor.obstacle_name.textEdited.emit("post")
    for spin, value in zip(cell.editor.place_spins, (-0.35, -0.3, 0.15), strict=True):
        spin.setValue(value)
    cell.clearance.setValue(8.0)
    cell.joint_margin.setValue(2.0)
    cell.speed_limit.setValue(50.0)
    _tried(app)
    assert "(not applied yet)" in cell.checksum_label.text()
    assert [o.name for o in cell.view.scene.obstacles] == ["post"]  # the preview shows the edit before it applies
    assert app.move.view.scene.obstacles == ()  # the other tabs show what is in force
    _applied(app)

    # Stored: the settings and the scene file they name, which is what the gate checks under.
    stored = read_cell_settings(app.controller.session.workspace.root)
    assert stored.scene == "cell scene.yaml"
    assert (stored.clearance_m, stored.speed_limit) == (0.008, 0.5)
    assert stored.joint_margin_rad == pytest.approx(np.radians(2.0))
    saved = yaml.safe_load((app.controller.session.workspace.root / "scenes" / "cell scene.yaml").read_text())
    post = saved["obstacles"][0]
    assert post["name"] == "post" and post["type"] == "cylinder" and post["xyz"] == [-0.35, -0.3, 0.15]
    # In force: the gate, the status bar, every tab's view.
    options = app.engine.gate_options
    assert (options.clearance_m, options.speed_limit) == (0.008, 0.5)
    new = app.engine.status.safety
    assert new != old
    app.wait(lambda: app.window.safety_label.text() == f"Safety settings {new[:8]}")
    for tab in (app.record, app.learn, app.execute, app.move):
        assert [o.name for o in tab.view.scene.obstacles] == ["post"]
    assert f"In force: {new[:8]}" in cell.checksum_label.text() and "not applied" not in cell.checksum_label.text()
    assert cell.scene_combo.currentData() == "cell scene.yaml"  # read back: what is in force


def test_a_passed_check_is_voided_by_new_settings(app: App) -> None:
    _learned(app, app.import_demo("pick"))
    execute, cell = app.execute, app.cell
    app.check()
    assert execute.can_execute, execute.verdict.text()
    assert f"Safety settings {app.engine.status.safety[:8]}" in execute.verdict.text()
    app.window.tabs.setCurrentWidget(cell)
    cell.clearance.setValue(6.0)
    _tried(app)
    _applied(app)
    app.wait(lambda: not execute.can_execute)
    assert "Check again: the cell's safety settings changed" in execute.verdict.text()
    app.check()
    assert execute.can_execute, execute.verdict.text()
    assert execute.checked.verdict.certified.certificate.options.clearance_m == 0.006


def test_a_clearance_the_arm_does_not_keep_where_it_stands_is_said_before_it_applies(app: App) -> None:
    cell = app.cell
    app.window.tabs.setCurrentWidget(cell)
    app.hold_still()
    cell.clearance.setValue(40.0)
    _tried(app)
    text = cell.problem_label.text()
    assert "⚠ At the arm's present pose" in text and "under the 40.0 mm clearance" in text
    cell.revert()
    cell.editor.add_obstacle("box")
    q, s = app.engine.status.q, app.controller.session  # the box around the arm's tool: the arm stands inside it
    point = tcp_poses(s.model, q[None], s.scene.flange_T_tcp, s.scene.world_T_base)[0][:3, 3]
    for spin, value in zip(cell.editor.place_spins, point, strict=True):
        spin.setValue(float(value))
    _tried(app)
    assert "✘ At the arm's present pose" in cell.problem_label.text()
    assert "inside each other: move or resize the obstacle" in cell.problem_label.text()


def test_bad_settings_are_refused_and_nothing_is_written(app: App) -> None:
    cell = app.cell
    app.window.tabs.setCurrentWidget(cell)
    app.hold_still()
    _tried(app)
    assert not cell.apply_button.isEnabled() and "settings in force" in cell.apply_button.toolTip()
    cell.clearance.setValue(7.0)
    _tried(app)
    assert cell.apply_button.isEnabled()
    for name, problem in (("../outside.yaml", "a file name in the workspace's scenes/ folder"),
                          ("notes.txt", "ending in .yaml")):
        cell.file_edit.setText(name)
        cell.file_edit.textEdited.emit(name)
        app.wait(lambda: not cell._timer.isActive())
        assert problem in cell.problem_label.text()
        assert not cell.apply_button.isEnabled()
        cell.apply()  # even when called directly
        assert problem in cell.result_label.text()
    assert not (app.controller.session.workspace.root / FILE_NAME).exists()
    assert not (app.controller.session.workspace.root / "outside.yaml").exists()
    # Two obstacles of one name: the scene's own check names the field.
    cell.file_edit.setText("twins.yaml")
    cell.file_edit.textEdited.emit("twins.yaml")
    for _ in range(2):
        cell.editor.add_obstacle("sphere")
        cell.editor.obstacle_name.setText("ball")
        cell.editor.obstacle_name.textEdited.emit("ball")
    app.wait(lambda: "used twice" in cell.problem_label.text())
    assert not cell.apply_button.isEnabled()


def test_settings_cannot_apply_while_the_robot_moves(app: App) -> None:
    cell = app.cell
    app.window.tabs.setCurrentWidget(cell)
    app.hold_still()
    cell.clearance.setValue(6.0)
    _tried(app)
    assert cell.apply_button.isEnabled()
    run_id = app.engine.jog_joint(0, -0.3)
    app.wait(lambda: app.engine.status.state is EngineState.EXECUTING)
    app.wait(lambda: not cell.apply_button.isEnabled())  # the tab hears of the state change a moment later
    assert "executing" in cell.apply_button.toolTip()
    since = app.engine.event_count
    cell.apply()  # a click that raced the start of the motion: the engine refuses, the tab says so
    event = app.engine.wait_for_event(lambda e: e.kind in (EventKind.CELL_CHANGED, EventKind.REFUSED), 10, since=since)
    assert event.kind is EventKind.REFUSED
    app.wait(lambda: "Saved to the workspace but not applied" in cell.result_label.text())
    app.engine.wait_for_run(run_id, 30)
    app.wait(lambda: cell.apply_button.isEnabled())


def test_a_stored_scene_of_another_name_is_never_replaced(app: App) -> None:
    cell = app.cell
    root = app.controller.session.workspace.root
    (root / "scenes").mkdir(exist_ok=True)
    (root / "scenes" / "press.yaml").write_text("# someone's cell\n" + yaml.safe_dump(app.engine.scene.source))
    app.hold_still()
    cell.clearance.setValue(7.0)
    cell.file_edit.setText("press.yaml")
    cell.file_edit.textEdited.emit("press.yaml")
    _tried(app)
    cell.apply()
    assert "scenes/press.yaml exists already; choose another name" in cell.result_label.text()
    assert (root / "scenes" / "press.yaml").read_text().startswith("# someone's cell")
    assert not (root / FILE_NAME).exists()


def test_when_the_settings_cannot_be_written_the_scene_file_is_put_back(app: App, monkeypatch) -> None:
    import kinteach_gui.ui.cell_tab as cell_tab

    cell = app.cell
    app.hold_still()
    cell.editor.add_obstacle("sphere")
    _tried(app)
    _applied(app)  # stored: scenes/cell scene.yaml with the sphere
    root = app.controller.session.workspace.root
    stored = (root / "scenes" / "cell scene.yaml").read_text()
    settings = (root / FILE_NAME).read_text()

    def full(*_args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cell_tab, "write_cell_settings", full)
    cell.editor.remove_obstacle()
    cell.clearance.setValue(9.0)
    _tried(app)
    cell.apply()
    assert "Nothing was changed: [Errno 28] No space left on device" in cell.result_label.text()
    assert (root / "scenes" / "cell scene.yaml").read_text() == stored  # the sphere is still there
    assert (root / FILE_NAME).read_text() == settings


def test_a_scene_chosen_on_the_connect_screen_is_said_and_saved_under_a_new_name(qtbot, tmp_path: Path) -> None:
    from kinteach_gui.robot.scene import default_scene
    from tests.ui.workflow import close_app, open_app

    workspace = tmp_path / "ws"
    (workspace / "scenes").mkdir(parents=True)
    kept = dict(default_scene().source, obstacles=[{"name": "keep", "type": "sphere", "radius": 0.05,
                                                    "xyz": [0.4, 0.4, 0.3]}])
    (workspace / "scenes" / "cell scene.yaml").write_text(yaml.safe_dump(kept))
    chosen = tmp_path / "bench.yaml"
    chosen.write_text(yaml.safe_dump(dict(default_scene().source, name="bench")))
    opened = open_app(qtbot, workspace, scene=chosen)
    try:
        cell = opened.cell
        assert "In force now: the scene chosen on the connect screen" in cell.origin_label.text()
        assert cell.file_edit.text() == "cell scene 2.yaml"  # not the stored one, which it would replace
        assert cell.editor.source()["name"] == "bench"
    finally:
        close_app(opened)
    assert yaml.safe_load((workspace / "scenes" / "cell scene.yaml").read_text()) == kept
