"""The Refine tab on the real-time simulation: hold a learned motion's path, a scripted person bends it in one
pass, the plots follow, undo and save as a new version that names its parent and needs its own check."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.backends.corrective_intent import CorrectiveIntent
from kinteach_gui.engine.events import RunKind
from kinteach_gui.motion import ReversibleDMP
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.teaching.primitives import motion_from_primitive
from tests.accounts import PASSWORDS
from tests.ui.workflow import App, close_app, open_app

pytestmark = pytest.mark.slow


def _bent(held: np.ndarray) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(held, axis=0), axis=1))])
    f = arc / arc[-1]
    lift = np.where((f > 0.3) & (f < 0.7), np.sin((f - 0.3) / 0.4 * np.pi) ** 2, 0.0)
    return held + 0.015 * lift[:, None] * np.array([0.0, 0.0, 1.0])


def test_a_pass_bends_the_path_on_screen_and_the_result_is_saved_as_a_new_version(app: App) -> None:
    path = _sweep(app)
    refine = app.controller.refine_tab
    app.window.tabs.setCurrentWidget(refine)
    app.wait(lambda: refine.motion_combo.findData(str(path)) >= 0)
    refine.select_motion(path)
    assert refine.held is not None and not refine.save_button.isEnabled(), refine.motion_label.text()
    assert "v001" in refine.motion_label.text()
    refine.hold()
    app.wait(lambda: refine.running or "Not holding" in refine.status_label.text(), 60)
    app.wait(lambda: app.engine.status.run_kind is RunKind.REFINE, 60)
    assert refine.running, refine.status_label.text()
    assert not refine.stiffness.isEnabled() and not refine.motion_combo.isEnabled()  # a run keeps its gains
    app.engine.guide(CorrectiveIntent(_bent(refine.held), 1000.0, 40.0, 1))
    app.wait(lambda: (refine.snapshot is not None and refine.snapshot.passes >= 1) or not refine.running, 120)
    assert refine.running and refine.snapshot.passes >= 1, (refine.status_label.text(), app.engine.status)
    app.wait(lambda: "Pass 2" in refine.status_label.text())
    refine.finish()
    app.wait(lambda: not refine.running, 30)
    assert "Finished: refinement finished after 1 pass" in refine.status_label.text()
    distance = refine.distance_curve.yData
    assert distance.max() > 8.0 and len(refine._shading) >= 1  # mm: the bent stretch is drawn and shaded
    assert len(refine.curves["top"][1].xData) == len(refine.held)
    refine.undo()
    assert np.max(refine.distance_curve.yData) < 1e-9 and not refine.save_button.isEnabled()
    refine.history.append(refine.snapshot.weights.copy())  # (redo: the pass, as it was)
    refine._draw()
    refine._update_buttons()
    assert refine.save_button.isEnabled()
    refine.save()
    app.wait(lambda: refine.saved_path is not None or "Not saved" in refine.save_label.text(), 60)
    assert refine.saved_path is not None, refine.save_label.text()
    new = load_motion(refine.saved_path)
    assert new.version == 2 and new.parent_version == 1 and "refined from v001" in new.notes
    assert "Check it in the Execute tab" in refine.save_label.text()
    app.wait(lambda: app.execute.motion_combo.findData(str(refine.saved_path)) >= 0)


def _sweep(app: App):
    """A motion of the library: the base turned by 0.8 rad in 4 s from where the arm stands (a path that does
    not turn back on itself, as `make demo` refines; a pick's down-and-up does: docs/screens.md, Refine)."""
    t = np.linspace(0.0, 4.0, 501)
    s = 10 * (t / 4.0) ** 3 - 15 * (t / 4.0) ** 4 + 6 * (t / 4.0) ** 5
    model = app.engine.model
    sweep = ReversibleDMP(model.dof).imitate(t, app.engine.status.q + np.outer(s, np.eye(model.dof)[0] * 0.8))
    path = app.controller.session.workspace.save_motion_version(
        motion_from_primitive(sweep, "sweep", model.joint_names, model.id))
    app.controller.session.refresh_library()
    return path


def test_an_operator_cannot_refine(qtbot, tmp_path, accounts) -> None:
    app = open_app(qtbot, tmp_path / "workspace", identity=accounts.verify("op", PASSWORDS["op"]))
    try:
        refine = app.controller.refine_tab
        assert not refine.hold_button.isEnabled() and not refine.save_button.isEnabled()
        assert "operator" in refine.lock.banner.text()
    finally:
        close_app(app)
