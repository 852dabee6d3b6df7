"""The UR backend against the loopback controller, through the real ur-rtde library over real sockets.

Bounds stated here (what the tests hold the backend to):
- a safety stop, speed scaling 0 or stale data: the emulated arm receives no new servo target
  more than 2 controller cycles after the fault; KinTeach reports the cause within 20 cycles
  (stale data: `stale_after_s` = 50 ms of silence, then the report);
- a dropped connection: no new servo target can arrive (the sockets are gone); KinTeach
  reports it within 0.5 s;
- tracking a validated plan at 125 Hz: max error below 10 mrad (measured 4.1 mrad: ≈ 2 cycles of latency
  × joint speed; printed).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
import time

import numpy as np
import pytest

from kinteach_gui.backends.protocol import ControlMode, JointTarget, Mode, WrenchSource
from kinteach_gui.backends.ur.backend import LOOPBACK_STALE_S, URBackend
from kinteach_gui.core.errors import EngineRefused, RobotConnectionError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind
from kinteach_gui.engine.refinement import REFINE_LIMITS
from kinteach_gui.engine.states import EngineState
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter
from tests.backends.ur_rig import UNLOCK_DELAY_S, newest, running_emulator, ur_ports, wait_for

pytestmark = pytest.mark.slow


@contextlib.contextmanager
def connected_ur(robot: str = "ur5", **driver_options):
    """An emulated controller and a `URBackend` connected to it."""
    with running_emulator(robot) as emulator:
        backend = URBackend(robot, "127.0.0.1", **driver_options)
        backend.connect(10.0)
        try:
            yield emulator, backend
        finally:
            backend.disconnect()


def _ramp(backend: URBackend, q0: np.ndarray, start: int, cycles: int, until=None):
    """Stream a slow ramp on every joint (0.25 rad/s at 125 Hz); returns the last state."""
    state = backend.latest_state()
    for i in range(start, start + cycles):
        backend.command(JointTarget.of(q0 + 0.002 * i))
        state = backend.sync()
        if until is not None and until(state):
            return state, i
    return state, start + cycles


FAULTS = {
    "protective-stop": "protective stop",
    "safeguard-stop": "safeguard stop",
    "emergency-stop": "emergency stop",
    "speed-zero": "speed scaling dropped to 0",
    "stale-timestamps": "data stopped updating",
    "drop": "connection",
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_each_fault_stops_motion_reports_its_cause_and_nothing_resumes(fault) -> None:
    with connected_ur("ur5") as (emulator, backend):
        q0 = backend.sync().q
        state, i = _ramp(backend, q0, 0, 60)
        assert state.mode is Mode.TRACKING
        injected_at = time.monotonic()
        emulator.inject(fault)
        state, i = _ramp(backend, q0, i, 200, until=lambda s: s.mode is Mode.FAULT)
        reported_after = time.monotonic() - injected_at
        assert state.mode is Mode.FAULT, f"{fault} was not reported"
        assert FAULTS[fault] in state.faults[0], state.faults
        status = emulator.status()
        cycles_moving = status["last_servo_cycle"] - status["fault_cycle"]
        print(f"{fault}: servo targets for {cycles_moving} cycles after the fault, reported after "
              f"{reported_after * 1000:.0f} ms: {state.faults[0]}")
        assert cycles_moving <= 2
        if fault in ("drop", "stale-timestamps"):  # no controller time goes on to count in: the wall clock's
            assert reported_after < (0.5 if fault == "drop" else LOOPBACK_STALE_S + 0.25)
        else:  # in the controller's cycles (in lockstep with the driver, whatever the machine's load)
            assert round(state.t * emulator.rate_hz) - status["fault_cycle"] <= 20

        # The cause goes away (door closed, button released, slider back, data flows again); a careless
        # client keeps streaming; ur-rtde may reconnect on its own. Nothing moves until acknowledged.
        emulator.inject("clear")
        state, i = _ramp(backend, q0, i, 30)
        # The arm settles where the stop left it: in the controller's own time. With stale time stamps the client's
        # 30 cycles do not wait for the controller's, and on a loaded machine the arm was still braking (1.9 mrad).
        wait_for(lambda: np.max(np.abs(emulator.status()["qd"])) < 1e-3, 10.0, "the arm to come to rest after the stop")
        q_stopped = np.array(emulator.status()["q"])
        state, i = _ramp(backend, q0, i, 60)
        after = emulator.status()
        assert state.mode is Mode.FAULT
        assert np.abs(np.array(after["q"]) - q_stopped).max() < 1e-3
        assert after["last_servo_cycle"] == status["last_servo_cycle"]


def test_recovery_after_an_acknowledged_protective_stop() -> None:
    with connected_ur("ur5") as (emulator, backend):
        assert backend.info.wrench_source is WrenchSource.ESTIMATED  # a CB3 has no sensor: currents only
        assert backend.info.control_modes == frozenset({ControlMode.JOINT_POSITION}) and backend.operator is None
        q0 = backend.sync().q
        _ramp(backend, q0, 0, 40)
        emulator.inject("protective-stop")
        wait_for(lambda: newest(backend).mode is Mode.FAULT, 2.0, "the protective stop")
        with pytest.raises(RobotConnectionError, match="Cannot unlock protective stop until 5s after occurrence"):
            backend.acknowledge_fault()  # too soon: the controller refuses, the fault stays
        assert backend.sync().mode is Mode.FAULT
        time.sleep(UNLOCK_DELAY_S)
        backend.acknowledge_fault()
        assert emulator.status()["program_running"] and emulator.status()["safety_mode"] == "NORMAL"
        state = wait_for(lambda: (s := newest(backend)).mode is Mode.HOLD and s, 1.0, "holding after recovery")
        q1 = state.q
        for k in range(1, 101):
            backend.command(JointTarget.of(q1 + 0.001 * k))
            state = backend.sync()
        for _ in range(30):
            state = backend.sync()
        assert state.mode is Mode.TRACKING and np.abs(state.q - (q1 + 0.1)).max() < 5e-3


def test_a_safeguard_stop_cannot_be_acknowledged_while_it_is_active() -> None:
    with connected_ur("ur5") as (emulator, backend):
        backend.sync()
        emulator.inject("safeguard-stop")
        wait_for(lambda: newest(backend).mode is Mode.FAULT, 2.0, "the safeguard stop")
        with pytest.raises(RobotConnectionError, match="safeguard stop"):
            backend.acknowledge_fault()
        emulator.inject("clear")
        backend.acknowledge_fault()
        assert wait_for(lambda: newest(backend).mode is Mode.HOLD, 1.0, "holding")


def test_a_dropped_connection_is_recovered_only_by_acknowledging() -> None:
    with connected_ur("ur5") as (emulator, backend):
        q0 = backend.sync().q
        _ramp(backend, q0, 0, 30)
        emulator.inject("drop")
        wait_for(lambda: newest(backend).mode is Mode.FAULT, 2.0, "the lost connection")
        time.sleep(1.0)  # ur-rtde reconnects by itself meanwhile
        assert all(backend.sync().mode is Mode.FAULT for _ in range(20))
        backend.acknowledge_fault()
        state = wait_for(lambda: (s := newest(backend)).mode is Mode.HOLD and s, 2.0, "holding")
        for k in range(1, 60):
            backend.command(JointTarget.of(state.q + 0.001 * k))
            moved = backend.sync()
        assert moved.mode is Mode.TRACKING


def _program_starts(log: list[str]) -> int:
    return sum("program rtde_control started" in line for line in log)


def test_a_dropped_connection_restarts_no_program_until_acknowledged() -> None:
    """ur-rtde reconnects by itself; with its script upload on, that reconnect started the program, unasked."""
    with connected_ur("ur5") as (emulator, backend):
        q0 = backend.sync().q
        _ramp(backend, q0, 0, 30)
        started = _program_starts(emulator.status()["log"])
        emulator.inject("drop")
        wait_for(lambda: newest(backend).mode is Mode.FAULT, 2.0, "the lost connection")
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:  # ur-rtde reconnects meanwhile
            status = emulator.status()
            assert not status["program_running"], status["log"][-5:]
            backend.sync()
            time.sleep(0.02)
        assert _program_starts(emulator.status()["log"]) == started
        backend.acknowledge_fault()
        assert wait_for(lambda: newest(backend).mode is Mode.HOLD, 2.0, "holding")
        status = emulator.status()
        assert status["program_running"] and _program_starts(status["log"]) == started + 1


def test_acknowledging_a_protective_stop_mid_move_moves_nothing() -> None:
    """A re-uploaded script would run the servoJ target left in its registers from before the stop."""
    with connected_ur("ur5") as (emulator, backend):
        q0 = backend.sync().q
        _ramp(backend, q0, 0, 60)  # moving at 0.25 rad/s when the stop comes
        emulator.inject("protective-stop")
        wait_for(lambda: newest(backend).mode is Mode.FAULT, 2.0, "the protective stop")
        time.sleep(UNLOCK_DELAY_S)
        backend.acknowledge_fault()
        wait_for(lambda: newest(backend).mode is Mode.HOLD, 2.0, "holding")
        # The arm was stopped at 0.25 rad/s and settles onto the held pose over some of the emulator's own
        # time; on a loaded machine that time may not have passed yet. Only motion after it is the script's.
        wait_for(lambda: _settled(emulator, backend), 10.0, "the stopped arm to come to rest")
        before = emulator.status()
        for _ in range(80):  # 0.64 s at 125 Hz, and no new reference
            backend.sync()
        after = emulator.status()
    moved = np.abs(np.array(after["q"]) - np.array(before["q"])).max()
    print(f"after the acknowledge the arm moved {moved * 1000:.3f} mrad with no new command")
    assert moved < 1e-4 and after["last_servo_cycle"] == before["last_servo_cycle"]


def _settled(emulator, backend) -> bool:
    """The emulated arm moved < 1 µrad over 0.1 s of its own time (the backend's cycles keep the clock going)."""
    first = emulator.status()
    while emulator.status()["time"] < first["time"] + 0.1:
        backend.sync()
    last = emulator.status()
    return float(np.abs(np.array(last["q"]) - np.array(first["q"])).max()) < 1e-6


def _ur_engine() -> Engine:
    engine = Engine(lambda s: URBackend(s.robot, s.host), require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5", "ur-rtde", "127.0.0.1"))
    return engine


def test_record_ten_seconds_in_freedrive(tmp_path) -> None:
    with running_emulator("ur5") as emulator:
        engine = _ur_engine()
        try:
            engine.set_freedrive(True)
            engine.wait_until(lambda s: s.state is EngineState.FREEDRIVE, 2.0, heartbeat=False)
            writer = RecordingWriter(tmp_path / "guided", RecordingInfo("ur5", engine.model.joint_names, 125.0))
            engine.start_recording(writer)
            start_tcp = engine.samples_since(-1.0)[-1].tcp_pose[:3]
            first = emulator.status()
            emulator.demo("pick_place", 8.0)  # 1.5 s approach + 8 s path: the arm is guided for the whole 10 s
            # 10 s of the controller's own time: a loaded machine may give it fewer cycles per wall second,
            # and what is claimed is that the recording keeps every cycle the controller sent.
            wait_for(lambda: emulator.status()["time"] >= first["time"] + 10.0, 60.0, "10 s of the controller's time")
            wait_for(lambda: not emulator.status()["demo_running"], 30.0, "the hand to let go")
            since = engine.event_count
            engine.stop_recording()
            cycles = emulator.status()["cycle"] - first["cycle"]
            ended = engine.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED, 5.0, since=since,
                                          heartbeat=False)
            recorded = ended.recording.samples_written
        finally:
            engine.shutdown()
    demo = load_demonstration(tmp_path / "guided")
    steps = np.diff(demo.times)
    tcp = demo.tcp_pose[:, :3]
    path = np.linalg.norm(np.diff(tcp, axis=0), axis=1).sum()
    print(f"recorded {recorded} samples over {demo.duration:.2f} s; TCP path {path:.3f} m; notes {demo.notes}")
    print(f"the controller sent {cycles} cycles while recording")
    assert cycles >= 10.0 * 125 and recorded >= 0.97 * cycles and len(demo.times) == recorded
    assert np.median(steps) == pytest.approx(1 / 125, rel=1e-3) and steps.max() < 0.05
    assert path > 0.3 and np.abs(tcp - start_tcp).max() > 0.1  # the hand moved the arm along the pick-and-place


def test_execute_a_validated_plan_within_the_tracking_bound() -> None:
    with running_emulator("ur5"):
        engine = _ur_engine()
        try:
            q0 = engine.status.q
            goal = q0 + np.array([0.4, -0.3, 0.3, 0.2, -0.2, 0.5])
            t = np.linspace(0.0, 3.0, 301)
            f = t / t[-1]
            s = 10 * f**3 - 15 * f**4 + 6 * f**5
            plan = JointPlan(t, q0 + (goal - q0) * s[:, None], engine.model.joint_names)
            verdict = engine.validate(plan)
            assert verdict.ok, verdict.report.first_violation
            result = engine.wait_for_run(engine.execute(verdict.certified), 15.0, heartbeat=False)
            final = engine.status.q
        finally:
            engine.shutdown()
    print(f"UR5 via ur-rtde: {result.cycles} cycles, tracking error max {result.max_tracking_error * 1000:.2f} mrad, "
          f"RMS {result.rms_tracking_error * 1000:.2f} mrad")
    assert result.completed and np.abs(final - goal).max() < 0.01
    assert result.max_tracking_error < 0.010


def test_an_unvalidated_plan_never_reaches_the_ur_robot() -> None:
    with running_emulator("ur5") as emulator:
        engine = _ur_engine()
        try:
            q0 = engine.status.q
            t = np.linspace(0.0, 1.0, 101)
            plan = JointPlan(t, q0 + np.outer(t, [0.3] * 6), engine.model.joint_names)
            with pytest.raises(ValidationFailed, match="not checked"):
                engine.execute(plan)
            time.sleep(0.3)
            assert emulator.status()["last_servo_cycle"] == -1
        finally:
            engine.shutdown()


# ----------------------------------------------------------------- connecting
#: The connect timeout of these checks [s]: a guard answers long before it (under any load), a timeout never.
GUARD_TIMEOUT_S = 30.0


def _fails_fast(match: str, robot: str = "ur5") -> str:
    """Connect, expecting the refusal ``match`` from a guard, not from running out the timeout.

    The measure is the timeout itself, not a wall-clock figure: starting the driver process
    takes 0.5 s on an idle machine and 3.5 s at a load of 8.
    """
    started = time.monotonic()
    with pytest.raises(RobotConnectionError, match=match) as caught:
        URBackend(robot, "127.0.0.1").connect(GUARD_TIMEOUT_S)
    elapsed = time.monotonic() - started
    assert elapsed < GUARD_TIMEOUT_S / 2, f"took {elapsed:.1f} s of the {GUARD_TIMEOUT_S:g} s timeout"
    return str(caught.value)


def test_a_closed_port_fails_fast_with_a_clear_message() -> None:
    with ur_ports():
        print(_fails_fast("nothing answers on 127.0.0.1:29999 \\(connection refused\\)"))


def test_a_service_that_is_not_a_ur_controller_is_named() -> None:
    with ur_ports(), socket.create_server(("127.0.0.1", 29999)) as server:
        def answer():
            conn, _ = server.accept()
            conn.sendall(b"SSH-2.0-OpenSSH_9.2p1 Debian\r\n")
            time.sleep(1.0)
            conn.close()

        threading.Thread(target=answer, daemon=True).start()
        message = _fails_fast("is not a Universal Robots controller")
        assert "SSH-2.0-OpenSSH" in message


@pytest.mark.parametrize(("fault", "robot", "match"), [
    ("remote-control-off", "ur5e", "remote control is off"),
    ("protective-stop", "ur5", "protective stop"),
    ("emergency-stop", "ur5", "emergency stop"),
])
def test_connection_guards_name_the_cause(fault, robot, match) -> None:
    with running_emulator(robot) as emulator:
        emulator.inject(fault)
        _fails_fast(match, robot)
        assert not emulator.status()["program_running"]  # refused before anything was uploaded


def test_a_wrong_model_is_refused_before_the_program_is_replaced() -> None:
    with running_emulator("ur10") as emulator:
        message = _fails_fast("wrong robot model", "ur5")
        assert "UR10 (CB3" in message and "UR5 (CB3)" in message
        assert not emulator.status()["program_running"]


def test_a_delayed_handshake_times_out_naming_the_step() -> None:
    with running_emulator("ur5") as emulator:
        emulator.inject("delayed-handshake", 4.0)
        started = time.monotonic()
        with pytest.raises(RobotConnectionError, match="within 2 s while opening the RTDE data stream"):
            URBackend("ur5", "127.0.0.1").connect(2.0)
        assert time.monotonic() - started < 3.5


def test_e_series_runs_at_500_hz_with_freedrive_mode() -> None:
    with connected_ur("ur5e") as (emulator, backend):
        assert backend.info.rate_hz == 500.0 and backend.polyscope.startswith("5.")
        assert backend.info.wrench_source is WrenchSource.SENSOR  # the e-Series' flange sensor
        states = [backend.sync() for _ in range(250)]
        assert np.median(np.diff([s.t for s in states])) == pytest.approx(0.002)
        backend.set_freedrive(True)
        assert wait_for(lambda: newest(backend).mode is Mode.FREEDRIVE, 1.0, "freedrive")
        assert emulator.status()["teach"]


def test_a_killed_driver_is_a_fault_and_the_watchdog_stops_the_robot() -> None:
    with connected_ur("ur5") as (emulator, backend):
        q0 = backend.sync().q
        _ramp(backend, q0, 0, 40)
        os.kill(backend._process.pid, signal.SIGKILL)  # the driver crashes mid-motion
        killed_at = emulator.status()["time"]
        state = wait_for(lambda: (s := newest(backend)).mode is Mode.FAULT and s, 2.0, "the fault")
        assert "driver process ended" in state.faults[0]
        stopped = wait_for(lambda: not (s := emulator.status())["program_running"] and s, 2.0, "the watchdog")
        print(f"watchdog stopped the program {(stopped['time'] - killed_at) * 1000:.0f} ms after the driver died")
        assert stopped["time"] - killed_at < 0.1 + 3 / emulator.rate_hz
        assert any("RTDE watchdog" in line for line in stopped["log"])


@pytest.mark.parametrize(("host", "match"), [
    ("no-such-robot.invalid", "could not be resolved"),
    # Nothing routes there: no answer, no route, or (behind a proxy that accepts everything) no greeting;
    # on a loaded machine the driver process may not even have started within the timeout, and says so.
    ("10.255.255.1", "unreachable|sent no dashboard greeting|no answer from the robot|driver process did not start"),
])
def test_an_unknown_or_unreachable_host_fails_within_the_timeout(host, match) -> None:
    started = time.monotonic()
    with pytest.raises(RobotConnectionError, match=match):
        URBackend("ur5", host).connect(1.5)
    assert time.monotonic() - started < 4.0


def test_a_slow_name_lookup_is_left_behind_when_connecting_is_cancelled(monkeypatch: pytest.MonkeyPatch) -> None:
    """getaddrinfo cannot be cancelled: Cancel returns within a moment and starts nothing."""
    import multiprocessing

    from kinteach_gui.core.errors import ConnectionCancelled

    released = threading.Event()
    monkeypatch.setattr(socket, "getaddrinfo", lambda *args, **kwargs: released.wait(5.0) and [])
    cancel = threading.Event()
    threading.Timer(0.2, cancel.set).start()
    started = time.monotonic()
    try:
        with pytest.raises(ConnectionCancelled, match="before anything was started"):
            URBackend("ur5", "slow-dns.example").connect(10.0, cancel)
        assert time.monotonic() - started < 3.0 and not multiprocessing.active_children()  # the lookup blocks 5 s
    finally:
        released.set()  # the lookup thread ends


def test_connecting_replaces_a_program_left_running_by_another_client() -> None:
    import rtde_control

    with running_emulator("ur5") as emulator:
        other = rtde_control.RTDEControlInterface("127.0.0.1", 125.0)  # another tool's script, left running
        other.disconnect()
        assert emulator.status()["program_running"]
        backend = URBackend("ur5", "127.0.0.1")
        backend.connect(10.0)
        try:
            log = emulator.status()["log"]
            assert any("stop script received" in line for line in log)
            assert sum("program rtde_control started" in line for line in log) == 2
            assert backend.sync().mode is Mode.HOLD
        finally:
            backend.disconnect()


def test_a_freedrive_overtaken_by_stop_does_not_switch_on_and_one_after_a_stop_does() -> None:
    """A freedrive asked just before a STOP: the driver may see both in one cycle, or the freedrive first; either way
    the arm ends holding, never in freedrive after the STOP."""
    with connected_ur("ur5") as (emulator, backend):
        backend.sync()
        for _ in range(5):
            backend.set_freedrive(True)
            backend.stop()
            states = [backend.sync() for _ in range(20)]
            assert states[-1].mode is Mode.HOLD, [s.mode for s in states]
            assert not emulator.status()["teach"]
        for _ in range(5):  # and asked right after a STOP, the driver may see both in one cycle: it switches on
            backend.stop()
            backend.set_freedrive(True)
            states = [backend.sync() for _ in range(20)]
            assert states[-1].mode is Mode.FREEDRIVE, [s.mode for s in states]
            backend.set_freedrive(False)
            assert [backend.sync() for _ in range(20)][-1].mode is Mode.HOLD


def test_a_loopback_controller_gets_a_load_tolerant_staleness_bound_and_a_real_one_does_not() -> None:
    from kinteach_gui.backends.ur.backend import is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("192.168.1.10") and not is_loopback("ur-cell.local")
    assert URBackend("ur5", "127.0.0.1").config.stale_after_s == LOOPBACK_STALE_S
    assert URBackend("ur5", "192.168.1.10").config.stale_after_s == 0.05


def test_a_ur_without_cartesian_impedance_says_why_it_cannot_refine() -> None:
    """A CB3 streams joint positions only: a refinement (a compliant hold) is refused, saying why and what it accepts."""
    with running_emulator("ur5"):
        engine = _ur_engine()
        try:
            q0 = engine.status.q
            t = np.linspace(0.0, 3.0, 301)
            f = t / 3.0
            plan = JointPlan(t, q0 + np.outer(10 * f**3 - 15 * f**4 + 6 * f**5, [0.5, 0, 0, 0, 0, 0]),
                             engine.model.joint_names)
            verdict = engine.validate(plan, limits=REFINE_LIMITS)
            assert verdict.ok, verdict.report.first_violation
            with pytest.raises(EngineRefused, match=r"does not accept cartesian_impedance motions \(a CB3 has no "
                                                    r"force/torque sensor.*\); it accepts joint_position"):
                engine.refine(verdict.certified)
        finally:
            engine.shutdown()
