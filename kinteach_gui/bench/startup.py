"""Bench group ``startup``: how long the two commands take to answer.

* ``cli_version_ms``: ``kinteach-cli --version`` in a fresh interpreter, against ``python -c pass``.
* ``gui_first_screen_ms``: a fresh interpreter that starts the application the way ``kinteach``
  does, shows the connect screen and renders it once (offscreen), against a bare PySide6
  program that shows and renders one label.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from kinteach_gui.bench.results import BenchResult, median_ms

BARE_QT = (
    "from PySide6.QtWidgets import QApplication, QLabel\n"
    "app = QApplication([])\n"
    "w = QLabel('x'); w.show(); app.processEvents(); w.grab()\n"
)
FIRST_SCREEN = (
    "from kinteach_gui.ui.app import AppController, LaunchOptions, create_application\n"
    "from kinteach_gui.ui.error_notifier import ErrorNotifier\n"
    "from kinteach_gui.ui.settings import open_settings\n"
    "app = create_application()\n"
    "c = AppController(open_settings(), None, ErrorNotifier())\n"
    "c.show_first_screen(LaunchOptions()); app.processEvents(); c.connect_screen.grab()\n"
)


def _runner(args: list[str], env: dict[str, str]) -> Callable[[], None]:
    def run() -> None:
        subprocess.run(args, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    return run


def run(repeat: int, quick: bool = False) -> Iterator[BenchResult]:
    del quick  # already small
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    python = sys.executable
    baseline = median_ms(_runner([python, "-c", "pass"], env), repeat)
    value = median_ms(_runner([python, "-m", "kinteach_gui.cli", "--version"], env), repeat)
    yield BenchResult("cli_version_ms", value, "ms", "python_c_pass_ms", baseline, {"repeat": repeat, "statistic": "median"})

    with tempfile.TemporaryDirectory() as scratch:
        env["KINTEACH_SETTINGS"] = str(Path(scratch) / "settings.ini")
        baseline = median_ms(_runner([python, "-c", BARE_QT], env), repeat)
        value = median_ms(_runner([python, "-c", FIRST_SCREEN], env), repeat)
    yield BenchResult("gui_first_screen_ms", value, "ms", "bare_pyside6_widget_ms", baseline, {"repeat": repeat, "statistic": "median"})
