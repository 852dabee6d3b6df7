"""The contact force along the tool axis: what force teaching learns and hybrid execution controls.

A recording's wrench is what the environment exerts on the tool, in the world frame (the wrench
contract, docs/architecture.md). The tool presses along its own z axis (from the flange to the
tip), so the force it presses with is the opposite of the wrench's force along that axis:
``f = −F · z_tool``, positive when pressing, 0 in the air.
"""

from __future__ import annotations

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import MAX_PLAN_FORCE_N
from kinteach_gui.core.transforms import quaternion_to_matrix

#: A force component that holds its largest magnitude for this many samples or more, above `CLIPPED_ABOVE_N`,
#: was clipped by the sensor's range: the force beyond it is unknown.
CLIPPED_SAMPLES = 5
CLIPPED_ABOVE_N = 10.0


def tool_axes(tcp_pose: np.ndarray) -> np.ndarray:
    """The tool's z axis in the world at each pose: (N, 3) unit vectors from (N, 7) poses (quaternion w first)."""
    return quaternion_to_matrix(tcp_pose[:, 3:])[:, :, 2]


def pressing_force(tcp_pose: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """f = −F · z_tool [N] per sample: (N,) from poses (N, 7) and wrenches (N, 6) [N, N m] in the world frame."""
    return -np.einsum("ij,ij->i", wrench[:, :3], tool_axes(tcp_pose))


def demonstrated_force(times: np.ndarray, tcp_pose: np.ndarray | None, wrench: np.ndarray | None) -> np.ndarray:
    """The pressing force (N,) [N] of a recording, after checking that it can be learned.

    Raises `InputError` when the recording has no wrench (no force/torque sensor) or no TCP poses,
    when a value is not a finite number, when the sensor's range clipped the force, or when the
    force exceeds what a plan may ask for (`MAX_PLAN_FORCE_N`).
    """
    if wrench is None or not np.any(wrench):
        raise InputError("this recording has no contact force (/tcp_wrench is missing or all zero): record it on a "
                         "robot with a force/torque sensor between flange and tool, or learn it without the force channel")
    if tcp_pose is None:
        raise InputError("this recording has no /tcp_pose: the force along the tool axis needs the tool's orientation")
    bad = np.flatnonzero(~np.all(np.isfinite(wrench), axis=1) | ~np.all(np.isfinite(tcp_pose), axis=1))
    if len(bad):
        raise InputError(f"the recorded wrench or pose at {times[bad[0]]:.3f} s is not a finite number "
                         f"({len(bad)} sample(s)); the force cannot be learned from it")
    forces = wrench[:, :3]
    for axis, name in enumerate("xyz"):
        column = np.abs(forces[:, axis])
        top = float(column.max())
        if top > CLIPPED_ABOVE_N:
            run = _longest_run(column >= top * (1 - 1e-9))
            if run >= CLIPPED_SAMPLES:
                at = times[int(np.argmax(column >= top * (1 - 1e-9)))]
                raise InputError(f"the force sensor saturated: F{name} stays at {top:.1f} N for {run} samples from "
                                 f"{at:.3f} s (its range clipped it); record with less force, or a sensor with a larger range")
    force = pressing_force(tcp_pose, wrench)
    peak = float(np.max(np.abs(force)))
    if peak > MAX_PLAN_FORCE_N:
        raise InputError(f"the demonstration presses with up to {peak:.0f} N; a motion may press with at most "
                         f"{MAX_PLAN_FORCE_N:g} N")
    return force


def _longest_run(flags: np.ndarray) -> int:
    """The longest run of consecutive True values."""
    if not np.any(flags):
        return 0
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))
