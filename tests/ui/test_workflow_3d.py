"""The workflow with the OpenGL 3D views (under Xvfb): every tab's view is 3D and draws the robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.ui.workflow import close_app, open_app

pytestmark = [pytest.mark.xvfb, pytest.mark.slow]


def test_record_learn_check_execute_with_3d_views(qtbot, tmp_path: Path) -> None:
    app = open_app(qtbot, tmp_path / "workspace")
    try:
        app.window.show()
        qtbot.waitExposed(app.window)
        views = [app.record.view, app.learn.view, app.execute.view]
        assert all(view.is_3d for view in views)
        motion = app.learn_motion(app.record_demo("pick", seconds=3.0), "pick")
        app.hold_still()
        app.window.tabs.setCurrentWidget(app.execute)
        app.execute.select_motion(motion)
        goal = app.execute.goal.joints()
        goal[0] += 0.3
        app.execute.goal.set_joints(goal)
        app.execute.speed.setValue(1.0)
        app.check()
        assert app.execute.can_execute, app.execute.verdict.text()
        assert app.execute.view.paths["plan"].shape[1] == 3
        app.execute.execute_button.click()
        app.wait(lambda: "Last run" in app.execute.run_label.text(), timeout_s=90)
        assert "completed" in app.execute.run_label.text()
        assert np.max(np.abs(app.engine.status.q - goal)) < 0.01
        image = app.window.grab().toImage()  # the 3D view is part of the window's picture
        assert not image.isNull() and image.width() >= 1000
        frame = app.execute.view._impl.grabFramebuffer()
        assert len({frame.pixel(x, y) for x in range(0, frame.width(), 23) for y in range(0, frame.height(), 23)}) > 20
    finally:
        close_app(app)
