"""Between motion files (storage) and movement-primitive objects (motion)."""

from __future__ import annotations

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion import formulation_class
from kinteach_gui.storage.motion_file import MotionFile


def primitive_from_motion(motion: MotionFile):
    """The learned primitive a motion file describes, configured to its own start, goal and duration."""
    cls = formulation_class(motion.formulation)
    try:
        return cls.from_params(motion.weights, motion.start, motion.goal, motion.duration, motion.parameters)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"motion {motion.name!r}: its {motion.formulation} parameters are incomplete ({exc})") from None


def motion_from_primitive(primitive, name: str, joint_names: tuple[str, ...], robot: str | None,
                          source_path: str = "", source_sha256: str = "", notes: str = "",
                          start_joints=None) -> MotionFile:
    params = primitive.get_params()
    return MotionFile(name=name, formulation=params["formulation"], joint_names=tuple(joint_names),
                      parameters=params["parameters"], weights=params["weights"], start=params["start"],
                      goal=params["goal"], duration=float(params["duration"]), robot=robot, source_path=source_path,
                      source_sha256=source_sha256, notes=notes,
                      start_joints=None if start_joints is None else np.array(start_joints, dtype=float))
