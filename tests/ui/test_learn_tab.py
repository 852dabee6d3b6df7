"""Learn tab: validated parameters, learning in the background, preview figures, saving versions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt

from kinteach_gui.storage.demonstration import Demonstration, load_demonstration, write_demonstration_csv
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.teaching.learning import LearnParameters, learn
from kinteach_gui.ui.fields import format_vector
from tests.ui.workflow import App

pytestmark = pytest.mark.slow


@pytest.fixture
def recorded(app: App) -> Path:
    path = app.import_demo("curve", seconds=3.0)
    app.window.tabs.setCurrentWidget(app.learn)
    app.wait(lambda: app.learn.recording_combo.findData(str(path)) >= 0)
    app.learn.select_recording(path)
    return path


def learn_now(app: App) -> None:
    app.learn.start_learning()
    app.wait(lambda: not app.learn.busy)


def test_the_preview_matches_an_independent_replay_and_saves_with_metadata(app: App, recorded: Path) -> None:
    tab = app.learn
    learn_now(app)
    result = tab.result
    assert result is not None, tab.result_label.text()
    demo = load_demonstration(recorded, app.engine.model.joint_names, trim_threshold=app.controller.session.trim_threshold)
    alpha_x = float(tab.fields["alpha_x"].text())  # ln 100 as the field shows it, to 6 decimals
    expected = learn(demo, LearnParameters(alpha_x=alpha_x))  # the same defaults, computed here
    assert result.rms_error == pytest.approx(expected.rms_error, rel=1e-9)
    assert f"RMS {expected.rms_error * 1000:.2f} mrad" in tab.result_label.text()
    assert len(tab.joint_plot.getPlotItem().listDataItems()) == 2 * app.engine.model.dof  # demo and replay per joint
    errors = tab.error_plot.getPlotItem().listDataItems()  # their difference, which the eye cannot see there
    assert len(errors) == app.engine.model.dof
    for i, curve in enumerate(errors):
        _, shown = curve.getOriginalDataset()
        assert np.allclose(shown, 1000 * (result.reproduced[:, i] - result.demonstrated[:, i]))
    assert tab.error_plot.getPlotItem().getAxis("left").labelUnits == "mrad"
    assert "demonstration" in tab.view.legend.text() and "reproduction" in tab.view.legend.text()
    tab.name_edit.setText("curve motion")
    first = tab.save_motion()
    second = tab.save_motion()
    assert (first.parent.name, first.name, second.name) == ("curve motion", "v001.yaml", "v002.yaml")
    motion = load_motion(first)
    assert motion.formulation == "joint" and motion.robot == "ur5e" and motion.parameters["K"] == 100.0
    assert motion.source_path == str(recorded) and len(motion.source_sha256) == 64
    assert motion.parameters["D"] == pytest.approx(20.0)  # linked: 2√K
    assert "Saved curve motion v002" in tab.save_label.text()
    tab.formulation_combo.setCurrentIndex(tab.formulation_combo.findData("cartesian"))
    assert tab.save_label.text() == ""  # it used to still say "Saved … v002" of the joint motion


@pytest.mark.parametrize(("field", "text", "problem"), [
    ("k", "abc", "'abc' is not a number"), ("n_bases", "2.5", "not a whole number"), ("k", "-3", "between"),
    ("dt", "nan", "finite"),
])
def test_a_bad_parameter_is_shown_inline_and_nothing_stale_is_kept(app: App, recorded: Path, field: str, text: str, problem: str) -> None:
    tab = app.learn
    learn_now(app)
    assert tab.save_button.isEnabled()
    tab.fields[field].setText(text)
    assert problem in tab.fields[field].error.text() and tab.fields[field].error.isVisibleTo(tab)
    assert not tab.learn_button.isEnabled() and problem in tab.learn_button.toolTip()
    assert tab.result is None and not tab.save_button.isEnabled()  # the old preview cannot be saved
    assert "out of date" in tab.result_label.text()


def test_d_follows_k_until_unlinked(app: App, recorded: Path) -> None:
    tab = app.learn
    tab.fields["k"].setText("400")
    assert tab.fields["d"].text() == "40" and not tab.fields["d"].isEnabled()
    tab.link_d.setChecked(False)
    tab.fields["d"].setText("25")
    learn_now(app)
    assert tab.result.motion.parameters["D"] == 25.0 and tab.result.motion.parameters["K"] == 400.0
    assert tab.result.motion.parameters["end_at_rest"] is True
    tab.end_at_rest_check.setChecked(False)  # the plain least-squares fit
    assert tab.result is None
    learn_now(app)
    assert tab.result.motion.parameters["end_at_rest"] is False


@pytest.mark.parametrize("formulation", ["cartesian", "rosdmp", "reversible"])
def test_every_formulation_learns_from_the_tab(app: App, recorded: Path, formulation: str) -> None:
    tab = app.learn
    tab.formulation_combo.setCurrentIndex(tab.formulation_combo.findData(formulation))
    if formulation == "rosdmp":
        assert not tab.fields["width"].isEnabled()  # not a parameter of that formulation
        tab.stamps_combo.setCurrentIndex(tab.stamps_combo.findData("index"))  # as the ROS DMP tutorial learned
    assert tab.stamps_combo.isEnabled() == (formulation == "rosdmp")
    assert tab.end_at_rest_check.isEnabled() == (formulation != "rosdmp")
    learn_now(app)
    assert tab.result is not None and tab.result.motion.formulation == formulation, tab.result_label.text()
    unit = "mm" if formulation == "cartesian" else "mrad"
    assert f" {unit}" in tab.result_label.text()
    assert np.isfinite(tab.result.max_error) and tab.result.rms_error < (0.005 if formulation == "cartesian" else 0.02)


def test_a_recording_too_short_to_learn_says_why(app: App) -> None:
    session = app.controller.session
    from kinteach_gui.storage.demonstration import Demonstration
    from kinteach_gui.storage.recording import write_recording

    model = app.engine.model
    still = Demonstration(np.arange(50) * 0.002, np.tile(model.home, (50, 1)), model.joint_names, Path("still"), "")
    write_recording(still, session.workspace.recordings / "still", model.id)
    session.refresh_library()
    app.wait(lambda: app.learn.recording_combo.count() == 1)
    app.window.tabs.setCurrentWidget(app.learn)
    learn_now(app)
    assert app.learn.result is None
    assert "Not learned" in app.learn.result_label.text() and "nothing is left after trimming" in app.learn.result_label.text()


def _cartesian_motion_in_execute(app: App, name: str) -> str:
    """Learn a Cartesian motion from the selected recording, save it as ``name`` and choose it in the
    Execute tab; returns the Learn tab's result text."""
    tab = app.learn
    tab.formulation_combo.setCurrentIndex(tab.formulation_combo.findData("cartesian"))
    learn_now(app)
    text = tab.result_label.text()
    tab.name_edit.setText(name)
    path = tab.save_motion()
    execute = app.execute
    app.window.tabs.setCurrentWidget(execute)
    app.wait(lambda: execute.motion_combo.findData(str(path)) >= 0)
    execute.motion_combo.setCurrentIndex(execute.motion_combo.findData(str(path)))
    return text


def test_a_cartesian_motion_is_checked_in_the_arm_posture_it_was_taught_in(app: App, recorded: Path) -> None:
    """The Learn tab reports the position error in mm and the tool's angle; Execute plans IK from the
    demonstration's first joints unless the user picks the robot's."""
    tab = app.learn
    text = _cartesian_motion_in_execute(app, "cartesian curve")
    assert "position RMS" in text and " mm, max " in text and "orientation RMS" in text and "mrad (" in text, text
    execute = app.execute
    assert execute.ik_seed.isVisibleTo(execute) and execute.ik_seed.currentData() == "demo"
    app.hold_still()
    app.check()
    first = load_demonstration(recorded, app.engine.model.joint_names).positions[0]
    planned = execute.checked.plan.in_order(app.engine.model.joint_names).positions[0]
    assert np.abs(planned - first).max() < 0.05, execute.verdict.text()
    execute.ik_seed.setCurrentIndex(execute.ik_seed.findData("robot"))
    assert execute.checked is None and "the arm posture changed" in execute.verdict.text()
    tab.formulation_combo.setCurrentIndex(tab.formulation_combo.findData("joint"))
    joint_motion = app.learn_motion(recorded, "joint curve")
    execute.motion_combo.setCurrentIndex(execute.motion_combo.findData(str(joint_motion)))
    assert execute.motion.formulation == "joint", execute.motion_label.text()
    assert not execute.ik_seed.isVisibleTo(execute)  # joints need no IK


def test_the_slower_timing_offered_for_a_cartesian_motion_passes_at_once(app: App, recorded: Path) -> None:
    """It used to say ~1.6× more on every click (τ 5.87 → 46.4 s after four, still failing)."""
    _cartesian_motion_in_execute(app, "fast curve")
    execute = app.execute
    app.hold_still()
    execute.tau.setText(f"{0.25 * execute.motion.duration:.3f}")  # four times as fast as demonstrated
    app.check()
    assert not execute.can_execute and "acceleration" in execute.verdict.text(), execute.verdict.text()
    assert execute.slower_button.isVisibleTo(execute)
    asked = execute.checked.report.time_scale * execute.checked.plan.duration
    execute.slower_button.click()
    app.wait(lambda: not execute.busy)
    assert execute.can_execute, execute.verdict.text()
    assert execute.checked.plan.duration == pytest.approx(1.02 * asked, rel=0.01)  # the duration it offered


def test_a_goal_out_of_reach_is_drawn_and_a_goal_within_reach_offered(app: App, recorded: Path) -> None:
    _cartesian_motion_in_execute(app, "far curve")
    execute = app.execute
    goal = execute.goal.pose()
    goal[0] += 0.6
    execute.goal.field.setText(format_vector(goal))
    app.hold_still()
    app.check()
    assert "leaves the ur5e's reach" in execute.verdict.text(), execute.verdict.text()
    assert "unreachable" in execute.view.paths and "out of reach" in execute.view.legend.text()
    assert execute.fit_button.isVisibleTo(execute) and not execute.can_execute
    assert execute.fit_button.text() == "Use the goal that stays within reach"  # the start was not moved
    execute.fit_button.click()
    app.wait(lambda: not execute.busy)
    assert "leaves" not in execute.verdict.text() and "unreachable" not in execute.view.paths, execute.verdict.text()
    assert execute.checked is not None  # planned and checked (whether it passes is the check's to say)


def test_every_parameter_explains_itself_and_resets_to_its_default(app: App, recorded: Path) -> None:
    tab = app.learn
    defaults = {key: field.text() for key, field in tab.fields.items()}
    for key, field in tab.fields.items():
        tip = field.edit.toolTip()
        assert " to " in tip and len(tip) > 40, (key, tip)  # what it is and its range
    tab.fields["k"].setText("5")
    tab.link_d.setChecked(False)
    tab.fields["d"].setText("3")
    tab.fields["n_bases"].setText("abc")
    tab.stamps_combo.setCurrentIndex(1)
    tab.end_at_rest_check.setChecked(False)
    assert not tab.learn_button.isEnabled()
    tab.defaults_button.click()
    assert {key: field.text() for key, field in tab.fields.items()} == defaults
    assert tab.link_d.isChecked() and tab.stamps_combo.currentData() == "recorded" and tab.end_at_rest_check.isChecked()
    assert tab.learn_button.isEnabled()


def _imported(app: App, name: str, seconds: float) -> Path:
    path = app.import_demo(name, seconds=seconds)
    app.window.tabs.setCurrentWidget(app.learn)
    app.wait(lambda: app.learn.extra_list.count() > 0 and app.learn.recording_combo.findData(str(path)) >= 0)
    return path


def test_several_recordings_learn_their_mean_with_its_band_and_save_where_it_came_from(app: App) -> None:
    paths = [_imported(app, f"pick {i}", seconds) for i, seconds in enumerate((3.0, 3.3, 3.6))]
    tab = app.learn
    tab.select_recording(paths[0])
    tab.set_extra(paths[1])
    tab.set_extra(paths[2])
    assert tab.extras() == ([paths[1], paths[2]], []) and tab.model_combo.isEnabled()
    learn_now(app)
    several = tab.several
    assert several is not None, tab.result_label.text()
    assert sorted(several.roles) == ["member", "member", "reference"]
    assert "Combined: 3 of 3 demonstrations, GMR with" in tab.result_label.text()
    # Per axis: three aligned demonstrations, the band's two edges and the mean.
    assert len(tab.joint_plot.getPlotItem().listDataItems()) == 3 * (3 + 3)
    spread = tab.error_plot.getPlotItem().listDataItems()[0].getOriginalDataset()[1]
    assert np.allclose(spread, several.mean_path.position_spread * 1000)
    assert "mean of the demonstrations" in tab.view.legend.text() and "±2σ" in tab.view.legend.text()
    tab.name_edit.setText("pick mean")
    motion = load_motion(tab.save_motion())
    assert [d["path"] for d in motion.demonstrations] == [str(p) for p in paths]
    assert motion.parameters["model"] == "gmr"
    tab.set_extra(paths[2], Qt.CheckState.Unchecked)
    assert tab.result is None and tab.several is None and not tab.redemonstrate_button.isVisible()


def _imported_part(app: App, name: str, source: Path, span: tuple[float, float], tmp: Path) -> Path:
    """The part ``span`` (fractions of its duration) of the recording ``source``, imported as ``name``."""
    demo = load_demonstration(source, app.engine.model.joint_names)
    keep = (demo.times >= span[0] * demo.times[-1]) & (demo.times <= span[1] * demo.times[-1])
    csv = tmp / f"{name}.csv"
    write_demonstration_csv(Demonstration(demo.times[keep] - demo.times[keep][0], demo.positions[keep], demo.joint_names,
                                          csv, ""), csv)
    app.window.tabs.setCurrentWidget(app.record)
    path = app.record.import_file(csv)
    assert path is not None, app.record.library_message.text()
    app.idle_library()
    app.window.tabs.setCurrentWidget(app.learn)
    app.wait(lambda: app.learn.recording_combo.findData(str(path)) >= 0)
    return path


def test_a_part_covered_once_is_offered_again_and_its_new_recording_comes_in_as_partial(app: App, tmp_path: Path) -> None:
    main = _imported(app, "pick whole", 3.0)
    part = _imported_part(app, "pick start", _imported(app, "pick other", 3.4), (0.0, 0.5), tmp_path)
    tab = app.learn
    tab.select_recording(main)
    tab.set_extra(part, Qt.CheckState.PartiallyChecked)
    assert tab.extras() == ([], [part])
    learn_now(app)
    several = tab.several
    assert several is not None, tab.result_label.text()
    assert several.roles == ("reference", "partial") and several.parts, tab.result_label.text()
    assert tab.parts_list.count() == len(several.parts) and tab.redemonstrate_button.isEnabled()
    assert "only 1 demonstration covers it" in tab.parts_list.item(0).text()
    app.hold_still()
    app.window.tabs.setCurrentWidget(tab)
    tab.redemonstrate()
    assert app.window.tabs.currentWidget() is app.record  # the person records the part there
    start = several.learned.demonstration.positions[int(np.searchsorted(several.learned.demonstration.times,
                                                                        several.parts[0].start_s))]
    app.wait(lambda: np.max(np.abs(app.engine.status.q - start)) < 2e-3, 60)  # the checked move went there
    again = app.import_demo("pick again", seconds=3.2)  # what the person records
    app.window.tabs.setCurrentWidget(tab)
    app.wait(lambda: any(tab.extra_list.item(i).data(Qt.ItemDataRole.UserRole) == str(again)
                         for i in range(tab.extra_list.count())))
    whole, partial = tab.extras()
    assert whole == [] and sorted(partial) == sorted([part, again])
    assert "added as a partial demonstration" in tab.result_label.text()


def test_a_click_ticks_a_whole_demonstration_a_second_a_partial_one_and_a_refresh_keeps_the_preview(app: App) -> None:
    main, other = _imported(app, "pick a", 3.0), _imported(app, "pick b", 3.3)
    tab = app.learn
    tab.select_recording(main)
    item = next(tab.extra_list.item(i) for i in range(tab.extra_list.count())
                if tab.extra_list.item(i).data(Qt.ItemDataRole.UserRole) == str(other))
    seen = []
    for _ in range(3):  # what a click does: Qt flips the box, the tab moves the recording on from its last state
        item.setCheckState(Qt.CheckState.Unchecked if item.checkState() is Qt.CheckState.Checked else Qt.CheckState.Checked)
        seen.append(tab.extras())
    assert seen == [([other], []), ([], [other]), ([], [])]
    tab.set_extra(other)
    learn_now(app)
    assert tab.several is not None, tab.result_label.text()
    app.controller.session.refresh_library()  # as saving or a rename elsewhere does
    app.idle_library()
    assert tab.several is not None and tab.result is not None and tab.save_button.isEnabled()
