"""A UR e-Series holds compliant and pressing motions: an admittance on its force/torque sensor through servoL, and
its own force mode on a force-controlled axis; a CB3 says why it cannot. Against the loopback controller, through
the real ur-rtde."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.backends.protocol import CartesianTarget, ControlMode, Mode, UnsupportedControlMode, WrenchSource
from kinteach_gui.backends.ur.admittance import MAX_OFFSET, Admittance
from kinteach_gui.backends.ur.backend import URBackend
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.backends.ur.shared_state import CartesianReference
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import RefineMode, RunOutcome
from kinteach_gui.engine.refinement import REFINE_LIMITS, RefineSettings
from kinteach_gui.motion import ReversibleDMP
from kinteach_gui.core.errors import InputError, RobotConnectionError
from kinteach_gui.core.transforms import quaternion_to_matrix, rotation_exp, rotation_log
from kinteach_gui.motion.contact_force import pressing_force
from kinteach_gui.motion.dtw import dtw
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import load_scene
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.teaching.primitives import motion_from_primitive
from kinteach_gui.teaching.refining import path_for_refinement
from tests.backends.ur_rig import newest, running_emulator, wait_for

PEN = Path(__file__).parents[2] / "resources" / "scenes" / "pen.yaml"
DT = 0.002


def _reference(stiffness=(2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0), force_axis: int = -1) -> CartesianReference:
    return CartesianReference(np.array([0.4, 0.1, 0.2, 0.0, 1.0, 0.0, 0.0]), np.array(stiffness), np.eye(3), 1.0,
                              force_axis, 0.0, 0.02)


def _settle(admittance: Admittance, reference: CartesianReference, wrench, seconds: float = 3.0) -> np.ndarray:
    for _ in range(int(seconds / DT)):
        pose = admittance.step(reference, np.array(wrench, dtype=float), DT)
    return pose


def test_the_admittance_gives_way_as_the_spring_asked_for_and_holds_the_reference_unpushed() -> None:
    admittance = Admittance()
    reference = _reference()
    still = _settle(admittance, reference, np.zeros(6), 0.5)
    assert np.allclose(still[:3], reference.pose[:3], atol=1e-12)
    pushed = _settle(admittance, reference, [0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    assert pushed[2] - reference.pose[2] == pytest.approx(10.0 / 2000.0, rel=0.01)  # 5 mm up under 10 N
    assert np.allclose(pushed[:2], reference.pose[:2], atol=1e-9)
    turned = _settle(Admittance(), reference, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    base_R_tcp = quaternion_to_matrix(reference.pose[3:])
    assert rotation_log(rotation_exp(turned[3:]) @ base_R_tcp.T)[0] == pytest.approx(1.0 / 200.0, rel=0.01)
    # Along a force-controlled axis the robot's force mode moves the tool: no offset there.
    pressing = _settle(Admittance(), _reference(force_axis=2), [3.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    assert pressing[2] == pytest.approx(reference.pose[2], abs=1e-12)
    assert pressing[0] - reference.pose[0] == pytest.approx(3.0 / 2000.0, rel=0.01)
    # A free axis glides under a push but never further than the bound.
    free = _settle(Admittance(), _reference(stiffness=(0.0, 2000.0, 2000.0, 200.0, 200.0, 200.0)),
                   [50.0, 0.0, 0.0, 0.0, 0.0, 0.0], 10.0)
    assert free[0] - reference.pose[0] == pytest.approx(MAX_OFFSET[0])
    # Stiff axes stay stable at 500 Hz (the engine accepts up to 1e4 on every axis): a small torque settles.
    stiff = _reference(stiffness=(1e4, 1e4, 1e4, 1e4, 1e4, 1e4))
    shaken = Admittance()
    offsets = [shaken.step(stiff, np.array([0.0, 0.0, 0.0, 0.05, 0.0, 0.0]), DT) for _ in range(2000)]
    settled = rotation_log(rotation_exp(offsets[-1][3:]) @ base_R_tcp.T)[0]
    assert settled == pytest.approx(0.05 / 1e4, rel=0.01) and np.all(np.isfinite(offsets))
    # The offset lies along the reference frame's axes: a frame turned a quarter about z moves a push along x there.
    turned_frame = CartesianReference(reference.pose, reference.stiffness,
                                      np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), 1.0, 1, 0.0, 0.02)
    sideways = _settle(Admittance(), turned_frame, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert sideways[0] == pytest.approx(reference.pose[0], abs=1e-12)  # world x is the frame's force axis (y)
    # A failed sensor gives no pose to send.
    with pytest.raises(InputError, match="force/torque sensor reads .*not 6 finite numbers"):
        admittance.step(reference, np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]), DT)


@pytest.mark.slow
def test_an_e_series_holds_a_cartesian_pose_and_presses_with_its_force_mode(tmp_path: Path) -> None:
    """On a robot base turned 1.2 rad and moved in the world: poses, frames and the wrench cross between the world,
    the model's base and the controller's (half a turn from the model's)."""
    scene = tmp_path / "pen-turned.yaml"
    scene.write_text(PEN.read_text() + "robot_base: {xyz: [0.05, -0.02, 0], rpy: [0, 0, 1.2]}\n")
    with running_emulator("ur5e", scene_path=scene) as emulator:
        backend = URBackend("ur5e", "127.0.0.1", scene=load_scene(scene))
        info = backend.connect(10.0)
        try:
            assert {ControlMode.CARTESIAN_IMPEDANCE, ControlMode.FORCE_AXIS} <= info.control_modes
            assert info.wrench_source is WrenchSource.SENSOR
            assert emulator.status()["tcp"] == pytest.approx([0.0, 0.0, 0.14, 0.0, 0.0, 0.0])  # the pen's tip
            start = newest(backend)
            target = start.tcp_pose.copy()
            goal = start.tcp_pose[:3] + np.array([0.0, -0.1, -0.33])  # 20 mm above the table (its top at z = 0)
            for k in range(1, 1001):
                target[:3] = start.tcp_pose[:3] + (goal - start.tcp_pose[:3]) * min(1.0, k / 750)
                backend.command(CartesianTarget(target))
                state = backend.sync()
            # This loop may lag the robot (states come in order, the ramp only stretches): judge on the newest state.
            deadline = time.monotonic() + 30.0
            while True:
                backend.command(CartesianTarget(target))
                state = newest(backend)
                settled = np.linalg.norm(state.tcp_pose[:3] - goal) < 1e-3 and np.abs(state.qd).max() < 1e-3
                if settled or time.monotonic() > deadline:
                    break
            assert state.mode is Mode.TRACKING, state.faults
            assert np.linalg.norm(state.tcp_pose[:3] - goal) < 1e-3, state.tcp_pose[:3] - goal
            assert emulator.status()["servo_l"]
            down = quaternion_to_matrix(state.tcp_pose[3:])  # the tool's z axis points down
            heights, forces, times = [], [], []
            for _ in range(2500):  # 5 N wanted along the tool axis, at most 2 cm/s until it finds the table
                backend.command(CartesianTarget(target, world_R_frame=down, force_axis=2, force=5.0, max_speed=0.02))
                state = backend.sync()
                heights.append(state.tcp_pose[2])
                forces.append(pressing_force(state.tcp_pose[None], state.wrench[None])[0])
                times.append(state.t)
            heights, forces, times = np.array(heights), np.array(forces), np.array(times)
            assert emulator.status()["force_mode"] == {"axis": 2, "force": 5.0, "speed": 0.02}
            touched = int(np.argmax(forces > 0.5))
            assert touched > 0 and heights[touched] < 1e-3  # it went down to the table
            speed = np.abs(np.diff(heights[:touched])) / np.diff(times[:touched])
            assert np.median(speed) == pytest.approx(0.02, rel=0.2) and speed.max() < 0.03
            last = times > times[-1] - 1.0
            print(f"force mode: approached at {np.median(speed) * 1000:.1f} mm/s (at most {speed.max() * 1000:.1f}), "
                  f"then {np.mean(forces[last]):.2f} N mean, {np.std(forces[last]):.3f} N std, {np.max(forces[last]):.2f} "
                  "N max over the last second (5 N wanted)")
            assert np.mean(forces[last]) == pytest.approx(5.0, abs=0.3) and np.max(forces[last]) < 6.0
            backend.stop()
            wait_for(lambda: newest(backend).mode is Mode.HOLD, 5.0, "the robot to hold after STOP")
            status = emulator.status()
            assert status["force_mode"] is None and not status["servo_l"]  # STOP ends force mode on the robot
        finally:
            backend.disconnect()


def test_connecting_refuses_a_robot_whose_tool_pose_disagrees_with_the_model(monkeypatch) -> None:
    """The controller's base is the model's turned half a turn about z (as on a real UR): a backend that took them for
    one frame would send every Cartesian pose mirrored through the base axis; connecting says so and moves nothing."""
    import kinteach_gui.backends.ur.backend as ur_backend

    monkeypatch.setattr(ur_backend, "world_T_controller_base", lambda world_T_base: world_T_base)
    with running_emulator("ur5e") as emulator:
        with pytest.raises(RobotConnectionError, match=r"tool centre point \d+ mm and .* away from where KinTeach's "
                                                       r"ur5e model puts it .*nothing was moved"):
            URBackend("ur5e", "127.0.0.1").connect(10.0)
        assert emulator.status()["last_servo_cycle"] == -1


def test_a_cb3_refuses_a_compliant_target_and_says_it_has_no_force_sensor() -> None:
    with running_emulator("ur5"):
        backend = URBackend("ur5", "127.0.0.1")
        info = backend.connect(10.0)
        try:
            assert info.control_modes == frozenset({ControlMode.JOINT_POSITION})
            with pytest.raises(UnsupportedControlMode, match="a CB3 has no force/torque sensor.*ur5e"):
                backend.command(CartesianTarget(backend.latest_state().tcp_pose))
        finally:
            backend.disconnect()


@pytest.mark.slow
def test_the_command_line_runs_a_pressing_plan_on_an_e_series_in_force_mode(tmp_path: Path, capsys) -> None:
    demo, motion, plan, run = (tmp_path / n for n in ("write", "write.yaml", "write.csv", "run"))
    assert cli.main(["record", "--robot", "ur5e", "--demo", "write", "--out", str(demo), "--seconds", "6",
                     "--scene", str(PEN)]) == 0
    assert cli.main(["learn", str(demo), "--force", "--robot", "ur5e", "--scene", str(PEN), "--out", str(motion)]) == 0
    assert cli.main(["plan", str(motion), "--out", str(plan)]) == 0
    capsys.readouterr()
    with running_emulator("ur5e", scene_path=PEN) as emulator:
        code = cli.main(["execute", str(plan), "--robot", "ur5e", "--backend", "ur-rtde", "--host", "127.0.0.1",
                         "--scene", str(PEN), "--record", str(run), "--json", "--workspace", str(tmp_path),
                         "--speed", "0.8"])
        out, err = capsys.readouterr()
        assert code == 0, out + err
        assert any("TCP set to" in line for line in emulator.status()["log"])
    assert '"completed": true' in out
    model = load_robot("ur5e")
    executed, taught = load_demonstration(run, model.joint_names), load_demonstration(demo, model.joint_names)
    pressed = pressing_force(executed.tcp_pose, executed.wrench)
    wanted = pressing_force(taught.tcp_pose, taught.wrench)
    assert pressed.max() > 2.0 and executed.tcp_pose[:, 2].min() < 0.002  # it wrote: pressed on the table
    # DTW on at most 2,000 samples of each (DTW's cells are bounded), over the whole band: the run is slower than the
    # demonstration, and unevenly so on a loaded machine (the engine, stepping on a third of the cycles, advances the
    # plan by a cycle at each step), beyond the default band of 10 %.
    ran, every = max(1, len(pressed) // 2000), max(1, len(wanted) // 2000)
    query, reference = executed.tcp_pose[::ran, :3], taught.tcp_pose[::every, :3]
    warping = dtw(query, reference, window=max(len(query), len(reference)))
    error = pressed[::ran][warping.path[:, 0]] - wanted[::every][warping.path[:, 1]]
    rms = float(np.sqrt(np.mean(error**2)))
    print(f"UR5e force mode, write at 0.8 of its speed: aligned force RMS {rms:.3f} N, position RMS "
          f"{warping.rms * 1000:.2f} mm, peak {pressed.max():.2f} N (taught {wanted.max():.2f} N)")
    assert rms <= 1.3 and warping.rms <= 0.002  # seed 003's raw force error and the issue's position bound
    # Touch-downs strike harder than on the simulation (10.9–22.4 N over runs on a loaded 2-core machine, where the
    # engine steps on about a third of the 500 Hz cycles): bounded here at twice the taught peak.
    assert pressed.max() <= 2.0 * wanted.max()


@pytest.mark.slow
def test_an_e_series_inspects_a_path_a_5_n_push_holds_it_10_mm_off_through_its_sensor(tmp_path: Path) -> None:
    """Refinement's inspection (SPEC §3, haptic inspection: a 500 N/m fixture) on a UR: the hand pushes on the tool, the
    flange sensor measures it, the admittance gives way."""
    with running_emulator("ur5e") as emulator:
        engine = Engine(lambda s: create_backend(s), require_heartbeat=False)
        engine.connect(ConnectionSettings("ur5e", "ur-rtde", "127.0.0.1", workspace=tmp_path))
        try:
            t = np.linspace(0.0, 3.0, 376)
            f = t / 3.0
            joints = engine.status.q + np.outer(10 * f**3 - 15 * f**4 + 6 * f**5, [0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
            motion = motion_from_primitive(ReversibleDMP(6).imitate(t, joints), "turn", engine.model.joint_names, "ur5e")
            plan = path_for_refinement(motion, engine.model, engine.scene)
            run_id = engine.refine(engine.validate(plan, limits=REFINE_LIMITS).certified,
                                   RefineSettings(mode=RefineMode.INSPECT))
            engine.wait_until(lambda s: s.state.value == "executing", 30, heartbeat=False)
            emulator.push([0.0, 0.0, 5.0], 4.0)  # 5 N up, across the (level) path
            wait_for(lambda: not emulator.status()["demo_running"], 60, "the push to end")
            held = engine.refinement
            engine.finish_refinement(run_id)
            result = engine.wait_for_run(run_id, 30, heartbeat=False)
        finally:
            engine.shutdown()
    settings = RefineSettings()
    e = np.linspace(0.0, settings.fixture_radius_m, 20001)
    fixture = settings.fixture_stiffness * e * np.exp(-e**2 / (2 * settings.fixture_radius_m**2))
    balance = e[np.argmax(fixture >= 5.0)]  # where the fixture pushes back with 5 N: 12.0 mm (10 mm if it were linear)
    print(f"a 5 N push on the UR holds the tool {held.displacement * 1000:.2f} mm off the path "
          f"(the fixture balances 5 N at {balance * 1000:.2f} mm)")
    assert held.displacement == pytest.approx(balance, rel=0.05)
    assert not np.any(held.weights)  # inspection changes nothing
    assert result.outcome in (RunOutcome.COMPLETED, RunOutcome.STOPPED), result.reason


def _pressing_app(pipe) -> None:
    """An app that starts a force-mode press into the air and then hangs (its parent kills it)."""
    backend = URBackend("ur5e", "127.0.0.1", scene=load_scene(PEN))
    backend.connect(10.0)
    state = newest(backend)
    down = quaternion_to_matrix(state.tcp_pose[3:])
    for _ in range(200):
        backend.command(CartesianTarget(state.tcp_pose, world_R_frame=down, force_axis=2, force=5.0, max_speed=0.02))
        backend.sync()
    pipe.send("pressing")
    time.sleep(60)


@pytest.mark.slow
def test_a_killed_app_stops_a_force_mode_press_on_the_robot() -> None:
    """With the app gone nothing watches the tube and the forces: its driver stops the robot's program at once."""
    context = multiprocessing.get_context("spawn")
    with running_emulator("ur5e", scene_path=PEN) as emulator:
        here, there = context.Pipe()
        app = context.Process(target=_pressing_app, args=(there,))  # not a daemon: it starts the driver
        app.start()
        try:
            assert here.poll(60), "the app did not start pressing"
            here.recv()
            assert emulator.status()["force_mode"]["axis"] == 2
            os.kill(app.pid, signal.SIGKILL)
            killed = time.monotonic()
            wait_for(lambda: not emulator.status()["program_running"], 5.0, "the robot's program to stop")
            print(f"the program stopped {time.monotonic() - killed:.2f} s after the app was killed")
            log = emulator.status()["log"]
            assert any("stopped" in line for line in log), log
        finally:
            app.join(5.0)
