"""On a real X server (Xvfb): the app starts through `make run` and draws its first screen."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.test_gui_command import image_facts

pytestmark = pytest.mark.xvfb


def test_make_run_starts_the_app_on_the_display(tmp_path: Path) -> None:
    shot = tmp_path / "run.png"
    env = dict(os.environ, QT_QPA_PLATFORM="xcb")
    result = subprocess.run(
        ["make", "--no-print-directory", "run", f"ARGS=--smoke=0.5 --screenshot {shot}"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "kinteach --backend sim --smoke=0.5" in result.stdout
    width, height, colours = image_facts(shot)
    assert (width, height) == (760, 600)
    assert colours > 20
