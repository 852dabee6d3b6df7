"""Record tab: hand-guided recording with the simulated hand, counters, trim, and the recordings list."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt

from kinteach_gui.engine.states import EngineState
from kinteach_gui.storage.demonstration import load_demonstration
from tests.ui.workflow import App

pytestmark = pytest.mark.slow


@pytest.fixture(autouse=True)
def _record_tab_in_front(app: App) -> None:
    app.window.tabs.setCurrentWidget(app.record)


def test_freedrive_and_the_keys_guide_the_arm_into_a_recording(app: App, qtbot) -> None:
    record = app.record
    record.freedrive_button.click()
    app.wait(lambda: app.engine.status.state is EngineState.FREEDRIVE)
    assert "ON" in record.freedrive_button.text()
    record.name_edit.setText("by hand")
    app.window.activateWindow()
    record.name_edit.setFocus()
    qtbot.waitUntil(record.name_edit.hasFocus)
    qtbot.keyClick(record.name_edit, Qt.Key.Key_F9)  # the hotkey starts ...
    app.wait(lambda: app.engine.status.recording)
    start = app.engine.status.q.copy()
    tcp0 = record.view.tcp.copy()
    for _ in range(8):  # 8 cm along +x, pushed with the arrow key
        qtbot.keyClick(record.view, Qt.Key.Key_Right)
    app.wait(lambda: record.view.tcp[0] - tcp0[0] > 0.05, timeout_s=20)
    qtbot.keyClick(record.view, Qt.Key.Key_F9)  # ... and stops the recording
    app.wait(lambda: record.selected_path() is not None and record.selected_path().name == "by hand")
    record.release_hand()
    demo = load_demonstration(record.selected_path())
    assert demo.tcp_pose[-1, 0] - demo.tcp_pose[0, 0] > 0.05  # the TCP went along +x
    assert np.max(np.abs(demo.positions[-1] - start)) > 0.05
    assert np.allclose(np.diff(demo.times), 0.002, atol=1e-6)  # 500 Hz, nothing dropped
    assert "dropped 0" in record.counters.text()
    app.wait(lambda: "learning uses" in record.trim_label.text())
    assert "trimmed" in record.trim_label.text()


def test_guiding_needs_freedrive(app: App, qtbot) -> None:
    record = app.record
    qtbot.keyClick(record.view, Qt.Key.Key_Up)
    assert "Turn freedrive on first" in record.record_state.text()
    assert record.view.hand_target is None


def test_a_scripted_demonstration_takes_the_hand_marker_away(app: App) -> None:
    """The yellow dot of a hand pulled before used to stay after the simulated operator's demo."""
    record = app.record
    record.freedrive_button.setChecked(True)
    app.wait(lambda: app.engine.status.state is EngineState.FREEDRIVE)
    record.view.pull_hand(record.view.tcp + np.array([0.0, 0.0, 0.02]))
    assert record.view.hand_target is not None
    record.release_hand()
    record.view.pull_hand(record.view.tcp + np.array([0.0, 0.0, 0.02]))  # held again, then a demo
    app.record_demo("scripted", seconds=2.0)
    assert record.view.hand_target is None


def test_recording_by_hand_needs_freedrive(app: App) -> None:
    """A recording started with freedrive off used to be saved, motionless."""
    record = app.record
    record.countdown_spin.setValue(0)
    record.name_edit.setText("held")
    record.record_button.click()
    assert "Turn freedrive on first" in record.record_state.text() and "Nothing was recorded" in record.record_state.text()
    assert not app.engine.status.recording and record.recordings.count() == 0


def test_a_countdown_delays_the_start_and_can_be_cancelled(app: App, qtbot) -> None:
    record = app.record
    record.freedrive_button.setChecked(True)
    app.wait(lambda: app.engine.status.state is EngineState.FREEDRIVE)
    record.countdown_spin.setValue(2)
    record.name_edit.setText("counted")
    record.record_button.click()
    assert "starts in 2 s" in record.record_state.text()
    assert not app.engine.status.recording
    record.record_button.click()  # cancel
    assert "cancelled" in record.record_state.text()
    qtbot.wait(2500)
    assert not app.engine.status.recording and not (app.engine.status.recorded)


def test_a_taken_or_bad_name_is_refused_inline(app: App) -> None:
    record = app.record
    first = app.record_demo("same", seconds=2.0)
    record.name_edit.setText("same")
    assert "already exists" in record.name_error.text() and record.name_error.isVisibleTo(record)
    record.record_button.click()
    assert not app.engine.status.recording
    record.name_edit.setText("a/b")
    assert "cannot hold '/'" in record.name_error.text()
    assert first.exists()


def test_rename_delete_undo_export_and_import(app: App, tmp_path: Path) -> None:
    record = app.record
    path = app.record_demo("first", seconds=2.0)
    renamed = record.rename_selected("renamed")
    assert renamed is not None and renamed.name == "renamed" and not path.exists()
    app.wait(lambda: record.selected_path() == renamed)
    exported = tmp_path / "out.csv"
    record.export_selected(exported)
    assert exported.exists() and "Exported" in record.library_message.text()
    app.wait(lambda: record._showing_recording)  # its plots are on screen
    record.delete_selected()
    assert not renamed.exists() and "trash" in record.library_message.text()
    assert not record._showing_recording and not record.live_button.isVisibleTo(record)  # live, not the deleted one's plots
    app.wait(lambda: record.recordings.count() == 0)
    record.undo_delete()
    assert renamed.exists()
    app.wait(lambda: record.recordings.count() == 1)
    record.export_selected(exported)  # never overwrites
    assert "exists" in record.library_message.text()
    imported = record.import_file(exported)
    assert imported is not None and imported.name == "out"
    app.wait(lambda: record.recordings.count() == 2)
    original, copy = load_demonstration(renamed), load_demonstration(imported)
    np.testing.assert_allclose(copy.positions, original.positions, atol=1e-9)


def test_an_import_with_the_wrong_joints_says_what_is_expected(app: App, tmp_path: Path) -> None:
    record = app.record
    bad = tmp_path / "panda.csv"
    bad.write_text("t,panda_joint1,panda_joint2\n0,0,0\n0.01,0.1,0.1\n")
    assert record.import_file(bad) is None
    message = record.library_message.text()
    assert message.startswith("Not imported:") and "shoulder_pan_joint" in message
    assert record.recordings.count() == 0


def test_a_damaged_recording_is_listed_with_its_reason(app: App) -> None:
    broken = app.controller.session.workspace.recordings / "broken.mcap"
    broken.write_bytes(b"not an mcap file")
    app.controller.session.refresh_library()
    app.wait(lambda: app.record.recordings.count() == 1)
    item = app.record.recordings.item(0)
    assert "damaged" in item.text() and item.toolTip()
    assert app.learn.recording_combo.count() == 0  # nothing to learn from it


def test_plots_show_the_selected_recording_and_go_back_to_live(app: App) -> None:
    record = app.record
    path = app.record_demo("shown", seconds=2.0)
    app.wait(lambda: "recording" in record.joint_plot.plot.getPlotItem().titleLabel.text)
    assert path.name in record.joint_plot.plot.getPlotItem().titleLabel.text
    assert record.live_button.isVisibleTo(record)
    # Torques too (only forces were shown), all the recording's samples drawn.
    for plot in (record.wrench_plot, record.torque_plot):
        assert path.name in plot.plot.getPlotItem().titleLabel.text
        assert [c.name() for c in plot.curves][-1] in ("Fz", "Tz") and len(plot.curves[2].xData) > 100
    record.live_button.click()
    assert "live" in record.joint_plot.plot.getPlotItem().titleLabel.text
    curve = record.joint_plot.curves[0]
    app.wait(lambda: curve.xData is not None and len(curve.xData) > 10 and curve.xData[0] < 0)
    x = curve.xData  # what was handed to setData (getData is the clipped, downsampled view)
    assert x[-1] == pytest.approx(0.0) and x[0] >= -5.0  # the last five seconds, newest at 0


def test_plot_axes_keep_their_units_whatever_the_data(qtbot) -> None:
    """A force axis used to switch between mN and N as the values changed (pyqtgraph's SI prefixes)."""
    from kinteach_gui.ui.plots import RollingPlot, make_plot

    widget = make_plot("Force on the tool", "force", "N")
    qtbot.addWidget(widget)
    plot = RollingPlot(widget, ("Fx", "Fy", "Fz"))
    t = np.linspace(0.0, 1.0, 100)
    for scale in (1e-3, 1.0, 50.0):
        plot.append(t + plot._count, scale * np.column_stack([np.sin(t)] * 3))
        plot.redraw()
        axis = widget.getAxis("left")
        assert axis.autoSIPrefixScale == 1.0 and "(N)" in axis.labelString()

