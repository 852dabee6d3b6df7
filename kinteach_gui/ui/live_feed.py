"""One ~30 Hz poll of the engine for every screen: status snapshot plus the new measured samples.

The engine thread never signals per sample (docs/architecture.md): the GUI copies what arrived since the
last poll out of the engine's ring buffer and hands it to the screens as arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

POLL_MS = 33


@dataclass(frozen=True, slots=True)
class FeedBatch:
    """What arrived since the previous poll.

    Attributes
    ----------
    status : EngineStatus
    t : (M,) array [s]
    q, qd : (M, n_joints) arrays [rad, rad/s]
    tcp : (M, 3) array [m]
    wrench : (M, 6) array [N, N m]
    missing : int
        Control cycles absent between consecutive samples of this batch (and the previous one).
    """

    status: object
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tcp: np.ndarray
    wrench: np.ndarray
    missing: int


class LiveFeed(QObject):
    """Polls ``engine`` every `POLL_MS` and emits ``updated(FeedBatch)``."""

    updated = Signal(object)

    def __init__(self, engine, rate_hz: float, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.engine = engine
        self.period = 1.0 / rate_hz
        self._last_t = -1.0
        self._timer = QTimer(self)
        self._timer.setInterval(POLL_MS)
        self._timer.timeout.connect(self.poll)

    def start(self) -> None:
        self._timer.start()

    def stop(self) -> None:
        self._timer.stop()

    def poll(self) -> FeedBatch:
        status = self.engine.status
        samples = self.engine.samples_since(self._last_t)
        if samples:
            t = np.array([s.t for s in samples])
            q = np.array([s.q for s in samples])
            qd = np.array([s.qd for s in samples])
            tcp = np.array([s.tcp_pose[:3] for s in samples])
            wrench = np.array([s.wrench for s in samples])
            previous = self._last_t if self._last_t >= 0 else t[0] - self.period
            gaps = np.diff(np.concatenate([[previous], t]))
            missing = int(np.sum(np.maximum(np.round(gaps / self.period) - 1, 0)))
            self._last_t = float(t[-1])
        else:
            n = 0 if status.q is None else len(status.q)
            t, q, qd, tcp, wrench, missing = np.zeros(0), np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, 3)), np.zeros((0, 6)), 0
        batch = FeedBatch(status, t, q, qd, tcp, wrench, missing)
        self.updated.emit(batch)
        return batch
