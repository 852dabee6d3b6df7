"""``kinteach-cli``: help, version, usage errors and the exit codes of docs/command-line.md."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from kinteach_gui import __version__, cli
from kinteach_gui.core.errors import InputError, RobotConnectionError, ValidationFailed

CLI = Path(sys.executable).with_name("kinteach-cli")


def test_version_and_help_from_the_installed_command() -> None:
    version = subprocess.run([str(CLI), "--version"], capture_output=True, text=True, timeout=60)
    assert version.returncode == 0
    assert version.stdout.strip() == f"kinteach-cli {__version__}"
    help_ = subprocess.run([str(CLI), "--help"], capture_output=True, text=True, timeout=60)
    assert help_.returncode == 0
    assert "Exit codes: 0 ok, 1 check/validation failed, 2 bad input or usage, 3" in help_.stdout


def test_version_does_not_load_the_robot_stack() -> None:
    code = "import sys, kinteach_gui.cli as c; c.build_parser(); print('pinocchio' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.stdout.strip() == "False"


def test_no_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "a command is required" in capsys.readouterr().err


def test_unknown_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["frobnicate"])
    assert exit_.value.code == 2
    assert "invalid choice: 'frobnicate'" in capsys.readouterr().err


def _failing(error: Exception):
    def subcommand(parser: argparse.ArgumentParser):
        parser.add_argument("--flag", action="store_true")

        def run(args: argparse.Namespace) -> int:
            raise error

        return run

    return subcommand


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (ValidationFailed("plan collides at t=1.2 s"), 1),
        (InputError("bag has no /joint_states topic; topics: /tf"), 2),
        (RobotConnectionError("192.168.1.10 did not answer on port 30004"), 3),
    ],
)
def test_errors_map_to_their_exit_codes(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], error: Exception, code: int
) -> None:
    monkeypatch.setitem(cli.SUBCOMMANDS, "probe", ("a probe command", lambda: _failing(error)))
    assert cli.main(["probe"]) == code
    assert capsys.readouterr().err == f"kinteach-cli probe: {error}\n"


def test_a_defect_is_not_swallowed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(cli.SUBCOMMANDS, "probe", ("a probe command", lambda: _failing(ZeroDivisionError("bug"))))
    with pytest.raises(ZeroDivisionError):
        cli.main(["probe"])
