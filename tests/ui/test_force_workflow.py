"""Pressing through the tabs: writing learned with its contact force, checked with its declared contact, executed by
the hybrid controller with the force shown live; wiping a sprung plate on a soft axis chosen in the Execute tab."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.resources import resource_path
from kinteach_gui.engine.events import ContactMode
from tests.ui.workflow import App, close_app, open_app

pytestmark = pytest.mark.slow


@pytest.fixture
def pen_app(qtbot, tmp_path: Path):
    opened = open_app(qtbot, tmp_path / "workspace", scene=resource_path("scenes", "pen.yaml"))
    yield opened
    close_app(opened)


@pytest.fixture
def wipe_app(qtbot, tmp_path: Path):
    opened = open_app(qtbot, tmp_path / "workspace", scene=resource_path("scenes", "wipe.yaml"))
    yield opened
    close_app(opened)


def _learned_with_force(app: App, demo: str) -> Path:
    """The scripted ``demo`` (6 s) learned in the Learn tab with its contact force and saved; the motion file."""
    recording = app.import_demo(demo, seconds=6.0, demo=demo)
    learn = app.learn
    app.window.tabs.setCurrentWidget(learn)
    learn.select_recording(recording)
    learn.force_check.setChecked(True)
    learn.start_learning()
    app.wait(lambda: learn.result is not None, 60)
    assert learn.result.motion.joint_names[-1] == "force_z" and learn.force_plot.isVisible()
    assert "contact force RMS" in learn.result_label.text()
    learn.name_edit.setText(demo)
    saved = learn.save_motion()
    assert saved is not None, learn.save_label.text()
    return saved


def _checked(app: App, motion: Path):
    """``motion`` selected and checked in the Execute tab at speed 1; the tab."""
    execute = app.execute
    app.wait(lambda: execute.motion_combo.findData(str(motion)) >= 0)
    app.window.tabs.setCurrentWidget(execute)
    execute.select_motion(motion)
    execute.speed.setValue(1.0)
    app.hold_still()
    app.check()
    assert execute.checked is not None and execute.checked.report.ok, execute.verdict.text()
    assert execute.checked.plan.force is not None and execute.force_widget.isVisible()
    return execute


def _run(app: App, execute) -> tuple[list[tuple[str, bool]], np.ndarray]:
    """Execute and wait for the end: what the progress line said and whether Contact could be changed, meanwhile; and
    the engine's contact snapshots while pressing (wanted, commanded, measured [N])."""
    execute.execute_button.click()
    seen, forces = [], []

    def look() -> bool:
        seen.append((execute.run_label.text(), execute.pressing_box.isEnabled()))
        contact = app.engine.status.contact
        if contact is not None and contact.mode is ContactMode.CONTACT:
            forces.append((contact.wanted, contact.commanded, contact.measured))
        return "Last run" in execute.run_label.text()

    app.wait(look, timeout_s=120)
    assert "Last run completed" in execute.run_label.text(), execute.run_label.text()
    measured = execute.force_live.curves[2].getData()[1]
    assert measured is not None and np.max(measured) > 2.0  # it pressed, and the screen showed it
    return seen, np.array(forces)


def test_a_writing_demonstration_is_learned_with_its_force_and_run_pressing(pen_app) -> None:
    saved = _learned_with_force(pen_app, "write")
    # Another formulation has no force channel: the box is off and disabled there.
    learn = pen_app.learn
    learn.formulation_combo.setCurrentIndex(learn.formulation_combo.findData("cartesian"))
    assert not learn.force_check.isEnabled() and not learn.force_check.isChecked()
    execute = _checked(pen_app, saved)
    assert execute.pressing.currentData() == "force" and execute.pressing_settings() is None
    seen, forces = _run(pen_app, execute)
    assert np.any(np.abs(forces[:, 1] - forces[:, 0]) > 0.05)  # the engine's force loop commanded its own force
    assert any(text.startswith("Executing with force control:") and ", pressing (wanted" in text for text, _ in seen), seen[-5:]


def test_a_wipe_runs_on_a_soft_axis_chosen_in_the_execute_tab(wipe_app) -> None:
    execute = _checked(wipe_app, _learned_with_force(wipe_app, "wipe"))
    assert execute.pressing.isVisible() and not execute.soft_stiffness.isVisible()
    execute.pressing.setCurrentIndex(execute.pressing.findData("soft"))
    assert execute.soft_stiffness.isVisible() and execute.pressing_settings().stiffness[2] == 100.0
    execute.soft_stiffness.setValue(200.0)
    assert execute.pressing_settings().stiffness[2] == 200.0
    seen, forces = _run(wipe_app, execute)
    assert len(forces) > 10 and np.all(forces[:, 1] == forces[:, 0])  # the engine ran the soft axis: no force loop
    running = [enabled for text, enabled in seen if text.startswith("Executing on a soft axis:")]
    assert running and not any(running), seen[-5:]  # shown while it ran, and locked then
    assert execute.pressing_box.isEnabled()
