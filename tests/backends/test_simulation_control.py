"""The simulation's control modes: joint tracking through a straight elbow, Cartesian impedance, a force axis.

Expected values come from physics, not from the code: a spring of stiffness K pushed by a
force F gives way by F / K, and a hand that is a spring in series with it gives the share
its stiffness says.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.backends.protocol import CartesianTarget, ControlMode, JointTarget, UnsupportedControlMode
from kinteach_gui.backends.simulation import SimulationBackend
from kinteach_gui.robot.scene import load_scene

PEN_SCENE = Path(__file__).resolve().parents[2] / "resources" / "scenes" / "pen.yaml"


def _settle(backend: SimulationBackend, target, cycles: int):
    state = backend.latest_state()
    for _ in range(cycles):
        backend.command(target)
        state = backend.sync()
    return state


def test_joint_tracking_stays_stable_through_a_straight_elbow() -> None:
    """Gains from the diagonal of M went unstable for |elbow| < 0.5 rad (the arm flailed to +2.8 rad)."""
    backend = SimulationBackend("ur3")
    backend.connect()
    q0 = backend.latest_state().q
    q1 = q0.copy()
    q1[2] = -1.25  # the elbow from +1.57 through 0 to the other side, as the thesis's approach does
    worst = 0.0
    n = 3000
    blend = lambda f: 10 * f**3 - 15 * f**4 + 6 * f**5  # noqa: E731
    for k in range(n + 250):
        f = min(k / n, 1.0)
        reference = q0 + (q1 - q0) * blend(f)
        velocity = (q1 - q0) * (blend(min((k + 1) / n, 1.0)) - blend(f)) / 0.002
        state = backend.sync()
        worst = max(worst, float(np.max(np.abs(reference - state.q))))
        backend.command(JointTarget(reference, velocity))
    assert worst < 0.01, f"tracking error reached {worst:.3f} rad"
    assert np.abs(state.q - q1).max() < 1e-3


def test_holding_with_a_straight_elbow_does_not_drift() -> None:
    q = SimulationBackend("ur3").model.home.copy()
    q[2] = 0.0
    backend = SimulationBackend("ur3", q0=q)
    backend.connect()
    state = _settle(backend, JointTarget.of(q), 1500)
    assert np.abs(state.q - q).max() < 1e-3 and np.abs(state.qd).max() < 1e-3


def test_cartesian_impedance_gives_way_by_force_over_stiffness() -> None:
    backend = SimulationBackend("ur5")
    backend.connect()
    home = backend.latest_state().tcp_pose
    stiffness = np.array([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])
    target = CartesianTarget(home, stiffness=stiffness)
    state = _settle(backend, target, 500)
    assert np.linalg.norm(state.tcp_pose[:3] - home[:3]) < 1e-3  # holds the pose with nothing pushing
    hand_k, pull = 400.0, 0.05
    backend.operator.hold(home[:3] + [pull, 0.0, 0.0], stiffness=hand_k, on_tool=True)
    state = _settle(backend, target, 2500)
    shift = state.tcp_pose[:3] - home[:3]
    expected = pull * hand_k / (hand_k + stiffness[0])  # two springs in series: 14.3 mm
    assert shift[0] == pytest.approx(expected, rel=0.1)
    assert np.abs(shift[1:]).max() < 0.3 * expected
    assert state.wrench[0] == pytest.approx(stiffness[0] * shift[0], rel=0.1)  # the sensor sees the hand
    assert np.abs(state.qd).max() < 0.01  # at rest: damped, not oscillating


def test_stiffness_is_set_per_axis_in_the_callers_frame() -> None:
    backend = SimulationBackend("ur5")
    backend.connect()
    home = backend.latest_state().tcp_pose
    angle = np.pi / 4  # a frame turned 45° about z: its x axis points along (1, 1, 0)/√2
    world_R_frame = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    target = CartesianTarget(home, stiffness=np.array([3000.0, 300.0, 3000.0, 100.0, 100.0, 100.0]),
                             world_R_frame=world_R_frame)
    _settle(backend, target, 300)
    backend.operator.hold(home[:3] + [0.05, 0.0, 0.0], stiffness=400.0, on_tool=True)
    state = _settle(backend, target, 3000)
    shift = world_R_frame.T @ (state.tcp_pose[:3] - home[:3])  # in the frame: stiff along x', soft along y'
    force = world_R_frame.T @ state.wrench[:3]
    assert shift[0] == pytest.approx(force[0] / 3000.0, rel=0.05)
    assert shift[1] == pytest.approx(force[1] / 300.0, rel=0.05)
    assert abs(shift[2]) < 1e-3


def test_a_force_axis_presses_with_the_commanded_force() -> None:
    scene = load_scene(PEN_SCENE)
    backend = SimulationBackend("ur5", scene)
    backend.connect()
    home = backend.latest_state().tcp_pose
    down = np.diag([1.0, -1.0, -1.0])  # the frame's z axis points down, into the table
    press = CartesianTarget(home, stiffness=np.array([2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0]),
                            world_R_frame=down, force_axis=2, force=10.0, max_speed=0.05)
    heights, speeds = [], []
    for _ in range(6000):
        backend.command(press)
        state = backend.sync()
        heights.append(state.tcp_pose[2])
        speeds.append(abs(state.qd).max())
    heights = np.array(heights)
    descent = -np.diff(heights) / 0.002
    assert descent.max() <= 0.05 * 1.2  # unopposed it moves at most at the commanded speed
    assert heights[-1] < heights[0] - 0.01  # it went down to the table
    tail = np.array([backend.samples_since(0.0)[-k].wrench[2] for k in range(1, 200)])
    assert np.mean(tail) == pytest.approx(10.0, rel=0.1)  # the table pushes back with the commanded force


def test_a_redundant_arm_holds_a_cartesian_pose_without_drifting() -> None:
    backend = SimulationBackend("panda")
    backend.connect()
    home = backend.latest_state()
    state = _settle(backend, CartesianTarget(home.tcp_pose), 2000)
    assert np.linalg.norm(state.tcp_pose[:3] - home.tcp_pose[:3]) < 1e-3
    assert np.abs(state.qd).max() < 0.01 and np.abs(state.q - home.q).max() < 0.05


def test_every_declared_mode_is_accepted_and_others_are_refused() -> None:
    backend = SimulationBackend("ur5")
    info = backend.connect()
    assert info.control_modes == frozenset(ControlMode)
    restricted = type(info)(**{**{f: getattr(info, f) for f in info.__slots__},
                               "control_modes": frozenset({ControlMode.JOINT_POSITION})})
    with pytest.raises(UnsupportedControlMode, match="does not accept cartesian_impedance references; it accepts joint_position"):
        restricted.accepts(CartesianTarget(backend.latest_state().tcp_pose))
