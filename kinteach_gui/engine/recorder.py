"""The recorder: measured cycles into a sink (a bag), on a thread of its own.

The control loop hands over blocks of `BLOCK` cycles as arrays (one thread switch and one
sink call per block); the writer thread stores them. The queue between the two is bounded
(`MAX_BACKLOG_S` of data): with a robot (a paced backend), a sink that fails or cannot keep
up ends the recording with the reason, never the control loop's pace and never the
machine's memory. An unpaced simulation has no pace to keep: it waits for the writer
(``wait_for_writer``), so a recording made faster than real time loses nothing. What the
sink took before a failure stays written (a bag commits as it goes).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from kinteach_gui.backends.protocol import RobotState
from kinteach_gui.engine.events import RecordingResult

log = logging.getLogger(__name__)

#: Cycles handed to the writer at once (50 ms at 500 Hz).
BLOCK = 25
#: The writer may fall this far behind before the recording is ended [s of recorded data].
MAX_BACKLOG_S = 10.0
#: An unpaced simulation waits at most this long [s] for a full queue before the recording is ended.
WRITER_WAIT_S = 5.0


class Sink(Protocol):
    """Where recorded cycles go (a `RecordingWriter` fits). A sink may count the samples it has
    stored for good in ``samples_kept`` (a bag commits every 0.25 s): after a failure, that is
    what the recording reports as kept."""

    def write_block(self, stamps_ns: np.ndarray, q: np.ndarray, qd: np.ndarray, tcp_pose: np.ndarray,
                    wrench: np.ndarray) -> None:
        """M cycles: stamps (M,) [ns], q and qd (M, n_joints) [rad, rad/s], tcp_pose (M, 7), wrench (M, 6)."""

    def close(self): ...


def _arrays(states: Sequence[RobotState]) -> tuple[np.ndarray, ...]:
    return (np.array([round(s.t * 1e9) for s in states], dtype=np.int64), np.array([s.q for s in states]),
            np.array([s.qd for s in states]), np.array([s.tcp_pose for s in states]),
            np.array([s.wrench for s in states]))


class Recorder:
    """One recording. From the engine thread: `add` every cycle, `problem` to learn of a
    failure, `finish` once (returns at once), then `result` once `done`."""

    def __init__(self, sink: Sink, rate_hz: float, wait_for_writer: bool = False) -> None:
        self._sink = sink
        self._wait = wait_for_writer
        self._blocks: queue.Queue = queue.Queue(maxsize=max(2, int(MAX_BACKLOG_S * rate_hz / BLOCK)))
        self._pending: list[RobotState] = []
        self._finishing = threading.Event()
        self.recorded = 0
        self._written = 0
        self._error: str | None = None
        self._thread = threading.Thread(target=self._write, name="kinteach-recorder", daemon=True)
        self._thread.start()

    @property
    def problem(self) -> str | None:
        """Why the recording cannot go on (the writer failed or fell behind), or None."""
        return self._error

    def add(self, state: RobotState) -> None:
        if self._error is not None or self._finishing.is_set():
            return
        self._pending.append(state)
        self.recorded += 1
        if len(self._pending) >= BLOCK:
            self._hand_over()

    def _hand_over(self) -> None:
        block, self._pending = self._pending, []
        deadline = time.monotonic() + (WRITER_WAIT_S if self._wait else 0.0)
        while True:
            try:
                self._blocks.put(block, timeout=0.1) if self._wait else self._blocks.put_nowait(block)
                return
            except queue.Full:
                if self._error is None and time.monotonic() < deadline:
                    continue
                self.recorded -= len(block)
                self._error = self._error or (f"the disk did not keep up: more than {MAX_BACKLOG_S:g} s of samples "
                                              "were waiting to be written, so recording stopped")
                return

    def finish(self) -> None:
        """No more samples: the writer stores what is queued and finishes the sink, on its own thread."""
        if not self._finishing.is_set():
            if self._pending and self._error is None:
                self._hand_over()
            self._finishing.set()

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def result(self, timeout_s: float = 0.0) -> RecordingResult:
        """How it went; waits up to ``timeout_s`` for the writer (0: call when `done`)."""
        self._thread.join(timeout_s)
        error = self._error
        if self._thread.is_alive():
            error = error or f"the writer did not finish within {timeout_s:g} s"
        kept = self._written if error is None else min(self._written, getattr(self._sink, "samples_kept", self._written))
        return RecordingResult(self.recorded, kept, error)

    def _write(self) -> None:
        try:
            while True:
                try:
                    block = self._blocks.get(timeout=0.05)
                except queue.Empty:
                    if self._finishing.is_set():
                        break
                    continue
                # Written even after the backlog was exceeded: what was handed over is kept; only the sink's own
                # failure (below) ends the writing.
                self._sink.write_block(*_arrays(block))
                self._written += len(block)
        except Exception as exc:  # a full disk, a vanished folder: the recording ends, the robot does not notice
            log.warning("recording failed", exc_info=True)
            self._error = f"writing the recording failed: {_describe(exc)}"
        finally:
            try:
                self._sink.close()
            except Exception as exc:
                log.warning("closing the recording failed", exc_info=True)
                self._error = self._error or f"finishing the recording failed: {_describe(exc)}"


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        where = f" ({exc.filename})" if exc.filename else ""
        return f"{exc.strerror}{where}"
    return f"{type(exc).__name__}: {exc}"
