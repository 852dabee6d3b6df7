"""The desktop workflow on an emulated UR5 (CB3, 125 Hz) through ur-rtde: guide, record, learn, check, execute, fault."""

from __future__ import annotations

import time

import numpy as np
import pytest

from kinteach_gui.engine.events import EventKind
from kinteach_gui.engine.states import EngineState
from kinteach_gui.storage.demonstration import load_demonstration
from tests.backends.ur_rig import UNLOCK_DELAY_S, running_emulator
from tests.ui.workflow import close_app, open_app

pytestmark = pytest.mark.slow


def test_guide_record_learn_check_execute_and_recover_on_a_ur(qtbot, tmp_path) -> None:
    with running_emulator("ur5") as emulator:
        app = open_app(qtbot, tmp_path / "ws", robot="ur5", backend="ur-rtde", host="127.0.0.1")
        try:
            record = app.record
            assert not hasattr(record, "demo_button")  # scripted demos are for the simulation only
            record.freedrive_button.setChecked(True)
            try:
                app.wait(lambda: app.engine.status.state is EngineState.FREEDRIVE and emulator.status()["teach"], 10)
            except Exception:
                raise AssertionError(f"no freedrive: {app.engine.status}; {emulator.status()['log']}") from None
            record.countdown_spin.setValue(0)
            record.name_edit.setText("guided")
            record.start_recording()
            emulator.demo("pick_place", 4.0)  # the hand on the real arm
            app.qtbot.wait(1000)
            app.wait(lambda: not emulator.status()["demo_running"], 60)  # the hand has let go
            record.stop_recording()
            app.wait(lambda: record.selected_path() is not None and record.selected_path().name == "guided", 60)
            assert record.record_state.text().startswith("Saved guided"), record.record_state.text()
            app.idle_library()
            demo = load_demonstration(record.selected_path())
            assert demo.period == pytest.approx(1 / 125, rel=1e-3) and demo.duration > 5.0  # 1.5 s approach + 4 s
            assert np.ptp(demo.tcp_pose[:, 1]) > 0.2  # the pick at +y and the place at −y

            path = app.learn_motion(record.selected_path(), "guided")
            app.hold_still()
            execute = app.execute
            app.window.tabs.setCurrentWidget(execute)
            execute.select_motion(path)
            goal = execute.goal.joints()
            goal[0] += 0.2
            execute.goal.set_joints(goal)
            execute.speed.setValue(1.0)
            app.check()
            assert execute.can_execute, execute.verdict.text()
            execute.execute_button.click()
            try:
                app.wait(lambda: "Last run" in execute.run_label.text(), timeout_s=60)
            except Exception:
                raise AssertionError(f"the run did not finish: {app.engine.status}; {app.engine.last_result}; "
                                     f"{emulator.status()['log']}") from None
            assert "Last run completed" in execute.run_label.text(), execute.run_label.text()
            assert np.max(np.abs(np.array(emulator.status()["q"]) - goal)) < 0.01

            emulator.inject("protective-stop")
            app.wait(lambda: app.window.fault_banner.isVisible(), 5)
            assert "protective stop on the robot" in app.window.fault_text.text()
            app.wait(lambda: not record.record_button.isEnabled(), 5)  # with the next status snapshot
            app.window.tabs.setCurrentWidget(record)
            app.qtbot.wait(200)
            app.window.grab().save(str(tmp_path / "ur-fault.png"))
            time.sleep(UNLOCK_DELAY_S)
            app.window.acknowledge_button.click()
            app.wait(lambda: app.engine.status.state is EngineState.IDLE and not app.window.fault_banner.isVisible(), 10)
            assert emulator.status()["program_running"] and emulator.status()["safety_mode"] == "NORMAL"
        finally:
            close_app(app)


def test_kinteach_backend_ur_rtde_host_connects_and_opens_the_main_window(qtbot, tmp_path) -> None:
    """``kinteach --robot ur5 --backend ur-rtde --host 127.0.0.1``, through the real engine and driver."""
    from PySide6.QtCore import Qt

    from kinteach_gui.ui.app import AppController, LaunchOptions, default_link, start_heartbeat
    from kinteach_gui.ui.error_notifier import ErrorNotifier
    from kinteach_gui.ui.settings import open_settings

    with running_emulator("ur5") as emulator:
        engine = default_link()
        controller = AppController(open_settings(), engine, ErrorNotifier())
        qtbot.addWidget(controller.connect_screen)
        heartbeat = start_heartbeat(engine, controller)
        try:
            controller.show_first_screen(LaunchOptions(robot="ur5", backend="ur-rtde", host="127.0.0.1",
                                                       workspace=tmp_path))
            screen = controller.connect_screen
            assert "stops the program running on the robot" in screen.notice_label.text()
            qtbot.waitUntil(lambda: controller.main_window is not None and controller.main_window.isVisible(),
                            timeout=20000)
            window = controller.main_window
            assert window.windowTitle() == "KinTeach — UR5 (CB3) · Universal Robots (RTDE) at 127.0.0.1"
            assert emulator.status()["program_running"]
            since = engine.event_count
            qtbot.keyClick(window, Qt.Key.Key_Escape)  # STOP reaches the robot's driver
            engine.wait_for_event(lambda e: e.kind is EventKind.AT_REST, 5, since=since)
            window.close()
            window.deleteLater()
        finally:
            heartbeat.stop()
            engine.shutdown()
        assert not emulator.status()["program_running"]  # disconnecting stopped KinTeach's script
