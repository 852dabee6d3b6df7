"""``kinteach``: arguments, the missing-display message, and ``--smoke`` with a screenshot."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PySide6.QtGui import QImage

from kinteach_gui import __main__ as gui_main
from kinteach_gui import __version__
from kinteach_gui.diagnostics import RUNTIME_MODULES

GUI = Path(sys.executable).with_name("kinteach")


def run_gui(*args: str, env: dict[str, str] | None = None, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(GUI), *args], capture_output=True, text=True, timeout=timeout, env=env)


def image_facts(path: Path) -> tuple[int, int, int]:
    """Width, height and number of distinct colours in a sample grid of the image."""
    image = QImage(str(path))
    assert not image.isNull(), f"{path} is not an image"
    colours = {image.pixel(x, y) for x in range(0, image.width(), 7) for y in range(0, image.height(), 7)}
    return image.width(), image.height(), len(colours)


def test_version() -> None:
    result = run_gui("--version")
    assert (result.returncode, result.stdout.strip()) == (0, f"kinteach {__version__}")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--robot", "ur7"], ["invalid choice: 'ur7'", "ur3", "ur5", "ur10", "ur5e", "panda"]),
        (["--backend", "ros"], ["invalid choice: 'ros'", "sim", "ur-rtde"]),
        (["--smoke=-1"], ["expected a non-negative number of seconds, got '-1'"]),
        (["--smoke=soon"], ["expected a number of seconds, got 'soon'"]),
        (["--smoke=nan"], ["expected a non-negative number of seconds"]),
        (["--screenshot", "x.png"], ["--screenshot is only used with --smoke"]),
    ],
)
def test_bad_arguments_are_usage_errors(
    capsys: pytest.CaptureFixture[str], args: list[str], expected: list[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        gui_main.main(args)
    assert exit_.value.code == 2
    error = capsys.readouterr().err.splitlines()[-1]
    assert all(part in error for part in expected), error


def test_without_a_display_it_explains_instead_of_crashing() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    result = run_gui(env=env)
    assert result.returncode == 2
    assert "no display found" in result.stderr
    assert "xvfb-run -a kinteach" in result.stderr
    assert "QT_QPA_PLATFORM=offscreen" in result.stderr


@pytest.mark.parametrize(
    ("environ", "platform", "expected"),
    [
        ({}, "linux", False),
        ({"DISPLAY": ":0"}, "linux", True),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", True),
        ({"QT_QPA_PLATFORM": "offscreen"}, "linux", True),
        ({}, "win32", True),
        ({}, "darwin", True),
    ],
)
def test_has_display(environ: dict[str, str], platform: str, expected: bool) -> None:
    assert gui_main.has_display(environ, platform) is expected


def test_smoke_shows_the_connect_screen_and_saves_it(tmp_path: Path) -> None:
    shot = tmp_path / "shots" / "x.png"
    result = run_gui("--smoke=0.3", "--screenshot", str(shot))
    assert result.returncode == 0, result.stderr
    for name, _module, _dist in RUNTIME_MODULES:
        assert name in result.stdout
    assert "MISSING" not in result.stdout
    assert "robot models     ur3, ur5, ur10, ur5e, panda load and pass their home check" in result.stdout
    width, height, colours = image_facts(shot)
    assert (width, height) == (760, 600)  # the connect screen's first-run size
    assert colours > 20  # text, icon and fields, not a blank window


def test_smoke_reports_an_unwritable_screenshot(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = run_gui("--smoke=0", "--screenshot", str(blocker / "x.png"))
    assert result.returncode == 1
    assert "kinteach --smoke:" in result.stderr


@pytest.mark.slow
def test_make_demo_writes_a_screenshot_of_every_screen(tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "kinteach_gui.ui.demo", "--out", str(tmp_path), "--seconds", "3",
                             "--sizes", "1600x1000,1280x720"], capture_output=True, text=True, timeout=400)
    assert result.returncode == 0, result.stderr
    window_screens = ["04-record-live", "05-record-finished", "06-learn-preview", "07-execute-check-passed",
                      "08-execute-running", "09-execute-completed", "10-execute-check-failed", "11-move-jogged", "12-motions-library",
                      "13-refine-path", "14-refine-pushing", "15-refine-saved", "16-settings"]
    expected = ["01-connect-simulation.png", "02-connect-ur-rtde-bad-address.png", "03-connected.png"]
    expected += [f"{name}-{size}.png" for name in window_screens for size in ("1280x720", "1600x1000")]
    shots = sorted(p.name for p in tmp_path.glob("*.png"))
    assert shots == sorted(expected)
    assert "goal inside the table refused" in result.stdout and "tracking error max" in result.stdout
    assert "refine: Saved sweep v002 (refined from v001)" in result.stdout
    index = json.loads((tmp_path / "index.json").read_text())
    assert sorted(entry["file"] for entry in index) == sorted(expected)
    for entry in index:
        width, height, colours = image_facts(tmp_path / entry["file"])
        assert (width, height) == (entry["width"], entry["height"]) and colours > 20, entry
        if "-1280x720" in entry["file"]:
            assert (width, height) == (1280, 720) and entry["screen"] in {n[3:] for n in window_screens}


def test_the_app_collects_python_garbage_only_in_the_gui_thread() -> None:
    """Automatic GC off, a GUI timer collecting: no QObject is ever destroyed by the engine's threads."""
    probe = ("import gc; from kinteach_gui.ui.app import create_application; app = create_application(); "
             "print(gc.isenabled(), app.kinteach_gc.timer.isActive(), app.kinteach_gc.timer.interval())")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60,
                            env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "True", "500"]
