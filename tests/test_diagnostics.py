"""The component self-test behind `kinteach --smoke` and the About box."""

from __future__ import annotations

import logging

import pytest

from kinteach_gui import diagnostics
from kinteach_gui.core import logs


def test_every_runtime_dependency_imports_here() -> None:
    components = diagnostics.check_stack()
    assert [c.name for c in components][2:] == [name for name, _m, _d in diagnostics.RUNTIME_MODULES]
    broken = [f"{c.name}: {c.error}" for c in components if not c.ok]
    assert broken == []
    assert dict((c.name, c.version) for c in components)["mujoco"] == "4.0.1"  # docs/architecture.md pin


def test_the_robot_models_check_loads_every_robot() -> None:
    status = diagnostics.check_robot_models()
    assert status.ok, status.error
    assert status.version == "ur3, ur5, ur10, ur5e, panda load and pass their home check"


def test_a_missing_component_is_reported_not_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(diagnostics, "RUNTIME_MODULES", (("gripper driver", "no_such_module_xyz", "no-such"),))
    components = diagnostics.check_stack()
    assert not components[-1].ok
    assert "No module named 'no_such_module_xyz'" in components[-1].error
    assert "gripper driver  MISSING (ModuleNotFoundError" in diagnostics.format_stack(components)


@pytest.fixture
def fresh_logging(monkeypatch: pytest.MonkeyPatch):
    logger = logging.getLogger("kinteach_gui")
    handlers = list(logger.handlers)
    monkeypatch.setattr(logs, "_configured", False)
    yield logger
    for handler in logger.handlers[len(handlers):]:
        handler.close()
    logger.handlers[:] = handlers


def test_logs_go_to_a_file(fresh_logging: logging.Logger, tmp_path) -> None:
    path = logs.configure_logging(tmp_path / "log")
    assert path == tmp_path / "log" / "kinteach.log"
    logging.getLogger("kinteach_gui.engine").error("tracking error 0.2 rad on joint 3")
    for handler in fresh_logging.handlers:
        handler.flush()
    assert "tracking error 0.2 rad on joint 3" in path.read_text()
    assert logs.configure_logging(tmp_path / "elsewhere") is None  # once per process


def test_an_unwritable_log_folder_leaves_stderr_logging(fresh_logging: logging.Logger, tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert logs.configure_logging(blocker / "log") is None
    assert any(isinstance(h, logging.StreamHandler) for h in fresh_logging.handlers)
