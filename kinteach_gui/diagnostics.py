"""The software stack KinTeach runs on, as the packaged app's self-test and the About box show it.

Each runtime dependency is imported by name so that a bundle missing one (or carrying a
broken one) is caught by ``kinteach --smoke`` rather than by a user halfway through a task.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import platform
from dataclasses import dataclass

from kinteach_gui import __version__

#: (name users know, module to import, distribution holding it); the design card's order.
RUNTIME_MODULES: tuple[tuple[str, str, str], ...] = (
    ("PySide6", "PySide6.QtWidgets", "PySide6-Essentials"),
    ("pyqtgraph", "pyqtgraph", "pyqtgraph"),
    ("numpy", "numpy", "numpy"),
    ("pin (Pinocchio)", "pinocchio", "pin"),
    ("coal", "coal", "coal"),
    ("python-fcl", "fcl", "python-fcl"),
    ("mujoco", "mujoco", "mujoco"),
    ("rosbags", "rosbags.rosbag2", "rosbags"),
    ("PyYAML", "yaml", "PyYAML"),
    ("platformdirs", "platformdirs", "platformdirs"),
    ("PyOpenGL", "OpenGL", "PyOpenGL"),
    ("ur-rtde", "rtde_control", "ur-rtde"),
)


@dataclass(frozen=True, slots=True)
class ComponentStatus:
    """One dependency: its version when it imported, else the error."""

    name: str
    version: str | None
    error: str | None

    @property
    def ok(self) -> bool:
        return self.error is None


def _version_of(module_name: str, distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        # A frozen bundle may carry the module without its metadata.
        value = getattr(importlib.import_module(module_name.split(".")[0]), "__version__", None)
        return value if isinstance(value, str) else "unknown version"


def check_robot_models() -> ComponentStatus:
    """Load every shipped robot model and certify its home pose in the default scene; never raises."""
    try:
        from kinteach_gui.core.plan import JointPlan
        from kinteach_gui.robot.catalog import ROBOT_IDS
        from kinteach_gui.robot.model import load_robot
        from kinteach_gui.robot.scene import default_scene
        from kinteach_gui.robot.validation import validate_plan

        scene = default_scene()
        for robot_id in ROBOT_IDS:
            model = load_robot(robot_id)
            report = validate_plan(JointPlan([0.0, 1.0], [model.home, model.home], model.joint_names), model, scene)
            if not report.ok:
                return ComponentStatus("robot models", None, f"{robot_id} home pose fails its check: {report.first_violation.message}")
        return ComponentStatus("robot models", f"{', '.join(ROBOT_IDS)} load and pass their home check", None)
    except Exception as exc:  # a missing resource or a broken binary; report, do not crash the self-test
        return ComponentStatus("robot models", None, f"{type(exc).__name__}: {exc}")


def check_stack(models: bool = False) -> list[ComponentStatus]:
    """Import every runtime dependency (and with ``models``, load the robot models); never raises."""
    result = [ComponentStatus("KinTeach", __version__, None), ComponentStatus("Python", platform.python_version(), None)]
    for name, module_name, distribution in RUNTIME_MODULES:
        try:
            importlib.import_module(module_name)
            result.append(ComponentStatus(name, _version_of(module_name, distribution), None))
        except Exception as exc:  # a broken binary raises ImportError, OSError or worse; report all
            result.append(ComponentStatus(name, None, f"{type(exc).__name__}: {exc}"))
    if models:
        result.append(check_robot_models())
    return result


def format_stack(components: list[ComponentStatus]) -> str:
    """One line per component: ``name  version`` or ``name  MISSING (error)``."""
    width = max(len(c.name) for c in components)
    lines = []
    for c in components:
        status = c.version if c.ok else f"MISSING ({c.error})"
        lines.append(f"{c.name:<{width}}  {status}")
    return "\n".join(lines)
