"""The contract every `RobotBackend` keeps; run against each implementation.

The UR backend runs against the loopback controller in its own process, driven by the real,
unmodified ur-rtde library over real sockets.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from kinteach_gui.backends.protocol import Capability, ControlMode, JointTarget, Mode, RobotBackend, WrenchSource
from kinteach_gui.backends.simulation import SimulationBackend
from kinteach_gui.backends.ur.backend import URBackend
from kinteach_gui.core.errors import RobotConnectionError
from tests.backends.ur_rig import UNLOCK_DELAY_S, newest, running_emulator


class SimulationRig:
    def make(self) -> SimulationBackend:
        self.backend = SimulationBackend("ur5")
        return self.backend

    def protective_stop(self) -> None:
        self.backend.fault("protective stop")

    def before_acknowledge(self) -> None:
        pass


class URRig:
    def __init__(self, emulator) -> None:
        self.emulator = emulator

    def make(self) -> URBackend:
        return URBackend("ur5", "127.0.0.1")

    def protective_stop(self) -> None:
        self.emulator.inject("protective-stop")

    def before_acknowledge(self) -> None:
        time.sleep(UNLOCK_DELAY_S)  # a controller unlocks a protective stop only some time after it


@pytest.fixture(scope="module")
def ur_emulator():
    with running_emulator("ur5") as emulator:
        yield emulator


@pytest.fixture(params=["simulation", "ur-rtde"])
def rig(request):
    if request.param == "simulation":
        return SimulationRig()
    return URRig(request.getfixturevalue("ur_emulator"))


@pytest.fixture
def backend(rig) -> RobotBackend:
    made = rig.make()
    yield made
    made.disconnect()


def test_it_is_a_robot_backend(backend) -> None:
    backend.connect(5.0)
    assert isinstance(backend, RobotBackend)


def test_nothing_works_before_connect(backend) -> None:
    with pytest.raises(RobotConnectionError):
        backend.sync()


def test_connect_describes_the_robot(backend) -> None:
    info = backend.connect(5.0)
    assert info.dof == 6 and info.joint_names[0] == "shoulder_pan_joint"
    assert info.rate_hz > 0 and Capability.FREEDRIVE in info.capabilities
    assert ControlMode.JOINT_POSITION in info.control_modes and info.wrench_source in WrenchSource
    assert np.all(info.lower < info.upper)
    state = backend.latest_state()
    assert state.q.shape == (6,) and state.tcp_pose.shape == (7,) and state.wrench.shape == (6,)
    assert state.mode is Mode.HOLD


def test_sync_advances_one_cycle_and_buffers_it(backend) -> None:
    info = backend.connect(5.0)
    start = backend.latest_state().t
    states = [backend.sync() for _ in range(50)]
    steps = np.diff([s.t for s in states]) * info.rate_hz
    # One cycle per sync; a driver that must poll a real controller may miss a rare cycle, never repeat one.
    assert np.median(steps) == pytest.approx(1.0) and np.allclose(steps, np.round(steps)) and steps.min() >= 0.999
    assert np.mean(np.round(steps) == 1) >= 0.95
    assert backend.latest_state() is states[-1]
    since = backend.samples_since(states[9].t)
    assert [s.t for s in since] == [s.t for s in states[10:]]
    assert backend.samples_since(start)[0].t == states[0].t


def test_holding_keeps_still_and_tracking_follows(backend) -> None:
    backend.connect(5.0)
    q0 = backend.sync().q
    for _ in range(200):
        state = backend.sync()
    assert np.abs(state.q - q0).max() < 1e-3  # gravity compensated hold
    target = q0 + np.array([0.1, -0.1, 0.1, 0.1, 0.1, 0.1])
    for i in range(1, 501):
        f = min(1.0, i / 300)
        backend.command(JointTarget.of(q0 + (target - q0) * (10 * f**3 - 15 * f**4 + 6 * f**5)))
        state = newest(backend)  # a loaded machine's client: one reference per cycle it sees, as the engine does
    assert state.mode is Mode.TRACKING and np.abs(state.q - target).max() < 2e-3


def test_stop_holds_from_the_next_cycle(backend) -> None:
    backend.connect(5.0)
    q0 = backend.sync().q
    for i in range(100):
        backend.command(JointTarget.of(q0 + 0.002 * i))
        backend.sync()
    backend.stop()
    while backend.behind:  # the cycles measured before the stop was asked for
        backend.sync()
    state = [backend.sync() for _ in range(2)][-1]  # the driver of a real robot applies it within one cycle
    assert state.mode is Mode.HOLD
    for _ in range(250):
        state = backend.sync()
    assert np.abs(state.qd).max() < 1e-2


def _within(backend, cycles: int, mode: Mode):
    """The first state in ``mode`` within ``cycles`` cycles from now (cycles that came before are taken in first)."""
    while backend.behind:
        backend.sync()
    for _ in range(cycles):
        state = backend.sync()
        if state.mode is mode:
            return state
    return state


def test_freedrive_and_faults(backend, rig) -> None:
    backend.connect(5.0)
    # A real robot's driver switches modes through its controller: allow a few cycles (40 ms at 125 Hz).
    backend.set_freedrive(True)
    assert _within(backend, 5, Mode.FREEDRIVE).mode is Mode.FREEDRIVE
    backend.set_freedrive(False)
    assert _within(backend, 5, Mode.HOLD).mode is Mode.HOLD
    rig.protective_stop()
    q = backend.latest_state().q
    backend.command(JointTarget.of(q + 0.1))  # ignored in a fault
    state = _within(backend, 10, Mode.FAULT)
    assert state.mode is Mode.FAULT and len(state.faults) == 1 and "protective stop" in state.faults[0]
    for _ in range(10):
        state = backend.sync()
        assert state.mode is Mode.FAULT  # never clears by itself
    assert np.abs(state.q - q).max() < 2e-3  # and the command did not move the arm
    rig.before_acknowledge()
    backend.acknowledge_fault()
    assert _within(backend, 5, Mode.HOLD).mode is Mode.HOLD


def test_disconnect_twice_is_safe(backend) -> None:
    backend.connect(5.0)
    backend.disconnect()
    backend.disconnect()
    with pytest.raises(RobotConnectionError):
        backend.sync()


def test_a_client_that_fell_behind_takes_in_every_missed_cycle(backend) -> None:
    info = backend.connect(5.0)
    states = [backend.sync()]
    time.sleep(30 / info.rate_hz)  # the client is busy elsewhere for 30 cycles
    states.append(backend.sync())
    while backend.behind:
        states.append(backend.sync())
    steps = np.round(np.diff([s.t for s in states]) * info.rate_hz)
    assert np.all(steps >= 1) and np.mean(steps == 1) >= 0.95
    if isinstance(backend, URBackend):  # a controller's clock went on meanwhile; the simulation's waits for sync
        assert len(states) >= 11


def test_a_new_scene_keeps_the_arm_where_it_stands_and_its_tool_sets_the_tcp(backend) -> None:
    from kinteach_gui.robot.scene import default_scene, scene_from_dict

    backend.connect(5.0)
    for _ in range(5):
        before = backend.sync()
    source = default_scene().source
    longer = scene_from_dict({**source, "tool": {**source["tool"], "tcp": {"xyz": [0, 0, 0.25]}}})  # 0.10 m longer
    backend.set_scene(longer)
    for _ in range(5):
        after = backend.sync()
    assert after.t > before.t and np.max(np.abs(after.q - before.q)) < 2e-3
    assert np.linalg.norm(after.tcp_pose[:3] - before.tcp_pose[:3]) == pytest.approx(0.10, abs=2e-3)
