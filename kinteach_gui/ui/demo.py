"""``make demo``: the whole workflow, headless, with a screenshot of every screen and tab.

Connects to the simulation, records a scripted demonstration, learns it, checks and executes
it for a new goal, shows a check that fails (a goal inside the table), jogs the arm in the
Move tab and saves a named position, shows the motion library, refines a sweep in one pass of a
simulated person (before, during and after), and changes the cell's settings. Usage:
``python -m kinteach_gui.ui.demo [--out demo-output] [--sizes 1600x1000,1280x720]``; exits 0
when every step worked and every screenshot was written. The main window is shot at every
size (``NAME-WxH.png``); ``index.json`` lists each file with its screen, width and height.
Settings go to a scratch file inside the output folder.
Under an X server (``xvfb-run``) the 3D view is OpenGL; on the offscreen platform it shows
the 2D projections.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path


class DemoFailed(Exception):
    """A workflow step did not reach its expected state."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kinteach_gui.ui.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("demo-output"), help="folder for the PNG files")
    parser.add_argument("--seconds", type=float, default=6.0, help="length of the scripted demonstration")
    parser.add_argument("--sizes", default="1600x1000,1280x720",
                        help="main window sizes in pixels, WIDTHxHEIGHT, comma-separated: each screen is shot at each")
    args = parser.parse_args(argv)
    try:
        args.sizes = [tuple(int(v) for v in size.lower().split("x")) for size in args.sizes.split(",")]
        if not args.sizes or any(len(size) != 2 or min(size) < 320 for size in args.sizes):
            raise ValueError
    except ValueError:
        parser.error(f"--sizes must be WIDTHxHEIGHT in pixels, each at least 320, comma-separated "
                     f"(e.g. 1600x1000,1280x720), got {args.sizes!r}")
    args.out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from kinteach_gui.ui.settings import SETTINGS_ENV

    os.environ[SETTINGS_ENV] = str(args.out / "demo-settings.ini")
    try:
        return _run(args)
    except DemoFailed as exc:
        print(f"make demo: {exc}", file=sys.stderr)
        return 1


def _run(args: argparse.Namespace) -> int:
    import shutil

    import numpy as np

    from kinteach_gui.backends.corrective_intent import CorrectiveIntent, raised_stretch
    from kinteach_gui.motion import ReversibleDMP
    from kinteach_gui.teaching.primitives import motion_from_primitive
    from kinteach_gui.engine.events import RunKind
    from kinteach_gui.engine.states import EngineState
    from kinteach_gui.ui.app import (
        AppController,
        LaunchOptions,
        create_application,
        default_link,
        start_heartbeat,
        take_screenshot,
    )
    from kinteach_gui.ui.error_notifier import ErrorNotifier
    from kinteach_gui.ui.settings import open_settings

    workspace = args.out / "workspace"
    shutil.rmtree(workspace, ignore_errors=True)
    app = create_application()
    engine = default_link()
    heartbeat = start_heartbeat(engine, app)
    controller = AppController(open_settings(), engine, ErrorNotifier())
    controller.show_first_screen(LaunchOptions(workspace=workspace))
    screen = controller.connect_screen
    screen.resize(820, 620)

    def settle(until=lambda: True, timeout: float = 30.0, what: str = "") -> None:
        deadline = time.monotonic() + timeout
        while not until():
            if time.monotonic() > deadline:
                raise DemoFailed(f"timed out after {timeout:.0f} s waiting for: {what or 'the screen'} (engine: {engine.status}, {engine.last_error})")
            app.processEvents()
            engine.heartbeat()  # (the heartbeat timer's job, between two passes of this loop)
            time.sleep(0.01)
        for _ in range(10):
            app.processEvents()
            engine.heartbeat()

    index: list[dict] = []

    def shoot(widget, name: str) -> None:
        """The connect screen as it is; the main window at each size (then back to the first).

        The heartbeat is beaten between the steps: a relayout and a grab of the whole window, each
        normal GUI work, follow each other here without the event loop in between, and on a loaded
        machine (seen at a load of 6) together they outlast the 1 s after which the engine stops a
        motion (the running screen is shot during an execution)."""
        sizes = [None] if widget is screen else args.sizes
        for size in sizes:
            file = name if size is None else f"{name[:-4]}-{size[0]}x{size[1]}.png"
            if size is not None:
                engine.heartbeat()
                widget.resize(*size)
                settle()
                time.sleep(0.05)  # the 3D view draws on its own timer
                settle()
            engine.heartbeat()
            take_screenshot(widget, args.out / file)
            engine.heartbeat()
            index.append({"file": file, "screen": name[3:-4], "width": widget.width(), "height": widget.height()})
            print(args.out / file, flush=True)
        if widget is not screen:
            engine.heartbeat()
            widget.resize(*args.sizes[0])
            settle()

    try:
        screen.set_choices(backend="ur-rtde", host="192.168.1.300")
        settle()
        shoot(screen, "02-connect-ur-rtde-bad-address.png")
        screen.set_choices(robot="ur5e", backend="sim")
        settle()
        shoot(screen, "01-connect-simulation.png")
        screen.request_connect()
        settle(screen.start_button.isEnabled, what="connected")
        shoot(screen, "03-connected.png")
        screen.start_button.click()
        settle(lambda: controller.main_window is not None)
        window = controller.main_window
        window.resize(*args.sizes[0])
        record, learn, execute = controller.record_tab, controller.learn_tab, controller.execute_tab

        # Record: the simulated operator demonstrates a pick-and-place.
        window.tabs.setCurrentWidget(record)
        record.name_edit.setText("pick and place")
        record.record_demo()
        settle(lambda: engine.status.recording, what="recording")
        settle(lambda: engine.status.recorded > 500 * args.seconds * 0.5, timeout=60, what="half the demonstration")
        shoot(window, "04-record-live.png")
        settle(lambda: record.selected_path() is not None and record.selected_path().name == "pick and place",
               timeout=60 + 2 * args.seconds, what="the recording in the list")
        settle(lambda: "learning uses" in record.trim_label.text(), what="the recording's plots")
        shoot(window, "05-record-finished.png")

        # Learn: joint-space DMP with the defaults; save it.
        window.tabs.setCurrentWidget(learn)
        settle(lambda: learn.recording_combo.findData(str(record.selected_path())) >= 0, what="the recording in the Learn tab")
        learn.select_recording(record.selected_path())
        learn.start_learning()
        settle(lambda: learn.result is not None, what="learning")
        shoot(window, "06-learn-preview.png")
        learn.name_edit.setText("pick and place")
        if learn.save_motion() is None:
            raise DemoFailed(f"saving the motion failed: {learn.save_label.text()}")
        settle()

        # Execute: a new goal (base turned by 0.3 rad), checked, then run.
        record.freedrive_button.setChecked(False)  # the arm holds still, so the check's start state holds
        settle(lambda: engine.status.state is EngineState.IDLE, what="freedrive off")
        window.tabs.setCurrentWidget(execute)
        settle(lambda: execute.motion_combo.findData(str(learn.saved_path)) >= 0, what="the motion in the Execute tab")
        execute.select_motion(learn.saved_path)
        settle()
        goal = execute.goal.joints()
        goal[0] += 0.3
        execute.goal.set_joints(goal)
        execute.check()
        settle(lambda: execute.checked is not None or "Not checked" in execute.verdict.text(), what="the check")
        if execute.checked is None:
            raise DemoFailed(execute.verdict.text())
        if not execute.checked.report.ok:
            raise DemoFailed(f"the check failed: {execute.verdict.text()}")
        shoot(window, "07-execute-check-passed.png")
        execute.execute()
        settle(lambda: engine.status.state is EngineState.EXECUTING or "Not executed" in execute.run_label.text(),
               what="execution to start")
        if "Not executed" in execute.run_label.text():
            raise DemoFailed(execute.run_label.text())
        settle(lambda: engine.status.run_kind is RunKind.PLAN and execute.progress.value() > 500, timeout=120,
               what="half of the execution (after the approach to its start)")
        shoot(window, "08-execute-running.png")
        settle(lambda: "Last run" in execute.run_label.text(), timeout=180, what="the execution to finish")
        if "Last run completed" not in execute.run_label.text():
            raise DemoFailed(f"the execution did not complete: {execute.run_label.text()}")
        shoot(window, "09-execute-completed.png")

        # A goal inside the table: the check fails and Execute stays disabled.
        pose = execute.goal.pose()
        pose[2] = -0.05
        execute.goal.mode.setCurrentIndex(1)
        execute.goal.field.setText(", ".join(f"{v:.4f}" for v in pose))
        execute.check()
        settle(lambda: execute.checked is not None or "Not checked" in execute.verdict.text(), what="the failing check")
        if execute.can_execute or execute.checked is None or execute.checked.report.ok:
            raise DemoFailed(f"a goal inside the table was not refused: {execute.verdict.text()}")
        shoot(window, "10-execute-check-failed.png")
        print(f"workflow: {engine.last_result.cycles} cycles executed, tracking error "
              f"{engine.last_result.describe_tracking()}; goal inside the table refused: "
              f"{execute.checked.report.first_violation.message}", flush=True)

        # Move: a joint step, then the position saved under a name.
        move = controller.move_tab
        window.tabs.setCurrentWidget(move)
        move._joint_step(0, -1)
        settle(lambda: "Done" in move.move_label.text() or "Not moved" in move.move_label.text(), timeout=60,
               what="the jog")
        if "Done" not in move.move_label.text():
            raise DemoFailed(f"the jog did not run: {move.move_label.text()}")
        move.position_name.setText("after the demo")
        move.save_position()
        if move.positions.findData("after the demo") < 0:
            raise DemoFailed(f"the position was not saved: {move.move_label.text()}")
        shoot(window, "11-move-jogged.png")

        # Motions: a second version with fewer basis functions, compared with the first in the library.
        first = learn.saved_path
        window.tabs.setCurrentWidget(learn)
        learn.fields["n_bases"].setText("15")
        learn.start_learning()
        settle(lambda: learn.result is not None or "Not learned" in learn.result_label.text(), what="the second version")
        if learn.save_motion() is None:
            raise DemoFailed(f"the second version was not saved: {learn.save_label.text()}")
        library = controller.library_tab
        window.tabs.setCurrentWidget(library)
        settle(lambda: any(item.text(0) == "v002" for item in library._items()), what="both versions in the library")
        library.select(first)
        library.select(learn.saved_path, add=True)
        library.compare_selected()
        settle()
        shoot(window, "12-motions-library.png")

        # Refine: a sweep of the base from where the arm stands (a motion of the library, written by the demo),
        # held compliantly; the simulated person lifts its middle in one pass; saved as its second version.
        duration = 5.0
        t = np.linspace(0.0, duration, int(duration / 0.008) + 1)
        s = 10 * (t / duration) ** 3 - 15 * (t / duration) ** 4 + 6 * (t / duration) ** 5
        sweep = ReversibleDMP(engine.model.dof).imitate(t, engine.status.q + np.outer(s, np.eye(engine.model.dof)[0] * 0.8))
        stored = controller.session.workspace.save_motion_version(
            motion_from_primitive(sweep, "sweep", engine.model.joint_names, engine.model.id, notes="written by make demo"))
        controller.session.refresh_library()
        refine = controller.refine_tab
        window.tabs.setCurrentWidget(refine)
        settle(lambda: refine.motion_combo.findData(str(stored)) >= 0, what="the motion in the Refine tab")
        refine.select_motion(stored)
        settle(lambda: refine.held is not None, what="the path to refine")
        shoot(window, "13-refine-path.png")
        refine.hold()
        settle(lambda: refine.running or "Not holding" in refine.status_label.text(), timeout=60, what="the check")
        if not refine.running:
            raise DemoFailed(f"the path was not held: {refine.status_label.text()}")
        settle(lambda: engine.status.run_kind is RunKind.REFINE, timeout=120, what="the path held")
        engine.guide(CorrectiveIntent(raised_stretch(refine.held, 0.015, 0.3, 0.7), 1000.0, 40.0, 1))
        settle(lambda: refine.snapshot is not None and refine.snapshot.progress > 0.55, timeout=120,
               what="half a pass")
        settle()
        shoot(window, "14-refine-pushing.png")
        settle(lambda: refine.snapshot.passes >= 1, timeout=120, what="the pass")
        refine.finish()
        settle(lambda: not refine.running, timeout=30, what="the refinement to end")
        refine.save()
        settle(lambda: refine.saved_path is not None or "Not saved" in refine.save_label.text(), timeout=60,
               what="the refined version")
        if refine.saved_path is None:
            raise DemoFailed(f"the refined version was not saved: {refine.save_label.text()}")
        shoot(window, "15-refine-saved.png")
        print(f"refine: {refine.save_label.text()}", flush=True)

        # Settings: a bin on the table beside the robot, a larger clearance, a speed limit; saved and applied.
        cell = controller.cell_tab
        window.tabs.setCurrentWidget(cell)
        cell.editor.name_edit.setText("Cell with a parts bin")
        cell.editor.name_edit.textEdited.emit("Cell with a parts bin")
        cell.editor.add_obstacle("box")
        cell.editor.obstacle_name.setText("parts bin")
        cell.editor.obstacle_name.textEdited.emit("parts bin")
        for spin, value in zip(cell.editor.place_spins, (-0.3, 0.3, 0.1), strict=True):
            spin.setValue(value)
        cell.clearance.setValue(8.0)
        cell.speed_limit.setValue(60.0)
        settle(lambda: cell.apply_button.isEnabled() and "closest pair" in cell.problem_label.text(),
               what="the edited settings tried")
        cell.apply()
        settle(lambda: "Applied" in cell.result_label.text() or "Not applied" in cell.result_label.text()
               or "not applied" in cell.result_label.text(), what="the settings applied")
        if "Applied" not in cell.result_label.text():
            raise DemoFailed(f"the settings were not applied: {cell.result_label.text()}")
        settle()
        shoot(window, "16-settings.png")
        (args.out / "index.json").write_text(json.dumps(index, indent=1) + "\n")
        window.close()
        app.processEvents()
    finally:
        heartbeat.stop()
        engine.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
