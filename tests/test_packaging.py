"""The packaged app: the PyInstaller bundle passes its self-test and installs for one user."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.test_gui_command import image_facts

pytestmark = [pytest.mark.packaging, pytest.mark.slow]

BUNDLE = REPO / "dist" / "kinteach"


@pytest.fixture(scope="module")
def bundle() -> Path:
    """Build dist/kinteach exactly as `make package` does (build/ caches between runs)."""
    result = subprocess.run(
        [str(Path(sys.executable).with_name("pyinstaller")), "--noconfirm", "--log-level", "WARN",
         "--distpath", "dist", "--workpath", "build", "packaging/kinteach.spec"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert (BUNDLE / "kinteach").is_file()
    return BUNDLE


def _offscreen(tmp_path: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update(QT_QPA_PLATFORM="offscreen", KINTEACH_SETTINGS=str(tmp_path / "settings.ini"), **extra)
    return env


def test_the_bundle_passes_its_self_test(bundle: Path, tmp_path: Path) -> None:
    shot = tmp_path / "bundle.png"
    result = subprocess.run(
        [str(bundle / "kinteach"), "--smoke", "--screenshot", str(shot)],
        cwd=tmp_path,  # nothing from the source tree may leak in
        env=_offscreen(tmp_path),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "MISSING" not in result.stdout
    width, height, colours = image_facts(shot)
    assert (width, height) == (760, 600) and colours > 20


def test_install_and_uninstall_for_the_current_user(bundle: Path, tmp_path: Path) -> None:
    home = tmp_path / "home"
    (home / "Desktop").mkdir(parents=True)
    env = _offscreen(tmp_path, HOME=str(home), XDG_DATA_HOME="", XDG_CONFIG_HOME=str(home / ".config"))
    install = subprocess.run(["bash", "packaging/install.sh", str(bundle)], cwd=REPO, env=env,
                             capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr

    data = home / ".local" / "share"
    menu_entry = data / "applications" / "kinteach.desktop"
    launcher = home / "Desktop" / "kinteach.desktop"
    assert (data / "icons" / "hicolor" / "256x256" / "apps" / "kinteach.png").is_file()
    assert os.access(launcher, os.X_OK)
    assert f'Exec="{data}/kinteach/app/kinteach"' in menu_entry.read_text()
    if shutil.which("desktop-file-validate"):
        check = subprocess.run(["desktop-file-validate", str(menu_entry)], capture_output=True, text=True)
        assert check.returncode == 0, check.stdout + check.stderr

    command = home / ".local" / "bin" / "kinteach"
    shot = tmp_path / "installed.png"
    started = subprocess.run([str(command), "--smoke=0.2", "--screenshot", str(shot)], env=env,
                             capture_output=True, text=True, timeout=120)
    assert started.returncode == 0, started.stderr
    assert shot.stat().st_size > 0

    uninstall = subprocess.run(["bash", "packaging/uninstall.sh"], cwd=REPO, env=env,
                               capture_output=True, text=True, timeout=60)
    assert uninstall.returncode == 0, uninstall.stderr
    assert not command.exists() and not menu_entry.exists() and not launcher.exists()
    assert not (data / "kinteach").exists()


def test_install_refuses_a_missing_bundle(tmp_path: Path) -> None:
    result = subprocess.run(["bash", "packaging/install.sh", str(tmp_path / "nothing")], cwd=REPO,
                            env=_offscreen(tmp_path, HOME=str(tmp_path)), capture_output=True, text=True)
    assert result.returncode == 2
    assert "run 'make package' first" in result.stderr


def test_the_wheel_carries_the_resources(tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp_path), str(REPO)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    (wheel,) = tmp_path.glob("kinteach-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"kinteach_gui/resources/icons/kinteach.svg", "kinteach_gui/resources/icons/kinteach-256.png"} <= names
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "kinteach = kinteach_gui.__main__:main" in entry_points
    assert "kinteach-cli = kinteach_gui.cli:main" in entry_points
