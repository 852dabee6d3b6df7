"""The UR controller's base frame, against the base of KinTeach's UR models.

The models' base is ur_description's ``base_link`` (REP 103). The controller's own base, in which
servoL, force mode, ``actual_TCP_pose`` and ``actual_TCP_force`` are expressed, is that frame turned
half a turn about z (ur_description's ``base``): at zero joint angles a UR5's flange is at
x = +0.817 m in the model and at x = −0.817 m on the pendant. Joint angles are the same in both.
"""

from __future__ import annotations

import numpy as np

#: base_link_T_base: the controller's base in the model's.
MODEL_T_CONTROLLER_BASE = np.array([[-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                                    [0.0, 0.0, 0.0, 1.0]])


def world_T_controller_base(world_T_base: np.ndarray) -> np.ndarray:
    """The controller's base frame (4, 4) in the world, from the scene's ``world_T_base`` (the model's base)."""
    return world_T_base @ MODEL_T_CONTROLLER_BASE
