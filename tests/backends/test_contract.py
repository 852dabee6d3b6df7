"""The contract every `RobotBackend` keeps; run against each implementation."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.backends.protocol import Mode, RobotBackend
from kinteach_gui.backends.simulation import SimulationBackend
from kinteach_gui.core.errors import RobotConnectionError

BACKENDS = {"simulation": lambda: SimulationBackend("ur5")}


@pytest.fixture(params=sorted(BACKENDS))
def backend(request) -> RobotBackend:
    made = BACKENDS[request.param]()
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
    assert info.rate_hz > 0 and {"freedrive"} <= info.capabilities
    assert np.all(info.lower < info.upper)
    state = backend.latest_state()
    assert state.q.shape == (6,) and state.tcp_pose.shape == (7,) and state.wrench.shape == (6,)
    assert state.mode is Mode.HOLD


def test_sync_advances_one_cycle_and_buffers_it(backend) -> None:
    info = backend.connect(5.0)
    start = backend.latest_state().t
    states = [backend.sync() for _ in range(50)]
    assert np.allclose(np.diff([s.t for s in states]), 1.0 / info.rate_hz)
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
        backend.command(q0 + (target - q0) * (10 * f**3 - 15 * f**4 + 6 * f**5))
        state = backend.sync()
    assert state.mode is Mode.TRACKING and np.abs(state.q - target).max() < 2e-3


def test_stop_holds_from_the_next_cycle(backend) -> None:
    backend.connect(5.0)
    q0 = backend.sync().q
    for i in range(100):
        backend.command(q0 + 0.002 * i)
        backend.sync()
    backend.stop()
    state = backend.sync()
    assert state.mode is Mode.HOLD
    for _ in range(250):
        state = backend.sync()
    assert np.abs(state.qd).max() < 1e-2


def test_freedrive_and_faults(backend) -> None:
    backend.connect(5.0)
    backend.set_freedrive(True)
    assert backend.sync().mode is Mode.FREEDRIVE
    backend.set_freedrive(False)
    assert backend.sync().mode is Mode.HOLD
    backend.fault("protective stop")
    backend.command(backend.latest_state().q + 0.1)  # ignored in a fault
    state = backend.sync()
    assert state.mode is Mode.FAULT and state.faults == ("protective stop",)
    for _ in range(10):
        assert backend.sync().mode is Mode.FAULT  # never clears by itself
    backend.acknowledge_fault()
    assert backend.sync().mode is Mode.HOLD


def test_disconnect_twice_is_safe(backend) -> None:
    backend.connect(5.0)
    backend.disconnect()
    backend.disconnect()
    with pytest.raises(RobotConnectionError):
        backend.sync()
