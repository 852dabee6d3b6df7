"""Test harness: offscreen Qt, scratch user folders, and no thread may outlive its test."""

from __future__ import annotations

import gc
import os
import tempfile
from pathlib import Path

# Before anything imports Qt or platformdirs: never touch the real user's folders or screen.
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
_SCRATCH_HOME = Path(tempfile.mkdtemp(prefix="kinteach-tests-"))
for _name in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_STATE_HOME"):
    os.environ[_name] = str(_SCRATCH_HOME / _name.lower())

import pytest  # noqa: E402

from kinteach_gui.ui.app import share_opengl_contexts  # noqa: E402
from tests.threadguard import ThreadGuard  # noqa: E402

share_opengl_contexts()  # as the app does, before pytest-qt creates the QApplication

REPO = Path(__file__).resolve().parents[1]
SHARED_FIXTURES = REPO.parent / "shared" / "fixtures"


def shared_fixture(relative: str) -> Path:
    """A file under ``../shared/fixtures``; missing fails under CI (``CI`` set) and skips elsewhere."""
    path = SHARED_FIXTURES / relative
    if not path.exists():
        message = f"test fixture {path} is missing (see ../shared/fixtures/README.md)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path


@pytest.fixture(autouse=True)
def _scratch_settings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Each test gets its own QSettings file."""
    path = tmp_path / "settings.ini"
    monkeypatch.setenv("KINTEACH_SETTINGS", str(path))
    return path


@pytest.fixture(autouse=True)
def _no_leftover_threads(request: pytest.FixtureRequest):
    """Fail any test that leaves a Python thread or a QThread running."""
    guard = ThreadGuard()
    yield guard
    leftovers = guard.leftovers(grace_s=2.0)
    if leftovers:
        pytest.fail(f"{request.node.nodeid} left threads running: {', '.join(leftovers)}", pytrace=False)


@pytest.fixture(autouse=True)
def _collect_garbage_in_the_gui_thread(request: pytest.FixtureRequest):
    """In Qt tests, Python's cyclic GC runs only here, in the GUI thread, as the app's GarbageCollector makes it.

    Left automatic, a worker thread (the engine's recorder, say) may collect a Qt wrapper and destroy a QObject
    off the GUI thread: that deadlocked the suite once (the recorder inside ~QObject waiting for the GIL).
    """
    if "qtbot" not in request.fixturenames and "qapp" not in request.fixturenames:
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.collect()
        gc.enable()


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("xvfb") and (
        os.environ.get("QT_QPA_PLATFORM") != "xcb" or not os.environ.get("DISPLAY")
    ):
        pytest.fail(
            "this test needs a real X server: run it as `QT_QPA_PLATFORM=xcb xvfb-run -a pytest -m xvfb` "
            "(make test does)",
            pytrace=False,
        )


@pytest.fixture
def accounts(tmp_path, monkeypatch):
    """This machine's accounts: an administrator, a programmer and an operator (tests/accounts.py)."""
    from tests.accounts import three_accounts

    monkeypatch.setenv("KINTEACH_ACCOUNTS", str(tmp_path / "accounts.yaml"))
    return three_accounts(tmp_path / "accounts.yaml")
