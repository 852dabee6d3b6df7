"""Tests that need the fixed UR ports (29999, 30003, 30004) on 127.0.0.1: one at a time, clearly failing if busy."""

from __future__ import annotations

import contextlib
import fcntl
import socket
import tempfile
import time
from pathlib import Path

import pytest

from kinteach_gui.backends.ur.emulator_process import EmulatorProcess

UR_PORTS = (29999, 30003, 30004)
_LOCK = Path(tempfile.gettempdir()) / "kinteach-ur-ports.lock"
#: The emulator lets a protective stop be unlocked this soon (a real controller: 5 s).
UNLOCK_DELAY_S = 0.3


def busy_ports() -> list[int]:
    busy = []
    for port in UR_PORTS:
        with socket.socket() as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                busy.append(port)
    return busy


@contextlib.contextmanager
def ur_ports(wait_s: float = 1800.0):
    """Hold the machine-wide UR port lock; fail (not skip) if another program has the ports.

    Two test runs on one machine (two clones) take turns here; a loaded run's contract module holds the
    ports for minutes, so the wait is long and its expiry names the lock.
    """
    with open(_LOCK, "w") as lock:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    pytest.fail(f"another test run has held the UR ports for {wait_s:g} s (lock {_LOCK})")
                time.sleep(0.2)
        busy = busy_ports()
        if busy:
            pytest.fail(f"UR port(s) {busy} on 127.0.0.1 are in use by another program; these tests bind "
                        f"{UR_PORTS}: stop that program (a UR emulator or robot driver?) and run them again")
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@contextlib.contextmanager
def running_emulator(robot: str = "ur5", lockstep: bool = True, scene_path=None):
    """The loopback controller in lockstep with the driver: what the tests see does not depend on the load."""
    with ur_ports(), EmulatorProcess(robot, unlock_delay_s=UNLOCK_DELAY_S, lockstep=lockstep,
                                     scene_path=scene_path) as emulator:
        yield emulator


def newest(backend):
    """The newest measured state: the cycles that came while the caller was away are taken in first."""
    state = backend.sync()
    while backend.behind:
        state = backend.sync()
    return state


def wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.01)
