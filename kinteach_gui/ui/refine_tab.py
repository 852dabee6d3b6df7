"""Refine tab: correct a learned motion by pushing the robot along it, then save it as a new version.

The robot holds the motion's own path compliantly (checked as a compliant motion: a tube, force
and speed limits); pushing along the path moves it forward or back, pushing across bends the path
there (Refine path), or only the speed along it is taught (Teach speed), or the path is felt
through a virtual fixture (Inspect). Plots: the path held and the refined one in 3D and in two
projections, how far the refined path is from the held one along its progress (the modified
stretches shaded), and the speed taught. A saved version names its parent and needs its own check.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Slot
from PySide6.QtWidgets import (
    QComboBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.core.errors import InputError, KinTeachError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.roles import Permission
from kinteach_gui.engine.engine import START_TOLERANCE
from kinteach_gui.engine.events import EngineEvent, EventKind, RefinementSnapshot, RefineMode, RunOutcome
from kinteach_gui.engine.refinement import REFINE_LIMITS, TUBE_MARGIN_M, RefineSettings
from kinteach_gui.motion.refinement import SpeedProfile
from kinteach_gui.storage.motion_file import MotionFile, load_motion
from kinteach_gui.teaching.refining import (
    REFINABLE,
    correction_along,
    held_tcp_path,
    path_for_refinement,
    refined_motion,
    refined_path,
)
from kinteach_gui.ui.access import AccessLock
from kinteach_gui.ui.execute_tab import FAIL_STYLE, NEUTRAL_STYLE, PASS_STYLE
from kinteach_gui.ui.fields import number_spin
from kinteach_gui.ui.live_feed import FeedBatch
from kinteach_gui.ui.scene_view import SceneView
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label, refill_combo, select_data
from kinteach_gui.ui.worker import Job

MODES = (("Refine path — pushes across the path move it", RefineMode.PATH),
         ("Teach speed — pushes along set its speed", RefineMode.SPEED),
         ("Inspect — feel the path; push through to change a stretch", RefineMode.INSPECT))
#: A stretch counts as modified where the refined path is this far from the one held [m] (the shading).
MODIFIED_M = 0.001
HELD, REFINED = (110, 120, 130), (20, 140, 210)


class RefineTab(QWidget):
    """Choose a motion; hold its path; push; undo a pass; save the result as the motion's next version."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.engine = session.engine
        self.motion: MotionFile | None = None
        self.plan: JointPlan | None = None  # the path held (the motion's own plan)
        self.held: np.ndarray | None = None  # its TCP positions (N, 3) [m]
        self.run_id: int | None = None
        self.snapshot: RefinementSnapshot | None = None  # what the run learned (live, then its result)
        self.history: list[np.ndarray] = []  # the weights after each pass, once the run has ended (undo)
        self.saved_path: Path | None = None
        self._job: Job | None = None
        self._frame = 0
        self._build()
        session.libraryChanged.connect(self.refresh_motions)
        session.feed.updated.connect(self._on_feed)
        session.events.event.connect(self._on_event)
        session.sceneChanged.connect(lambda: self._motion_changed())
        self.lock = AccessLock(self.engine.identity, Permission.LEARN, self,
                               [self.hold_button, self.save_button, self.undo_button])
        self.refresh_motions()

    # -------------------------------------------------------------- layout
    def _build(self) -> None:
        controls = QVBoxLayout()
        what = QGroupBox("1 · Motion")
        w = QFormLayout(what)
        self.motion_combo = QComboBox()
        self.motion_combo.setObjectName("refineMotion")
        self.motion_combo.setToolTip("The motion version to refine (name · version · formulation)")
        self.motion_combo.currentIndexChanged.connect(self._motion_changed)
        w.addRow("Motion", self.motion_combo)
        self.motion_label = note_label()
        w.addRow(self.motion_label)
        controls.addWidget(what)

        how = QGroupBox("2 · What pushing does")
        h = QFormLayout(how)
        self.mode = QComboBox()
        self.mode.setObjectName("refineMode")
        for label, mode in MODES:
            self.mode.addItem(label, mode)
        self.mode.setToolTip("Can change while the robot holds the path: a path pass first, then a speed pass")
        self.mode.currentIndexChanged.connect(self._mode_changed)
        h.addRow("Mode", self.mode)
        defaults = RefineSettings()
        self.phase_gain = number_spin(0.01, 1.0, 2, " /N", "ν per newton pushed along the path beyond the dead "
                                      "band: 0.1 moves the path at its own speed for a 12 N push", 0.01)
        self.phase_gain.setValue(defaults.phase_gain)
        self.dead_band = number_spin(0.0, 10.0, 1, " N", "Pushes along the path below this move nothing", 0.5)
        self.dead_band.setValue(defaults.dead_band_n)
        self.stiffness = number_spin(100.0, 2000.0, 0, " N/m", "How hard the robot holds the path across it "
                                     "(along it, it is stiff: 3000 N/m)", 50.0)
        self.stiffness.setValue(defaults.stiffness_across)
        self.forgetting = number_spin(0.95, 1.0, 3, "", "λ of the recursive least squares: how fast old corrections "
                                      "fade under new ones (1: never)", 0.001)
        self.forgetting.setValue(defaults.forgetting)
        h.addRow("Phase gain k₁", self.phase_gain)
        h.addRow("Dead band", self.dead_band)
        h.addRow("Stiffness across", self.stiffness)
        h.addRow("Forgetting λ", self.forgetting)
        controls.addWidget(how)

        run = QGroupBox("3 · Hold the path and push")
        r = QVBoxLayout(run)
        self.hold_button = QPushButton("Check and hold the path")
        self.hold_button.setObjectName("holdPathButton")
        self.hold_button.setToolTip("Checks the path as a compliant motion (a 50 mm tube, 60 N, 0.25 m/s), moves to "
                                    "its start slowly if needed, and holds it for pushing")
        self.hold_button.clicked.connect(self.hold)
        r.addWidget(self.hold_button)
        buttons = QHBoxLayout()
        self.finish_button = QPushButton("Finish")
        self.finish_button.setObjectName("finishRefineButton")
        self.finish_button.setToolTip("End the refinement; the passes so far are its result")
        self.finish_button.clicked.connect(self.finish)
        self.undo_button = QPushButton("Undo pass")
        self.undo_button.setObjectName("undoPassButton")
        self.undo_button.setToolTip("Back to the path before the last completed pass")
        self.undo_button.clicked.connect(self.undo)
        buttons.addWidget(self.finish_button)
        buttons.addWidget(self.undo_button)
        r.addLayout(buttons)
        self.status_label = note_label("Not holding the path.", NEUTRAL_STYLE)
        self.status_label.setObjectName("refineStatus")
        r.addWidget(self.status_label)
        controls.addWidget(run)

        keep = QGroupBox("4 · Keep it")
        k = QVBoxLayout(keep)
        self.save_button = QPushButton("Save as a new version")
        self.save_button.setObjectName("saveRefinedButton")
        self.save_button.setToolTip("Fits the refined path with the motion's own formulation and stores it as its "
                                    "next version (its parent named); check it in Execute before it runs")
        self.save_button.clicked.connect(self.save)
        k.addWidget(self.save_button)
        self.save_label = note_label()
        self.save_label.setObjectName("refineSaveLabel")
        k.addWidget(self.save_label)
        controls.addWidget(keep)
        controls.addStretch(1)

        self.view = SceneView(self.session.model, self.session.scene)
        self.plots = pg.GraphicsLayoutWidget()
        self.plots.setBackground("w")
        self.plots.setMinimumHeight(300)
        self.top = self._plot(0, 0, "Top view", "y", "m", "x", "m")
        self.side = self._plot(0, 1, "Side view", "z", "m", "x", "m")
        self.distance = self._plot(1, 0, "Distance from the path held (modified stretches shaded)", "distance", "mm",
                                   "progress along the path", "%")
        self.speed = self._plot(1, 1, "Speed taught (ν: 1 = the motion's own)", "ν", None,
                                "progress along the path", "%")
        for plot in (self.top, self.side):  # equal scales on both axes would need a width the tab may not have
            plot.setMinimumWidth(120)
        self.curves = {}
        for key, plot, axes in (("top", self.top, (0, 1)), ("side", self.side, (0, 2))):
            self.curves[key] = (plot.plot(pen=pg.mkPen(HELD, width=2, style=pg.QtCore.Qt.PenStyle.DashLine), name="held"),
                                plot.plot(pen=pg.mkPen(REFINED, width=2), name="refined"), axes)
        self.distance_curve = self.distance.plot(pen=pg.mkPen(REFINED, width=2))
        self.speed_samples = self.speed.plot(pen=None, symbol="o", symbolSize=3, symbolBrush=(20, 140, 210, 90),
                                             symbolPen=None)
        self.speed_curve = self.speed.plot(pen=pg.mkPen((213, 94, 0), width=2))
        self.speed.setYRange(0.0, 2.0)
        self.here = pg.InfiniteLine(angle=90, pen=pg.mkPen((204, 121, 167), width=1.5))
        self.distance.addItem(self.here)
        self._shading: list[pg.LinearRegionItem] = []
        lay_out_tab(self, controls, [self.view, self.plots], [380, 320], (360, 470))
        self._update_buttons()

    def _plot(self, row: int, col: int, title: str, left: str, left_units, bottom: str, bottom_units) -> pg.PlotItem:
        plot = self.plots.addPlot(row=row, col=col, title=f"<span style='font-size: 9pt'>{title}</span>")
        plot.setLabel("left", left, units=left_units)
        plot.setLabel("bottom", bottom, units=bottom_units)
        for side in ("left", "bottom"):
            plot.getAxis(side).enableAutoSIPrefix(False)
        plot.showGrid(x=True, y=True, alpha=0.2)
        plot.setDownsampling(auto=True, mode="peak")
        plot.setClipToView(True)
        return plot

    # -------------------------------------------------------------- motions
    @Slot()
    def refresh_motions(self) -> None:
        motions = self.session.motion_choices(lambda e: e.summary.get("formulation") in REFINABLE)
        if refill_combo(self.motion_combo, motions):
            self._motion_changed()
        self._update_buttons()

    def select_motion(self, path: Path) -> None:
        select_data(self.motion_combo, str(path), f"the motion {path}")

    @Slot()
    def _motion_changed(self) -> None:
        if self.running:
            return  # the run holds its own path; the choice applies to the next one
        self.motion, self.plan, self.held, self.snapshot, self.history = None, None, None, None, []
        self.save_label.setText("")
        path = self.motion_combo.currentData()
        self._draw()
        if path is None:
            self.motion_label.setText("No motion to refine yet: learn one in the Learn tab.")
            return
        try:
            self.motion = load_motion(path)
            self.plan = path_for_refinement(self.motion, self.session.model, self.session.scene)
            self.held = held_tcp_path(self.plan, self.session.model, self.session.scene)[:, :3]
        except KinTeachError as exc:
            self.motion_label.setText(f"Cannot refine this motion: {exc}")
            self.motion = self.plan = self.held = None
            self._update_buttons()
            return
        m = self.motion
        parent = f", refined from v{m.parent_version:03d}" if m.parent_version is not None else ""
        length = float(np.linalg.norm(np.diff(self.held, axis=0), axis=1).sum())
        self.motion_label.setText(f"v{m.version:03d}{parent}: a {m.formulation} motion, {self.plan.duration:.2f} s, "
                                  f"a {length * 1000:.0f} mm path. The robot holds it from its start.")
        self._draw()
        self._update_buttons()

    # ---------------------------------------------------------------- a run
    @property
    def running(self) -> bool:
        return self.run_id is not None

    def settings(self) -> RefineSettings:
        return RefineSettings(mode=self.mode.currentData(), phase_gain=self.phase_gain.value(),
                              dead_band_n=self.dead_band.value(), stiffness_across=self.stiffness.value(),
                              forgetting=self.forgetting.value())

    @Slot()
    def hold(self) -> None:
        """Check the path as a compliant motion and hold it (after a checked approach when away from its start)."""
        if self.plan is None or self.running or (self._job is not None and self._job.running):
            return
        plan, engine, settings = self.plan, self.engine, self.settings()

        def start() -> int:
            verdict = engine.validate(plan, limits=REFINE_LIMITS)
            if not verdict.ok:
                raise InputError(f"the path cannot be held for refinement: {verdict.report.first_violation.message}")
            q = engine.status.q
            if q is not None and np.max(np.abs(q - verdict.certified.start)) <= START_TOLERANCE:
                return engine.refine(verdict.certified, settings)
            return engine.move_and_refine(verdict.certified, settings).plan_id

        self.snapshot, self.history, self.saved_path = None, [], None
        self.save_label.setText("")
        self._show("Checking the path as a compliant motion…", NEUTRAL_STYLE)
        self._job = Job(start, self)
        self._job.finished.connect(self._holding)
        self._job.failed.connect(lambda message: self._show(f"Not holding: {message}", FAIL_STYLE))
        self._job.failed.connect(lambda _: self._update_buttons())
        self._job.start()
        self._update_buttons()

    @Slot(object)
    def _holding(self, run_id: int) -> None:
        self.run_id = run_id
        self._show("Moving to the path's start (checked), then holding it: push the tool along the path to move, "
                   "across it to bend it.", PASS_STYLE)
        self._update_buttons()

    @Slot()
    def finish(self) -> None:
        if self.running:
            self.engine.finish_refinement(self.run_id)

    @Slot()
    def undo(self) -> None:
        if self.running:
            self.engine.undo_refinement_pass(self.run_id)
        elif len(self.history) > 1:
            self.history.pop()
            self._draw()
            self._show(f"Undone: the path after pass {len(self.history) - 1}.", NEUTRAL_STYLE)
        self._update_buttons()

    @Slot()
    def _mode_changed(self) -> None:
        if self.running:
            self.engine.set_refinement_mode(self.run_id, RefineMode(self.mode.currentData()))

    def _on_event(self, event: EngineEvent) -> None:
        if event.kind is not EventKind.RUN_ENDED or self.run_id is None:
            return
        if event.run_id != self.run_id:
            if event.result is not None and event.result.outcome is not RunOutcome.COMPLETED:  # the approach failed
                self.run_id = None
                self._show(f"Not holding: the move to the start ended: {event.result.reason}", FAIL_STYLE)
                self._update_buttons()
            return
        result = event.result
        self.run_id = None
        if result.refinement is not None:
            self.snapshot = result.refinement
            self.history = [w.copy() for w in result.refinement.history]
            final = result.refinement.weights.copy()
            if np.abs(final - self.history[-1]).max() > MODIFIED_M:
                self.history.append(final)  # a pass under way when it ended: undo takes it back first
            else:
                self.history[-1] = final  # what came after the last pass (the person letting go) belongs to it
        good = result.outcome is RunOutcome.COMPLETED
        self._show(f"{'Finished' if good else 'Ended early'}: {result.reason}." +
                   ("" if good else " What was learned before is kept; save it or hold the path again."),
                   PASS_STYLE if good else FAIL_STYLE)
        self._draw()
        self._update_buttons()

    # ----------------------------------------------------------------- save
    @property
    def weights(self) -> np.ndarray | None:
        """The refined path's correction weights (3, n_bases) [m] shown now."""
        if self.running:
            return None if self.snapshot is None else self.snapshot.weights
        return self.history[-1] if self.history else None

    @property
    def can_save(self) -> bool:
        return (not self.running and self.motion is not None and self.weights is not None
                and (np.any(self.weights) or self._speed_samples() is not None) and self.saved_path is None)

    def _speed_samples(self) -> np.ndarray | None:
        samples = None if self.snapshot is None else self.snapshot.speed_samples
        return samples if samples is not None and len(samples) >= 2 else None

    @Slot()
    def save(self) -> Path | None:
        """Fit and store the refined path as the motion's next version (off the GUI thread); returns nothing
        here: ``saved_path`` is set when it is stored."""
        if not self.can_save or (self._job is not None and self._job.running):
            return None
        motion, plan, weights, samples = self.motion, self.plan, self.weights.copy(), self._speed_samples()
        model, scene, workspace = self.session.model, self.session.scene, self.session.workspace
        passes = max(0, len(self.history) - 1)

        def store() -> tuple[Path, MotionFile]:
            path = refined_path(plan, weights, model, scene, REFINE_LIMITS.tube_m - TUBE_MARGIN_M)
            new = refined_motion(motion, path, model, samples, passes)
            return workspace.save_motion_version(new), new

        self.save_label.setText("Fitting the refined path…")
        self._job = Job(store, self)
        self._job.finished.connect(self._saved)
        self._job.failed.connect(lambda message: self.save_label.setText(f"Not saved: {message}"))
        self._job.start()
        self._update_buttons()
        return None

    @Slot(object)
    def _saved(self, stored: tuple[Path, MotionFile]) -> None:
        self.saved_path, new = stored
        self.save_label.setText(f"Saved {new.name} {self.saved_path.stem} (refined from v{new.parent_version:03d}): "
                                f"{new.notes}. Check it in the Execute tab before it runs; the parent's check does "
                                "not carry over.")
        self.session.refresh_library()
        self._update_buttons()

    # --------------------------------------------------------------- drawing
    def _show(self, text: str, style: str) -> None:
        self.status_label.setText(text)
        self.status_label.setStyleSheet(style)

    def _update_buttons(self) -> None:
        busy = self._job is not None and self._job.running
        self.hold_button.setEnabled(self.plan is not None and not self.running and not busy)
        self.finish_button.setEnabled(self.running)
        self.undo_button.setEnabled(self.running or len(self.history) > 1)
        self.save_button.setEnabled(self.can_save and not busy)
        self.motion_combo.setEnabled(not self.running)
        for spin in (self.phase_gain, self.dead_band, self.stiffness, self.forgetting):
            spin.setEnabled(not self.running)  # a run keeps the gains it started with

    def _on_feed(self, batch: FeedBatch) -> None:
        if not self.running:
            return
        snapshot = self.engine.refinement
        if snapshot is not None and snapshot.run_id == self.run_id:
            self.snapshot = snapshot
        if not self.isVisible() or self.snapshot is None or self.snapshot.run_id != self.run_id:
            return
        s = self.snapshot
        self._frame = (self._frame + 1) % 3  # one drawing per poll, in turn
        if self._frame == 0:
            self._draw()
        elif self._frame == 1 and batch.status.q is not None:
            self.view.set_configuration(batch.status.q)
        else:
            state = "modifying the pushed-through stretch" if s.modifying else s.mode.value
            self._show(f"Pass {s.passes + 1} · {100 * s.progress:.0f} % along the path · ν {s.nu:+.2f} · "
                       f"{s.displacement * 1000:.1f} mm across · {state}", PASS_STYLE)

    def _draw(self) -> None:
        for key in ("top", "side"):
            held_curve, refined_curve, (a, b) = self.curves[key]
            held_curve.setData(*(self.held[:, [a, b]].T if self.held is not None else ([], [])))
            refined_curve.setData([], [])
        self.distance_curve.setData([], [])
        self.speed_samples.setData([], [])
        self.speed_curve.setData([], [])
        for region in self._shading:
            self.distance.removeItem(region)
        self._shading = []
        if self.held is None:
            self.view.set_path("original", None)
            self.view.set_path("refined", None)
            return
        self.view.set_path("original", self.held)
        weights = self.weights
        if weights is None:
            self.view.set_path("refined", None)
            return
        change = correction_along(self.plan, weights, REFINE_LIMITS.tube_m - TUBE_MARGIN_M)
        refined = self.held + change
        for key in ("top", "side"):
            _, refined_curve, (a, b) = self.curves[key]
            refined_curve.setData(refined[:, a], refined[:, b])
        self.view.set_path("refined", refined)
        times = self.plan.times
        progress = 100.0 * (times - times[0]) / (times[-1] - times[0])
        distance = np.linalg.norm(change, axis=1) * 1000
        self.distance_curve.setData(progress, distance)
        if self.snapshot is not None:
            self.here.setValue(100.0 * self.snapshot.progress)
        for first, last in _stretches(distance > MODIFIED_M * 1000):
            region = pg.LinearRegionItem((progress[first], progress[last]), movable=False,
                                         brush=pg.mkBrush(20, 140, 210, 40), pen=pg.mkPen(None))
            self.distance.addItem(region)
            self._shading.append(region)
        samples = self._speed_samples()
        if samples is not None:
            self.speed_samples.setData(100.0 * samples[:, 0], np.abs(samples[:, 1]))
            if not self.running:
                grid = np.linspace(0.0, 1.0, 201)
                self.speed_curve.setData(100.0 * grid, SpeedProfile().fit(samples[:, 0], samples[:, 1])(grid))


def _stretches(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]
