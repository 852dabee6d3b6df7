"""The engine's inbox: a bounded queue of typed commands, and the STOP epoch that voids them.

Every STOP starts a new epoch. A command that can move the robot carries the epoch it was
issued in (a certified plan, the epoch of its check); it is refused when put after a STOP
of a later epoch, and dropped when the engine thread takes it after one. So nothing issued
before a STOP moves the robot after it, however the threads interleave: the epoch and the
queue change under one lock.
"""

from __future__ import annotations

import collections
import enum
import threading
from dataclasses import dataclass
from typing import Any

from kinteach_gui.core.errors import EngineRefused

#: Pending commands at most; a client that queues more than this is told to wait.
CAPACITY = 64


class CommandKind(str, enum.Enum):
    FREEDRIVE = "freedrive"
    RECORD = "record"
    STOP_RECORDING = "stop_recording"
    DEMO = "demo"
    HAND = "hand"
    RUN = "run"
    SPEED = "speed"
    RELEASE = "release"
    RESET_CELL = "reset_cell"
    CELL = "cell"  # new safety settings of the cell (scene, clearance, margins, speed limit)
    RESET_FAULT = "reset_fault"
    REFINEMENT = "refinement"  # finish, undo a pass, or change the mode of a running refinement
    GUIDE = "guide"  # the simulated person takes the tool (a scripted refinement)


@dataclass(frozen=True, slots=True)
class Command:
    kind: CommandKind
    arg: Any
    moves: bool  # can move the robot: void after a STOP
    epoch: int


class CommandQueue:
    def __init__(self, capacity: int = CAPACITY) -> None:
        self._lock = threading.Lock()
        self._items: collections.deque[Command] = collections.deque()
        self._capacity = capacity
        self._epoch = 0

    @property
    def epoch(self) -> int:
        with self._lock:
            return self._epoch

    def stop(self) -> int:
        """STOP: a new epoch; every moving command issued before it is void. Returns the new epoch."""
        with self._lock:
            self._epoch += 1
            return self._epoch

    def put(self, kind: CommandKind, arg: Any = None, moves: bool = False, epoch: int | None = None) -> Command:
        """Queue a command; ``epoch``: the epoch it was decided in (default: now).

        Raises `EngineRefused` when a STOP came after ``epoch`` (for a moving command) or when
        `CAPACITY` commands are already waiting.
        """
        with self._lock:
            if epoch is None:
                epoch = self._epoch
            if moves and epoch != self._epoch:
                raise EngineRefused("STOP was pressed after this was checked; check it again before running it")
            if len(self._items) >= self._capacity:
                raise EngineRefused(f"{self._capacity} commands are already waiting for the robot; try again shortly")
            command = Command(kind, arg, moves, epoch)
            self._items.append(command)
            return command

    def take(self) -> tuple[list[Command], list[Command]]:
        """Everything queued, oldest first: (to apply, voided by a later STOP)."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
            epoch = self._epoch
        live = [c for c in items if not c.moves or c.epoch == epoch]
        void = [c for c in items if c.moves and c.epoch != epoch]
        return live, void
