"""docs/architecture.md: the import-linter contracts hold, and they catch the violations they exist for."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(LINT_IMPORTS), str(root / "pyproject.toml"), "--no-cache"],
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": ""},
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_layer_contracts_hold() -> None:
    result = lint_imports(REPO)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


@pytest.fixture
def package_copy(tmp_path: Path) -> Path:
    shutil.copytree(REPO / "kinteach_gui", tmp_path / "kinteach_gui", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


@pytest.mark.parametrize(
    ("module", "line", "contract"),
    [
        ("motion/_probe.py", "import PySide6\n", "Only kinteach_gui.ui (and the GUI entry point) knows Qt"),
        ("robot/_probe.py", "import pyqtgraph\n", "Only kinteach_gui.ui (and the GUI entry point) knows Qt"),
        ("engine/_probe.py", "from PySide6 import QtCore\n", "Only kinteach_gui.ui (and the GUI entry point) knows Qt"),
        ("robot/_probe.py", "from kinteach_gui.engine import connection\n", "Layers (docs/architecture.md)"),
        ("core/_probe.py", "import kinteach_gui.ui.app\n", "Layers (docs/architecture.md)"),
        ("backends/_probe.py", "import kinteach_gui.motion\n", "Backends talk to robots"),
        ("motion/_probe.py", "import mujoco\n", "Motion is numpy only"),
    ],
)
def test_a_violation_breaks_its_contract(package_copy: Path, module: str, line: str, contract: str) -> None:
    (package_copy / "kinteach_gui" / module).write_text(line)
    result = lint_imports(package_copy)
    assert result.returncode != 0, result.stdout
    broken = [row for row in result.stdout.splitlines() if "BROKEN" in row]
    assert any(contract in row for row in broken), result.stdout
