"""Wiping a sprung plate: a scripted demonstration learned with its contact force and run on a soft tool axis without
a force loop (seed 004), on the taught plate and on one raised 15 mm; the plate's spring; the scene's rules for it."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.backends.operator import WIPE_ROWS_M
from kinteach_gui.backends.protocol import CartesianTarget
from kinteach_gui.backends.simulation import SimulationBackend
from kinteach_gui.core.errors import EngineRefused, InputError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.core.transforms import quaternion_to_matrix
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import ContactMode, RunOutcome
from kinteach_gui.engine.hybrid import HybridSettings, SoftAxisSettings
from kinteach_gui.robot.scene import load_scene, scene_from_dict
from tests.engine.pressing_rig import LIMITS, PressingRun, Sensorless, Taught, steady, teach

pytestmark = pytest.mark.slow

WIPE = resource_path("scenes", "wipe.yaml")
RAISE_M = 0.015
PLATE_TOP_M = 0.08  # wipe.yaml's plate, where it stands


@pytest.fixture(scope="module")
def wiping(tmp_path_factory) -> Taught:
    return teach(tmp_path_factory.mktemp("wipe"), "wipe", WIPE, 12)


def _plate_moved(dz: float = 0.0, dx: float = 0.0):
    """The wipe scene with its plate moved [m]: the world the arm runs in, while the cell (and the check) keep the
    plate where it was taught."""
    source = copy.deepcopy(load_scene(WIPE).source)
    plate = next(o for o in source["obstacles"] if o["name"] == "plate")
    plate["xyz"] = [plate["xyz"][0] + dx, plate["xyz"][1], plate["xyz"][2] + dz]
    return scene_from_dict(source)


def _steady_force(run: PressingRun, taught: Taught) -> float:
    """The run's mean force [N] in the demonstration's steady contact, aligned to it on the plate's plane (x, y)."""
    _, _, error, when = run.aligned(taught, axes=slice(0, 2))
    force = error + np.interp(when, taught.times, taught.force)
    return float(np.mean(force[steady(taught, when)]))


def test_the_wipe_demonstration_presses_the_sprung_plate(wiping: Taught) -> None:
    """Three strokes, the hand 20, 25 and 30 mm below the plate: with its 400 N/m in series with the plate's
    2000 N/m and the contact's own give, 5–10 N, harder from stroke to stroke; the tool never leaves the plate between."""
    pressing = wiping.force > 0.5
    rows = [pressing & (np.abs(wiping.tcp[:, 1] - (0.1 + y)) < 0.01) for y in WIPE_ROWS_M]
    medians = [float(np.median(wiping.force[row])) for row in rows]
    assert 4.0 < medians[0] < medians[1] < medians[2] < 11.0, medians
    assert wiping.force.max() < 15.0
    touching = np.flatnonzero(pressing)
    assert np.all(pressing[touching[0]:touching[-1]])  # one contact, from the first touch-down to the last lift-off


@pytest.mark.parametrize("stiffness", [100.0, 300.0])
def test_on_a_raised_plate_the_force_grows_by_the_soft_axis_stiffness(tmp_path: Path, wiping: Taught,
                                                                       stiffness: float) -> None:
    settings = SoftAxisSettings(stiffness=(1000.0, 1000.0, stiffness, 300.0, 300.0, 300.0))
    taught = PressingRun(tmp_path / "taught", wiping, settings)
    raised = PressingRun(tmp_path / "raised", wiping, settings, world=_plate_moved(dz=RAISE_M))
    for run in (taught, raised):
        assert run.result.outcome is RunOutcome.COMPLETED, run.result.reason
        assert run.result.duration_s <= 1.05 * wiping.times[-1]
    # On the taught plate the soft axis presses with the taught force, without measuring it.
    assert _steady_force(taught, wiping) == pytest.approx(np.mean(wiping.force[wiping.force > 0.5]), abs=1.0)
    difference = _steady_force(raised, wiping) - _steady_force(taught, wiping)
    assert difference == pytest.approx(stiffness * RAISE_M, rel=0.2), difference  # 1.5 N at 100 N/m (seed 004)
    # More exactly: the soft axis in series with what the plate and the contact give (force over depth, taught).
    pressing = wiping.force > 3.0
    surface = float(np.median(wiping.force[pressing] / (PLATE_TOP_M - wiping.tcp[pressing, 2])))
    assert difference == pytest.approx(stiffness * surface / (stiffness + surface) * RAISE_M, rel=0.05), (difference, surface)


def test_the_force_loop_holds_the_taught_force_on_a_raised_plate(tmp_path: Path, wiping: Taught) -> None:
    raised = PressingRun(tmp_path, wiping, HybridSettings(), world=_plate_moved(dz=RAISE_M))
    assert raised.result.outcome is RunOutcome.COMPLETED, raised.result.reason
    assert raised.result.duration_s <= 1.05 * wiping.times[-1]  # it rested on the plate met early: it did not stall
    force_rms, _, error, when = raised.aligned(wiping, axes=slice(0, 2))
    assert abs(np.mean(error[steady(wiping, when)])) <= 0.3  # measured +0.018 N
    # The plate is touched 15 mm early, where no force is wanted yet: the tool rests on it (1 N), it does not strike.
    assert force_rms <= 1.5 and raised.force.max() <= wiping.force.max() + 2.0  # measured 0.65 N; 10.3 N (demo 10.1)


@pytest.mark.parametrize("stiffness", [100.0, 1000.0])
def test_without_the_plate_the_soft_axis_stops_short_of_the_table(tmp_path: Path, wiping: Taught,
                                                                   stiffness: float) -> None:
    """At 100 N/m the reference lies 64 mm beyond the path and the tool goes 30 mm; at 1000 N/m only 6 mm, and the
    time without contact ends it."""
    settings = SoftAxisSettings(stiffness=(1000.0, 1000.0, stiffness, 300.0, 300.0, 300.0))
    gone = PressingRun(tmp_path, wiping, settings, world=_plate_moved(dx=-0.8))
    assert gone.result.outcome is RunOutcome.TUBE, gone.result.reason
    assert "no surface found" in gone.result.reason and "at most 30 mm and 1.5 s" in gone.result.reason
    assert gone.force.max() == 0.0 and gone.tcp[:, 2].min() > PLATE_TOP_M - 0.04
    speed = np.linalg.norm(np.diff(gone.tcp[:, :3], axis=0), axis=1) / np.diff(gone.t)
    assert speed.max() < 0.25  # looking for the plate no faster than a compliant motion may move


def test_a_sensor_reading_a_force_that_is_not_there_cannot_take_the_soft_axis_deep(tmp_path: Path,
                                                                                    wiping: Taught) -> None:
    """3 N off, the sensor reads contact in the air: no search starts, and the reference lies f/k beyond the path with
    no plate to stop the tool. The 30 mm bound holds in contact too, and says what to look at."""
    made: list = []

    def factory(_settings):
        made.append(Sensorless(SimulationBackend("ur5e", _plate_moved(dx=-0.8), q0=wiping.plan.positions[0]), "offset"))
        return made[-1]

    engine = Engine(factory, require_heartbeat=False)
    engine.connect(ConnectionSettings("ur5e", "sim", workspace=tmp_path, scene=WIPE))
    try:
        certified = engine.validate(wiping.plan, limits=LIMITS).certified
        result = engine.wait_for_run(engine.execute_compliant(certified, hybrid=SoftAxisSettings()), 120, heartbeat=False)
        lowest = min(state.tcp_pose[2] for state in made[0].samples_since(0.0))
    finally:
        engine.shutdown()
    assert result.outcome is RunOutcome.TUBE, result.reason
    assert "while measuring 3.0 N of contact (at most 30 mm)" in result.reason and "force sensor" in result.reason
    assert lowest > PLATE_TOP_M - 0.04


def test_a_soft_axis_needs_a_force_sensor_but_no_force_controlled_axis(tmp_path: Path, wiping: Taught) -> None:
    for change in ("no_force_axis", "no_sensor"):
        made: list = []

        def factory(_settings, change=change):
            made.append(Sensorless(SimulationBackend("ur5e", load_scene(WIPE), q0=wiping.plan.positions[0]), change))
            return made[-1]

        engine = Engine(factory, require_heartbeat=False)
        engine.connect(ConnectionSettings("ur5e", "sim", workspace=tmp_path, scene=WIPE))
        try:
            certified = engine.validate(wiping.plan, limits=LIMITS).certified
            if change == "no_sensor":
                with pytest.raises(EngineRefused, match="no force/torque sensor"):
                    engine.execute_compliant(certified, hybrid=SoftAxisSettings())
                continue
            with pytest.raises(EngineRefused, match="force_axis"):
                engine.execute_compliant(certified)  # the force loop needs a force-controlled axis
            run = engine.execute_compliant(certified, hybrid=SoftAxisSettings())
            # It presses the plate (the robot refuses a force-controlled target: none was sent), then STOP.
            engine.wait_until(lambda status: status.contact is not None and status.contact.mode is ContactMode.CONTACT,
                              60, heartbeat=False)
            engine.stop()
            assert engine.wait_for_run(run, 60, heartbeat=False).outcome is RunOutcome.STOPPED
        finally:
            engine.shutdown()


def test_the_plate_gives_by_its_spring(wiping: Taught) -> None:
    """Pressed with 10 N along the tool's axis (straight down), the plate goes down 10 N / 2000 N/m = 5 mm."""
    scene = load_scene(WIPE)
    plate = scene.obstacles[0]
    pressing = int(np.argmax(np.interp(wiping.plan.times, wiping.times, wiping.force) > 3.0))
    backend = SimulationBackend("ur5e", scene, q0=wiping.plan.positions[pressing])
    backend.connect()
    try:
        pose = backend.latest_state().tcp_pose.copy()
        target = CartesianTarget(pose, force_axis=2, force=10.0, max_speed=0.05,
                                 world_R_frame=quaternion_to_matrix(pose[3:]))
        for _ in range(1000):  # 2 s
            backend.command(target)
            state = backend.sync()
        assert quaternion_to_matrix(state.tcp_pose[3:])[2, 2] < -0.99  # the tool points down
        assert state.wrench[2] == pytest.approx(10.0, rel=0.03)
        assert backend.sprung()["plate"] == pytest.approx(10.0 / plate.spring.stiffness, rel=0.03)
    finally:
        backend.disconnect()


@pytest.mark.parametrize(("change", "message"), [
    ({"spring": {"stiffness": 5}}, "10 to 100000 N/m"),
    ({"spring": {"stiffness": 2000, "travel": 1.0}}, "travel: expected 0.001 to 0.1 m"),
    ({"spring": {"damping": 40}}, "missing key 'stiffness'"),
    ({"spring": {"stiffness": "stiff"}}, "expected a number"),
    ({"spring": {"stiffness": float("nan")}}, "stiffness: expected a finite number, got nan"),
    ({"spring": None}, "spring: expected a mapping"),
    ({"rpy": [3.1416, 0, 0]}, "180° from straight up"),
    ({"spring": {"stiffness": 2000, "preload": 3}}, "unknown key 'preload'"),
])
def test_a_spring_says_what_is_wrong(change: dict, message: str) -> None:
    source = copy.deepcopy(load_scene(WIPE).source)
    source["obstacles"][0].update(change)
    with pytest.raises(InputError, match=message):
        scene_from_dict(source)


def test_only_the_declared_contact_surface_may_be_sprung() -> None:
    source = copy.deepcopy(load_scene(WIPE).source)
    source["obstacles"].append({"name": "box", "type": "box", "size": [0.1, 0.1, 0.1], "xyz": [-0.4, 0, 0.05],
                                "spring": {"stiffness": 500}})
    with pytest.raises(InputError, match=r"obstacles\[1\]\.spring: 'box' is sprung, but only the declared contact"):
        scene_from_dict(source)
    del source["contact"]
    source["obstacles"].pop()
    with pytest.raises(InputError, match="'plate' is sprung"):
        scene_from_dict(source)
    tool = copy.deepcopy(load_scene(WIPE).source)
    tool["tool"]["shapes"][1]["spring"] = {"stiffness": 500}
    with pytest.raises(InputError, match="unknown key 'spring'"):
        scene_from_dict(tool)


@pytest.mark.parametrize(("change", "message"), [
    ({"stiffness": (1000.0, 1000.0, 5.0, 300.0, 300.0, 300.0)}, "at least 50 N/m"),
    ({"stiffness": (1.0, 2.0)}, "6 values"),
    ({"contact_off_n": 0.6}, "must end below"),
    ({"search_travel_m": 0.5}, "search_travel_m"),
])
def test_soft_axis_settings_say_what_is_wrong(change: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        SoftAxisSettings(**change)


def test_the_command_line_wipes_on_a_soft_axis(tmp_path: Path, capsys) -> None:
    demo, motion, plan = (tmp_path / n for n in ("wipe", "wipe.yaml", "wipe.csv"))
    assert cli.main(["record", "--robot", "ur5e", "--demo", "wipe", "--out", str(demo), "--seconds", "6"]) == 0
    assert cli.main(["learn", str(demo), "--force", "--robot", "ur5e", "--scene", str(WIPE), "--out", str(motion)]) == 0
    assert cli.main(["plan", str(motion), "--out", str(plan)]) == 0
    capsys.readouterr()
    common = ["execute", str(plan), "--robot", "ur5e", "--scene", str(WIPE), "--speed", "1", "--workspace", str(tmp_path)]
    assert cli.main([*common, "--pressing", "soft-axis", "--soft-stiffness", "5"]) == 2
    assert "--soft-stiffness must be in [50, 10000] N/m" in capsys.readouterr().err
    assert cli.main([*common, "--pressing", "soft-axis", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["completed"] and "max_tracking_error_rad" not in report
    assert 0.0 < report["max_tracking_error_m"] < 0.01  # a compliant motion's error is the TCP's distance from its path
    assert cli.main([*common, "--pressing", "soft-axis"]) == 0
    assert "mm (the TCP's distance from its path)" in capsys.readouterr().out
    # Not for a plan that does not press; and the wipe needs a surface to wipe.
    flat = tmp_path / "flat.csv"
    flat.write_text("\n".join(",".join(line.split(",")[:-1]) for line in plan.read_text().splitlines()) + "\n")
    assert cli.main([*common[:1], str(flat), *common[2:], "--pressing", "soft-axis"]) == 2
    assert "is for a plan that presses" in capsys.readouterr().err
    assert cli.main(["record", "--robot", "ur5e", "--demo", "wipe", "--out", str(tmp_path / "w2"), "--seconds", "6",
                     "--scene", str(resource_path("scenes", "default.yaml"))]) == 2
    assert "declares none; give --scene a scene that does" in capsys.readouterr().err
    assert not (tmp_path / "w2").exists()
