"""Roles on screen: the connect screen signs in; what an identity may not do is locked and says who may."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtWidgets import QLabel

from kinteach_gui.core.roles import Role
from kinteach_gui.ui.connect_screen import ConnectScreen
from tests.accounts import PASSWORDS
from tests.ui.workflow import close_app, open_app

pytestmark = pytest.mark.slow



def _banner(tab) -> str:
    label = tab.findChild(QLabel, "accessBanner")
    return "" if label is None else label.text()


def test_an_operator_finds_recording_learning_the_library_and_the_settings_locked(qtbot, tmp_path: Path,
                                                                                  accounts) -> None:
    app = open_app(qtbot, tmp_path / "ws", identity=accounts.verify("op", PASSWORDS["op"]))
    try:
        assert app.window.identity_label.text() == "Signed in: op (operator)"
        assert not app.record.record_button.isEnabled() and not app.record.demo_button.isEnabled()
        assert "Locked here — only a programmer or a safety administrator may record demonstrations" in _banner(app.record)
        assert not app.learn.learn_button.isEnabled() and not app.learn.save_button.isEnabled()
        assert "may learn motions" in _banner(app.learn)
        assert not app.cell.apply_button.isEnabled() and not app.cell.clearance.isEnabled()
        assert "Locked here — only a safety administrator may change the cell's safety settings" in _banner(app.cell)
        # A tab enabling its buttons again (a selection, a state change) does not unlock them.
        app.library.rename_button.setEnabled(True)
        app.record.import_button.setEnabled(True)
        assert not app.library.rename_button.isEnabled() and not app.record.import_button.isEnabled()
        assert app.library.rename_button.toolTip().startswith("Locked: ")
        # What a shortcut or a direct call reaches past the locked buttons is refused too, and leaves nothing behind.
        root = app.controller.session.workspace.root
        app.record.freedrive_button.setChecked(True)
        app.record.toggle_recording()  # F9
        assert "Not recorded: only a programmer or a safety administrator may record" in app.record.record_state.text()
        app.record.freedrive_button.setChecked(False)
        app.cell.clearance.setValue(9.0)
        app.cell.apply()
        assert "Not applied: only a safety administrator may change" in app.cell.result_label.text()
        assert not (root / "safety.yaml").exists() and not any((root / "recordings").iterdir())
        app.library.undo_delete()
        assert "Not done: only a programmer" in app.library.message.text()
        # Running motions is what an operator does: Execute and Move are not locked.
        assert _banner(app.execute) == "" and _banner(app.move) == ""
        assert app.record.freedrive_button.isEnabled()
    finally:
        close_app(app)


def test_a_programmer_records_and_learns_and_the_settings_stay_locked(qtbot, tmp_path: Path, accounts,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    app = open_app(qtbot, tmp_path / "ws", identity=accounts.verify("prog", PASSWORDS["prog"]))
    try:
        assert app.window.identity_label.text() == "Signed in: prog (programmer)"
        assert _banner(app.record) == "" and _banner(app.learn) == "" and _banner(app.library) == ""
        assert [lock.locked for lock in app.controller.access_locks] == [False, False, False, True]
        with monkeypatch.context() as unsigned:  # the scripted recording is made once, by the CLI, signed out
            unsigned.setenv("KINTEACH_ACCOUNTS", str(tmp_path / "none.yaml"))
            app.import_demo("pick")
        app.learn_motion(app.record.selected_path(), "pick")  # learns and saves: nothing in the way
        assert not app.cell.limits_box.isEnabled() and "safety administrator" in _banner(app.cell)
    finally:
        close_app(app)


def test_signed_out_the_simulation_runs_as_a_guest_with_an_operators_rights(qtbot, tmp_path: Path, accounts) -> None:
    app = open_app(qtbot, tmp_path / "ws")
    try:
        assert app.window.identity_label.text() == "Signed out: guest (operator)"
        assert not app.record.record_button.isEnabled() and "signed out" in _banner(app.record)
    finally:
        close_app(app)


def test_without_accounts_nothing_is_locked_or_asked(qtbot, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("KINTEACH_ACCOUNTS", str(tmp_path / "none.yaml"))
    screen = ConnectScreen(lambda _: None)
    qtbot.addWidget(screen)
    screen.show()
    assert not screen.user_edit.isVisible() and not screen.password_edit.isVisible()
    app = open_app(qtbot, tmp_path / "ws")
    try:
        assert not app.window.identity_label.isVisible()
        assert all(_banner(tab) == "" for tab in (app.record, app.learn, app.library, app.cell))
    finally:
        close_app(app)


def test_the_connect_screen_signs_in_and_never_keeps_the_password(qtbot, tmp_path: Path, accounts) -> None:
    screen = ConnectScreen(lambda _: None)
    qtbot.addWidget(screen)
    screen.set_choices(workspace=tmp_path / "ws")
    screen.show()
    assert screen.user_edit.isVisible() and screen.password_edit.isVisible()
    screen.user_edit.setText("op")
    screen.password_edit.setText("wrong-password")
    screen.request_connect()
    assert screen.status_label.text() == "Not signed in: unknown account or wrong password"
    assert screen.password_edit.text() == ""
    screen.password_edit.setText(PASSWORDS["op"])
    with qtbot.waitSignal(screen.connectRequested, timeout=5000) as signal:
        screen.request_connect()
    settings = signal.args[0]
    assert settings.identity.name == "op" and settings.identity.role is Role.OPERATOR
    assert screen.password_edit.text() == ""


def test_an_operator_runs_the_versions_a_programmer_approved(qtbot, tmp_path: Path, accounts, monkeypatch) -> None:
    from kinteach_gui.storage.approvals import approval

    workspace = tmp_path / "ws"
    prog = open_app(qtbot, workspace, identity=accounts.verify("prog", PASSWORDS["prog"]))
    try:
        with monkeypatch.context() as unsigned:
            unsigned.setenv("KINTEACH_ACCOUNTS", str(tmp_path / "none.yaml"))
            recording = prog.import_demo("pick")
        first = prog.learn_motion(recording, "pick")
        second = prog.learn_motion(recording, "pick")
        prog.window.tabs.setCurrentWidget(prog.library)
        prog.wait(lambda: any(item.text(0) == "v002" for item in prog.library._items()))
        prog.library.select(first)
        prog.library.approve_selected()
        assert approval(first) is not None and approval(first).by == "prog"
        prog.wait(lambda: prog.execute.motion_combo.findData(str(first)) >= 0
                  and "approved" in prog.execute.motion_combo.itemText(prog.execute.motion_combo.findData(str(first))))
        assert prog.execute.motion_combo.findData(str(second)) >= 0  # a programmer runs any version
    finally:
        close_app(prog)
    op = open_app(qtbot, workspace, identity=accounts.verify("op", PASSWORDS["op"]))
    try:
        op.wait(lambda: op.execute.motion_combo.count() > 0)
        assert [op.execute.motion_combo.itemData(i) for i in range(op.execute.motion_combo.count())] == [str(first)]
        assert not op.library.approve_button.isEnabled()
    finally:
        close_app(op)
