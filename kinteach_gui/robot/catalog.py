"""The robot models KinTeach knows, by id (SPEC §2.1, §9)."""

from __future__ import annotations

from dataclasses import dataclass

from kinteach_gui.core.errors import UnknownChoiceError


@dataclass(frozen=True, slots=True)
class RobotChoice:
    """A robot model as the user picks it: ``id`` for files and the command line, ``label`` for screens."""

    id: str
    label: str
    vendor: str


ROBOTS: tuple[RobotChoice, ...] = (
    RobotChoice("ur3", "UR3 (CB3)", "Universal Robots"),
    RobotChoice("ur5", "UR5 (CB3)", "Universal Robots"),
    RobotChoice("ur10", "UR10 (CB3)", "Universal Robots"),
    RobotChoice("ur5e", "UR5e (e-Series)", "Universal Robots"),
    RobotChoice("panda", "Franka Emika Panda", "Franka Robotics"),
)

ROBOT_IDS: tuple[str, ...] = tuple(r.id for r in ROBOTS)


def robot_choice(robot_id: str) -> RobotChoice:
    """The robot with this id; raises `UnknownChoiceError` naming the valid ids."""
    for robot in ROBOTS:
        if robot.id == robot_id:
            return robot
    raise UnknownChoiceError("robot", robot_id, ROBOT_IDS)
