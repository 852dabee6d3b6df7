"""Roles in the engine and on the command line: an operator cannot record, learn or change the cell's settings;
a programmer can record and learn; signed out, only the simulation runs; the same rules in the GUI and the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

from kinteach_gui import cli
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import RobotConnectionError
from kinteach_gui.core.roles import AccessDenied, Role
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.robot.scene import default_scene
from kinteach_gui.robot.validation import ValidationOptions
from tests.accounts import PASSWORDS
from tests.engine.test_engine import away_and_back, certify




def _engine(tmp_path: Path, identity=None) -> Engine:
    made = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    made.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path / "ws", identity=identity))
    return made


def test_an_operator_runs_motions_but_cannot_record_or_change_the_cells_settings(accounts, tmp_path: Path) -> None:
    engine = _engine(tmp_path, accounts.verify("op", PASSWORDS["op"]))
    try:
        assert engine.identity.name == "op"
        with pytest.raises(AccessDenied, match=r"only a programmer or a safety administrator may record"):
            engine.start_recording(object())
        with pytest.raises(AccessDenied, match=r"may record"):
            engine.run_demo("pick_place", 1.0, 0, sink=object())
        with pytest.raises(AccessDenied, match=r"only a safety administrator may change the cell's safety settings"):
            engine.apply_cell(default_scene(), ValidationOptions(clearance_m=0.01))
        assert engine.gate_options == ValidationOptions()
        assert engine.wait_for_run(engine.execute(certify(engine, away_and_back(engine, [0.1, 0, 0, 0, 0, 0]))),
                                   30).completed
    finally:
        engine.shutdown()


def test_signed_out_the_simulation_runs_as_a_guest_and_a_real_robot_does_not(accounts, tmp_path: Path) -> None:
    engine = _engine(tmp_path)
    try:
        assert engine.identity.kind == "guest" and engine.identity.role is Role.OPERATOR
        with pytest.raises(AccessDenied, match="signed out"):
            engine.start_recording(object())
    finally:
        engine.shutdown()
    real = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    try:
        with pytest.raises(RobotConnectionError, match="this machine has accounts: sign in to drive a real robot"):
            real.connect(ConnectionSettings("ur5", "ur-rtde", "127.0.0.1", workspace=tmp_path / "ws"))
    finally:
        real.shutdown()


def test_a_damaged_accounts_file_fails_the_connection_instead_of_opening_everything(tmp_path: Path,
                                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "accounts.yaml").write_text("schema_version: 1\naccounts: {op: {role: emperor, salt: a, hash: b}}\n")
    monkeypatch.setenv("KINTEACH_ACCOUNTS", str(tmp_path / "accounts.yaml"))
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    try:
        with pytest.raises(RobotConnectionError, match="account 'op' needs a role"):
            engine.connect(ConnectionSettings("ur5", "sim", workspace=tmp_path / "ws"))
    finally:
        engine.shutdown()


def _cli(monkeypatch, user: str | None, *args: str) -> int:
    if user is not None:
        monkeypatch.setenv("KINTEACH_PASSWORD", PASSWORDS[user])
        args = (*args, "--user", user)
    return cli.main(list(args))


def test_on_the_command_line_an_operator_cannot_record_learn_or_import(accounts, tmp_path: Path, monkeypatch,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    recording = tmp_path / "rec"
    for user in ("op", None):
        assert _cli(monkeypatch, user, "record", "--robot", "ur5", "--demo", "pick_place", "--out", str(recording),
                    "--seconds", "1") == 2
        assert "may record demonstrations" in capsys.readouterr().err and not recording.exists()
    assert _cli(monkeypatch, "prog", "record", "--robot", "ur5", "--demo", "pick_place", "--out", str(recording),
                "--seconds", "1") == 0
    motion = tmp_path / "m.yaml"
    assert _cli(monkeypatch, "op", "learn", str(recording), "--out", str(motion)) == 2
    assert "may learn motions" in capsys.readouterr().err and not motion.exists()
    assert _cli(monkeypatch, "op", "import", str(recording), "--workspace", str(tmp_path / "ws")) == 2
    assert "may learn motions" in capsys.readouterr().err
    assert _cli(monkeypatch, "prog", "learn", str(recording), "--out", str(motion)) == 0
    monkeypatch.setenv("KINTEACH_PASSWORD", "not-the-password")
    assert cli.main(["learn", str(recording), "--out", str(tmp_path / "m2.yaml"), "--user", "prog"]) == 2
    assert "unknown account or wrong password" in capsys.readouterr().err


def test_accounts_are_managed_by_a_safety_administrator(accounts, monkeypatch, capsys) -> None:
    def new_password(user: str, *args: str) -> int:  # each command takes (and clears) both variables
        monkeypatch.setenv("KINTEACH_NEW_PASSWORD", "another-secret")
        return _cli(monkeypatch, user, "accounts", *args)

    assert new_password("prog", "add", "op2", "--role", "operator") == 2
    assert "only a safety administrator may manage accounts" in capsys.readouterr().err
    assert new_password("prog", "passwd", "prog") == 0  # one's own password
    assert accounts.verify("prog", "another-secret").role is Role.PROGRAMMER
    assert new_password("admin", "add", "op2", "--role", "operator") == 0
    assert _cli(monkeypatch, "admin", "accounts", "role", "op2", "--role", "programmer") == 0
    assert accounts.names()["op2"] is Role.PROGRAMMER
    assert cli.main(["accounts", "list", "--json"]) == 0
    assert '"op2": "programmer"' in capsys.readouterr().out
    import os

    assert "KINTEACH_PASSWORD" not in os.environ  # read once, not left for child processes


def _programmers_version(tmp_path: Path, monkeypatch) -> Path:
    """A motion version recorded and learned by the programmer, in the workspace tmp_path/ws (not approved)."""
    from kinteach_gui.storage.motion_file import load_motion
    from kinteach_gui.storage.workspace import Workspace

    recording, learned = tmp_path / "rec", tmp_path / "m.yaml"
    assert _cli(monkeypatch, "prog", "record", "--robot", "ur5", "--demo", "pick_place", "--out", str(recording),
                "--seconds", "1") == 0
    assert _cli(monkeypatch, "prog", "learn", str(recording), "--out", str(learned)) == 0
    return Workspace(tmp_path / "ws").save_motion_version(load_motion(learned))


def test_an_operator_plans_approved_versions_only(accounts, tmp_path: Path, monkeypatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from kinteach_gui.storage.approvals import approve

    version = _programmers_version(tmp_path, monkeypatch)
    assert _cli(monkeypatch, "op", "plan", str(version), "--out", str(tmp_path / "p1.csv")) == 2
    assert "is not approved for operators" in capsys.readouterr().err and not (tmp_path / "p1.csv").exists()
    assert _cli(monkeypatch, "prog", "plan", str(version), "--out", str(tmp_path / "p2.csv")) == 0
    approve(version, "prog")
    assert _cli(monkeypatch, "op", "plan", str(version), "--out", str(tmp_path / "p3.csv")) == 0


def test_an_operator_executes_plans_of_approved_versions_only(accounts, tmp_path: Path, monkeypatch,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    from kinteach_gui.storage.approvals import approve

    version = _programmers_version(tmp_path, monkeypatch)
    plan = tmp_path / "p.csv"
    assert _cli(monkeypatch, "prog", "plan", str(version), "--out", str(plan), "--tau", "6") == 0
    run = ("execute", str(plan), "--robot", "ur5", "--workspace", str(tmp_path / "ws"), "--json")
    assert _cli(monkeypatch, "op", *run) == 2
    assert "an operator runs plans of approved motion versions only" in capsys.readouterr().err
    approve(version, "prog")
    assert _cli(monkeypatch, "op", *run) == 0
    capsys.readouterr()
    plan.write_text(plan.read_text().replace("\n0.0", "\n0.00", 1))  # a plan changed after it was planned
    assert _cli(monkeypatch, "op", *run) == 2
    assert "changed after it was planned" in capsys.readouterr().err


def test_the_last_account_is_not_removed_behind_anyones_back(accounts, monkeypatch, capsys) -> None:
    for name in ("op", "prog"):
        assert _cli(monkeypatch, "admin", "accounts", "remove", name) == 0
    assert _cli(monkeypatch, "admin", "accounts", "remove", "admin") == 2
    assert "'admin' is the last account: without it the machine is open" in capsys.readouterr().err
    assert not accounts.is_open()
