"""The connected app every workflow test starts from (real engine, real-time simulation, real window)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.ui.workflow import close_app, open_app


@pytest.fixture
def app(qtbot, tmp_path: Path):
    opened = open_app(qtbot, tmp_path / "workspace")
    yield opened
    close_app(opened)
