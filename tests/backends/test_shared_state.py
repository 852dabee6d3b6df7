"""The UR driver's shared memory for any number of joints: references, cycles and STOP cross intact."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.backends.ur.shared_state import CartesianReference, DriverMode, SharedState


@pytest.mark.parametrize("n", [6, 7])
def test_references_and_cycles_cross_for_any_number_of_joints(n: int) -> None:
    app = SharedState(create=True, n_joints=n)
    driver = SharedState(app.name)
    try:
        assert driver.n_joints == n  # the driver learns it from the block
        q, qd = np.arange(n) * 0.1, np.arange(n) * -0.01
        seq = app.write_reference(q, qd)
        got = driver.read_reference()
        assert got[0] == seq and np.array_equal(got[1], q) and np.array_equal(got[2], qd)
        app.request_stop()
        assert driver.read_stop() == (1, seq)  # STOP cancels every reference published before it
        for k in range(3):
            driver.write_cycle(0.008 * k, q + k, qd, q, np.zeros(6), np.arange(6.0), DriverMode.TRACKING, 7, 1, 1,
                               1.0, True)
        cycles, lost = app.read_cycles()
        assert lost == 0 and [c.index for c in cycles] == [0, 1, 2]
        assert np.array_equal(cycles[2].q, q + 2) and cycles[2].q.shape == (n,)
        assert np.array_equal(cycles[1].force, np.arange(6.0)) and cycles[1].mode is DriverMode.TRACKING
        assert driver.read_freedrive() == (0, False, 0)  # none asked yet
        app.request_freedrive(True)
        app.request_stop()
        assert app.request_freedrive(False) == 2
        assert driver.read_freedrive() == (2, False, 2)  # only the newest counts; it knows the STOPs before it
        driver.write_text("protective stop")
        assert app.read_text() == "protective stop"
    finally:
        driver.close()
        app.close()


def test_a_cartesian_reference_crosses_whole_and_a_stop_cancels_it_like_a_joint_one() -> None:
    app = SharedState(create=True, n_joints=6)
    driver = SharedState(app.name)
    try:
        rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        wanted = CartesianReference(np.array([0.4, -0.1, 0.2, 0.0, 1.0, 0.0, 0.0]), np.array([2e3, 2e3, 0, 200, 200, 200.0]),
                                    rotation, 0.9, 2, 7.5, 0.02)
        seq = app.write_cartesian(wanted)
        got_seq, got = driver.read_reference()
        assert got_seq == seq and isinstance(got, CartesianReference)
        for name in ("pose", "stiffness", "base_R_frame"):
            assert np.array_equal(getattr(got, name), getattr(wanted, name)), name
        assert (got.damping_ratio, got.force_axis, got.force, got.max_speed) == (0.9, 2, 7.5, 0.02)
        app.request_stop()
        assert driver.read_stop() == (1, seq)
        joint = app.write_reference(np.zeros(6), np.zeros(6))
        assert joint == seq + 1 and len(driver.read_reference()) == 3  # a joint reference replaces it
    finally:
        driver.close()
        app.close()
