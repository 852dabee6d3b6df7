"""Writing with a force through the tabs: learned with its contact force, checked with its declared contact, executed by
the hybrid controller with the force shown live."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.resources import resource_path
from tests.ui.workflow import close_app, open_app

pytestmark = pytest.mark.slow


@pytest.fixture
def pen_app(qtbot, tmp_path: Path):
    opened = open_app(qtbot, tmp_path / "workspace", scene=resource_path("scenes", "pen.yaml"))
    yield opened
    close_app(opened)


def test_a_writing_demonstration_is_learned_with_its_force_and_run_pressing(pen_app) -> None:
    app = pen_app
    recording = app.import_demo("write", seconds=6.0, demo="write")
    learn = app.learn
    app.window.tabs.setCurrentWidget(learn)
    learn.select_recording(recording)
    learn.force_check.setChecked(True)
    learn.start_learning()
    app.wait(lambda: learn.result is not None, 60)
    assert learn.result.motion.joint_names[-1] == "force_z" and learn.force_plot.isVisible()
    assert "contact force RMS" in learn.result_label.text()
    learn.name_edit.setText("write")
    saved = learn.save_motion()
    assert saved is not None, learn.save_label.text()
    # Another formulation has no force channel: the box is off and disabled there.
    learn.formulation_combo.setCurrentIndex(learn.formulation_combo.findData("cartesian"))
    assert not learn.force_check.isEnabled() and not learn.force_check.isChecked()

    execute = app.execute
    app.wait(lambda: execute.motion_combo.findData(str(saved)) >= 0)
    app.window.tabs.setCurrentWidget(execute)
    execute.select_motion(saved)
    execute.speed.setValue(1.0)
    app.hold_still()
    app.check()
    assert execute.checked is not None and execute.checked.report.ok, execute.verdict.text()
    assert execute.checked.plan.force is not None and execute.force_widget.isVisible()
    execute.execute_button.click()
    seen = []
    app.wait(lambda: seen.append(execute.run_label.text()) or "Last run" in execute.run_label.text(), timeout_s=120)
    assert "Last run completed" in execute.run_label.text(), execute.run_label.text()
    assert any("pressing" in text for text in seen), seen[-5:]
    measured = execute.force_live.curves[2].getData()[1]
    assert measured is not None and np.max(measured) > 2.0  # it pressed, and the screen showed it
