"""What the workflow tabs share for one connected robot: engine, workspace, model, scene, live feed."""

from __future__ import annotations

from PySide6.QtCore import QObject, Signal

from kinteach_gui.backends.protocol import Capability
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.events import EngineEvent, EventKind
from kinteach_gui.storage.workspace import EntryKind, LibraryEntry, Workspace
from kinteach_gui.ui.engine_adapter import QtEngineListener
from kinteach_gui.ui.live_feed import LiveFeed
from kinteach_gui.ui.worker import Job

DEFAULT_TRIM_RAD = 0.002


class Session(QObject):
    """One connected robot.

    `refresh_library` rescans the workspace in the background (bags are opened to list their
    topics); ``libraryChanged`` then tells every tab to show `entries`. ``libraryNote(str)``
    carries what the scan repaired (a recovered recording). ``trimChanged(float)`` is emitted
    when the Record tab's auto-trim threshold [rad] changes (the Learn tab trims with it).
    ``sceneChanged`` follows new safety settings of the cell (`scene` is the new scene; every check
    made before is void).
    """

    libraryChanged = Signal()
    sceneChanged = Signal()
    trimChanged = Signal(float)
    libraryNote = Signal(str)

    def __init__(self, engine, connection: ConnectionSettings, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.engine = engine
        self.connection = connection
        self.workspace = Workspace(connection.workspace)
        self.model = engine.model
        self.scene = engine.scene
        #: The robot has a simulated hand (scripted demonstrations, Ctrl+drag in the 3D view): what it declares,
        #: not which backend it is.
        self.simulated_operator = Capability.SIMULATED_OPERATOR in engine.info.capabilities
        self.trim_threshold = DEFAULT_TRIM_RAD
        self.events = QtEngineListener(self)
        self.events.event.connect(self._on_event)
        engine.set_listener(self.events)
        self.feed = LiveFeed(engine, engine.rate_hz, self)
        self.entries: list[LibraryEntry] = []
        self._scan: Job | None = None
        self._rescan = False

    def _on_event(self, event: EngineEvent) -> None:
        if event.kind is EventKind.CELL_CHANGED:
            self.scene = self.engine.scene
            self.sceneChanged.emit()

    def refresh_library(self) -> None:
        """Rescan the workspace off the GUI thread; ``libraryChanged`` follows."""
        if self._scan is not None and self._scan.running:
            self._rescan = True  # one more scan when this one ends, so no change is missed
            return
        workspace = self.workspace

        def scan() -> tuple[list[LibraryEntry], list[str]]:
            entries = workspace.scan()
            notes = list(workspace.recovered)
            workspace.recovered.clear()
            return entries, notes

        self._scan = Job(scan, self)
        self._scan.finished.connect(self._scanned)
        self._scan.failed.connect(self.libraryNote)
        self._scan.start()

    @property
    def scanning(self) -> bool:
        return self._scan is not None and self._scan.running

    def _scanned(self, result: tuple[list[LibraryEntry], list[str]]) -> None:
        self.entries, notes = result
        for note in notes:
            self.libraryNote.emit(note)
        self.libraryChanged.emit()
        if self._rescan:
            self._rescan = False
            self.refresh_library()

    def motion_choices(self, keep=lambda entry: True) -> list[tuple[str, str]]:
        """(label, path) of every undamaged motion of the library for this robot that ``keep(entry)`` accepts;
        labelled name · version · formulation (· approved)."""
        robot = self.model.id
        return [(f"{e.name} · v{e.summary.get('version', 1)} · {e.summary.get('formulation')}"
                 + (" · approved" if e.summary.get("approved") is not None else ""), str(e.path))
                for e in self.entries
                if e.kind is EntryKind.MOTION and e.damaged is None and e.summary.get("robot") in (None, robot)
                and keep(e)]

    def set_trim_threshold(self, value: float) -> None:
        self.trim_threshold = float(value)
        self.trimChanged.emit(self.trim_threshold)

    def close(self) -> None:
        self.feed.stop()
        self.engine.set_listener(None)
