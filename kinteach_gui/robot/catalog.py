"""The robot models KinTeach knows, by id (docs/screens.md, docs/command-line.md), and what the URDFs do not say.

Kinematics, position limits and collision meshes come from ``resources/robots/<id>/<id>.urdf``.
This table adds the flange frame, a home pose and the limits the URDFs lack: acceleration
limits are KinTeach's conservative defaults for teaching (well under the controllers'
maxima), not vendor maxima.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kinteach_gui.core.errors import UnknownChoiceError

_HALF_PI = math.pi / 2


@dataclass(frozen=True, slots=True)
class RobotChoice:
    """A robot model: ``id`` for files and the command line, ``label`` for screens.

    Attributes
    ----------
    flange_frame : str
        URDF frame of the tool flange (ISO 9409), where the scene's tool is attached.
    home : tuple of float
        A safe, collision-free pose, arm up (n_joints,) [rad].
    acceleration_limits : tuple of float
        (n_joints,) [rad/s²].
    unlimited_joints : tuple of str
        Joints that turn without end on the real robot although the URDF limits them.
    """

    id: str
    label: str
    vendor: str
    flange_frame: str
    home: tuple[float, ...]
    acceleration_limits: tuple[float, ...]
    unlimited_joints: tuple[str, ...] = ()


_UR_HOME = (0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)
_UR_ACC = (8.0, 8.0, 8.0, 12.0, 12.0, 12.0)

ROBOTS: tuple[RobotChoice, ...] = (
    # The UR3's wrist 3 turns infinitely (UR3 CB3 data sheet); the thesis's demonstrations reach 9.1 rad.
    RobotChoice("ur3", "UR3 (CB3)", "Universal Robots", "tool0", _UR_HOME, _UR_ACC, ("wrist_3_joint",)),
    RobotChoice("ur5", "UR5 (CB3)", "Universal Robots", "tool0", _UR_HOME, _UR_ACC),
    RobotChoice("ur10", "UR10 (CB3)", "Universal Robots", "tool0", _UR_HOME, _UR_ACC),
    RobotChoice("ur5e", "UR5e (e-Series)", "Universal Robots", "tool0", _UR_HOME, _UR_ACC),
    RobotChoice(
        "panda",
        "Franka Emika Panda",
        "Franka Robotics",
        "panda_link8",
        (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, _HALF_PI, math.pi / 4),
        # Franka's published joint acceleration limits, halved for teaching.
        (7.5, 3.75, 5.0, 6.25, 7.5, 10.0, 10.0),
    ),
)

ROBOT_IDS: tuple[str, ...] = tuple(r.id for r in ROBOTS)


def robot_choice(robot_id: str) -> RobotChoice:
    """The robot with this id; raises `UnknownChoiceError` naming the valid ids."""
    for robot in ROBOTS:
        if robot.id == robot_id:
            return robot
    raise UnknownChoiceError("robot", robot_id, ROBOT_IDS)
