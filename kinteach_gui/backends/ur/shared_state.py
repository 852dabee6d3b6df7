"""The shared memory between the app and the UR driver process.

One block of float64: a header, the streamed joint reference (app → driver), a fault text
(driver → app) and a ring of measured cycles (driver → app). No locks: each side writes only
its own fields, and a reader detects a torn copy by sequence numbers written before and
after the data (x86 writes aligned 8-byte words atomically).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

RING = 8192  # cycles kept: 16 s at 500 Hz, 65 s at 125 Hz
N_JOINTS = 6
TEXT_BYTES = 512


class DriverMode(enum.IntEnum):
    HOLD = 0
    FREEDRIVE = 1
    TRACKING = 2
    FAULT = 3


# header words
_WRITTEN, _REF_SEQ, _REF_Q, _REF_QD = 0, 1, 2, 8
_STOP_COUNT, _STOP_REF, _TEXT_SEQ, _TEXT_LEN = 14, 15, 16, 17
_HEADER = 24
_TEXT_WORDS = TEXT_BYTES // 8

# record fields (offsets inside one record)
F_SEQ, F_T, F_Q, F_QD, F_TARGET, F_TCP, F_FORCE = 0, 1, 2, 8, 14, 20, 26
F_MODE, F_ROBOT_MODE, F_SAFETY_MODE, F_RUNTIME, F_SPEED, F_PROGRAM = 32, 33, 34, 35, 36, 37
F_END = 38
RECORD = 39


@dataclass(frozen=True, slots=True)
class Cycle:
    """One measured control cycle as the driver saw it.

    Attributes
    ----------
    index : int, the cycle counter since connect
    t : float [s], the controller's time stamp
    q, qd, target : (6,) arrays [rad, rad/s, rad]
    tcp : (6,) array, the controller's TCP pose x, y, z [m], rx, ry, rz [rad] in the base frame
    force : (6,) array [N, N m]
    """

    index: int
    t: float
    q: np.ndarray
    qd: np.ndarray
    target: np.ndarray
    tcp: np.ndarray
    force: np.ndarray
    mode: DriverMode
    robot_mode: int
    safety_mode: int
    runtime_state: int
    speed_scaling: float
    program_running: bool


class SharedState:
    """The block, created by the app (``create=True``) and opened by name in the driver."""

    def __init__(self, name: str | None = None, create: bool = False) -> None:
        size = (_HEADER + _TEXT_WORDS + RING * RECORD) * 8
        self._shm = shared_memory.SharedMemory(name=name, create=create, size=size if create else 0)
        self.name = self._shm.name
        words = np.ndarray(((_HEADER + _TEXT_WORDS + RING * RECORD),), dtype=np.float64, buffer=self._shm.buf)
        if create:
            words[:] = 0.0
        self._header = words[:_HEADER]
        self._text = words[_HEADER:_HEADER + _TEXT_WORDS]
        self._ring = words[_HEADER + _TEXT_WORDS:].reshape(RING, RECORD)
        self._owner = create
        self._read = 0

    def close(self) -> None:
        self._header = self._text = self._ring = None
        try:
            self._shm.close()
        except BufferError:  # a numpy view still alive somewhere: leave it to the interpreter
            return
        if self._owner:
            self._shm.unlink()

    # ------------------------------------------------------- app → driver
    def write_reference(self, q: np.ndarray, qd: np.ndarray) -> int:
        """Publish the next joint reference [rad, rad/s]; returns its sequence number."""
        seq = int(self._header[_REF_SEQ]) + 1
        self._header[_REF_SEQ] = -1.0  # being written
        self._header[_REF_Q:_REF_Q + N_JOINTS] = q
        self._header[_REF_QD:_REF_QD + N_JOINTS] = qd
        self._header[_REF_SEQ] = seq
        return seq

    def request_stop(self) -> None:
        """Stop now: the driver holds and ignores every reference published before this call."""
        self._header[_STOP_REF] = self._header[_REF_SEQ]
        self._header[_STOP_COUNT] += 1

    def read_stop(self) -> tuple[int, int]:
        """(stop requests so far, the last reference they cancel)."""
        return int(self._header[_STOP_COUNT]), int(self._header[_STOP_REF])

    def read_reference(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """(seq, q, qd) of the latest reference, or None while it is being written."""
        seq = self._header[_REF_SEQ]
        q = self._header[_REF_Q:_REF_Q + N_JOINTS].copy()
        qd = self._header[_REF_QD:_REF_QD + N_JOINTS].copy()
        if seq < 0 or self._header[_REF_SEQ] != seq:
            return None
        return int(seq), q, qd

    # ------------------------------------------------------- driver → app
    def write_cycle(self, t: float, q, qd, target, tcp, force, mode: DriverMode, robot_mode: int, safety_mode: int,
                    runtime_state: int, speed_scaling: float, program_running: bool) -> None:
        index = int(self._header[_WRITTEN])
        record = self._ring[index % RING]
        record[F_SEQ] = -1.0
        record[F_T] = t
        record[F_Q:F_Q + N_JOINTS] = q
        record[F_QD:F_QD + N_JOINTS] = qd
        record[F_TARGET:F_TARGET + N_JOINTS] = target
        record[F_TCP:F_TCP + 6] = tcp
        record[F_FORCE:F_FORCE + 6] = force
        record[F_MODE] = int(mode)
        record[F_ROBOT_MODE] = robot_mode
        record[F_SAFETY_MODE] = safety_mode
        record[F_RUNTIME] = runtime_state
        record[F_SPEED] = speed_scaling
        record[F_PROGRAM] = 1.0 if program_running else 0.0
        record[F_END] = index
        record[F_SEQ] = index
        self._header[_WRITTEN] = index + 1

    def write_text(self, text: str) -> None:
        """The current fault's explanation (read when a cycle reports FAULT)."""
        data = text.encode()[:TEXT_BYTES]
        seq = self._header[_TEXT_SEQ] + 1
        self._header[_TEXT_SEQ] = -1.0
        raw = np.zeros(TEXT_BYTES, dtype=np.uint8)
        raw[:len(data)] = np.frombuffer(data, dtype=np.uint8)
        self._text[:] = raw.view(np.float64)
        self._header[_TEXT_LEN] = len(data)
        self._header[_TEXT_SEQ] = seq

    def read_text(self) -> str:
        for _ in range(3):
            seq = self._header[_TEXT_SEQ]
            raw = self._text.copy().view(np.uint8)[:int(self._header[_TEXT_LEN])]
            if seq >= 0 and self._header[_TEXT_SEQ] == seq:
                return raw.tobytes().decode(errors="replace")
        return ""

    @property
    def written(self) -> int:
        return int(self._header[_WRITTEN])

    def read_cycles(self, limit: int = RING) -> tuple[list[Cycle], int]:
        """Cycles written since the last call (oldest first) and how many were lost to the ring."""
        written = self.written
        lost = 0
        if written - self._read > min(limit, RING - 16):
            skip_to = written - min(limit, RING - 16)
            lost = skip_to - self._read
            self._read = skip_to
        out = []
        while self._read < written:
            record = self._ring[self._read % RING].copy()
            if record[F_SEQ] != self._read or record[F_END] != self._read:
                lost += 1  # overwritten while we copied it
            else:
                out.append(_cycle(record))
            self._read += 1
        return out, lost


def _cycle(record: np.ndarray) -> Cycle:
    return Cycle(int(record[F_SEQ]), float(record[F_T]), record[F_Q:F_Q + N_JOINTS], record[F_QD:F_QD + N_JOINTS],
                 record[F_TARGET:F_TARGET + N_JOINTS], record[F_TCP:F_TCP + 6], record[F_FORCE:F_FORCE + 6],
                 DriverMode(int(record[F_MODE])), int(record[F_ROBOT_MODE]), int(record[F_SAFETY_MODE]),
                 int(record[F_RUNTIME]), float(record[F_SPEED]), bool(record[F_PROGRAM]))
