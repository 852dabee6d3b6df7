"""The shared memory between the app and the UR driver process.

One block of float64: a header, the streamed reference (joint, or Cartesian: `CartesianReference`), STOP and the
freedrive request
(app → driver), a fault text (driver → app) and a ring of measured cycles (driver → app). No locks: each side writes only
its own fields, and a reader detects a torn copy by sequence numbers written before and
after the data (x86 writes aligned 8-byte words atomically).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

RING = 8192  # cycles kept: 16 s at 500 Hz, 65 s at 125 Hz
TEXT_BYTES = 512


class DriverMode(enum.IntEnum):
    HOLD = 0
    FREEDRIVE = 1
    TRACKING = 2
    FAULT = 3


_TEXT_WORDS = TEXT_BYTES // 8


@dataclass(frozen=True, slots=True)
class CartesianReference:
    """A Cartesian impedance reference as the driver uses it: everything in the robot's base frame, for the TCP the
    driver has set on the controller.

    Attributes
    ----------
    pose : (7,) array
        base_T_tcp wanted: x, y, z [m], qw, qx, qy, qz.
    stiffness : (6,) array [N/m ×3, N m/rad ×3]
        Along the axes of ``base_R_frame``.
    base_R_frame : (3, 3) array
    damping_ratio : float
    force_axis : int
        0, 1, 2: that axis of ``base_R_frame`` is force-controlled by the robot (force mode); −1: none.
    force : float [N]
        What the tool exerts on the environment along ``+force_axis``.
    max_speed : float [m/s]
        The speed limit along the force axis.
    """

    pose: np.ndarray
    stiffness: np.ndarray
    base_R_frame: np.ndarray
    damping_ratio: float
    force_axis: int
    force: float
    max_speed: float

    def words(self) -> np.ndarray:
        return np.concatenate([self.pose, self.stiffness, self.base_R_frame.ravel(),
                               [self.damping_ratio, self.force_axis, self.force, self.max_speed]])

    @staticmethod
    def of_words(words: np.ndarray) -> CartesianReference:
        return CartesianReference(words[:7].copy(), words[7:13].copy(), words[13:22].reshape(3, 3).copy(),
                                  float(words[22]), int(words[23]), float(words[24]), float(words[25]))


CARTESIAN_WORDS = 26


class _Layout:
    """Word offsets of the header and of one cycle record, for ``n`` joints."""

    def __init__(self, n: int) -> None:
        self.n = n
        # header: cycles written, reference (seq, q, qd), stop (count, last cancelled reference), fault text (seq, length),
        # freedrive request (seq, on, STOPs before it)
        self.written, self.ref_seq, self.ref_q = 0, 1, 2
        self.ref_qd = self.ref_q + n
        # Cartesian reference: kind (0 joint, 1 Cartesian), then `CartesianReference`'s fields
        self.ref_kind = self.ref_qd + n
        self.ref_cart = self.ref_kind + 1
        self.stop_count = self.ref_cart + CARTESIAN_WORDS
        self.stop_ref, self.text_seq, self.text_len = self.stop_count + 1, self.stop_count + 2, self.stop_count + 3
        self.drive_seq, self.drive_on, self.drive_stops = self.text_len + 1, self.text_len + 2, self.text_len + 3
        self.header = self.drive_stops + 1
        # record: seq, t, q, qd, target q, TCP (6), force (6), modes..., end seq
        self.seq, self.t, self.q = 0, 1, 2
        self.qd, self.target = self.q + n, self.q + 2 * n
        self.tcp = self.q + 3 * n
        self.force = self.tcp + 6
        self.mode = self.force + 6
        self.robot_mode, self.safety_mode, self.runtime, self.speed, self.program = (self.mode + k for k in range(1, 6))
        self.end = self.program + 1
        self.record = self.end + 1

    def words(self) -> int:
        return 1 + self.header + _TEXT_WORDS + RING * self.record


@dataclass(frozen=True, slots=True)
class Cycle:
    """One measured control cycle as the driver saw it.

    Attributes
    ----------
    index : int, the cycle counter since connect
    t : float [s], the controller's time stamp
    q, qd, target : (n_joints,) arrays [rad, rad/s, rad]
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
    """The block, created by the app (``create=True``, with ``n_joints``) and opened by name in the
    driver, which learns the number of joints from the block's first word."""

    def __init__(self, name: str | None = None, create: bool = False, n_joints: int = 6) -> None:
        if create:
            layout = _Layout(n_joints)
            self._shm = shared_memory.SharedMemory(create=True, size=layout.words() * 8)
        else:
            self._shm = shared_memory.SharedMemory(name=name)
            layout = _Layout(int(np.ndarray((1,), dtype=np.float64, buffer=self._shm.buf)[0]))
        self.name = self._shm.name
        self.n_joints = layout.n
        self._l = layout
        words = np.ndarray((layout.words(),), dtype=np.float64, buffer=self._shm.buf)
        if create:
            words[:] = 0.0
            words[0] = n_joints
        self._header = words[1:1 + layout.header]
        self._text = words[1 + layout.header:1 + layout.header + _TEXT_WORDS]
        self._ring = words[1 + layout.header + _TEXT_WORDS:].reshape(RING, layout.record)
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
        seq = int(self._header[self._l.ref_seq]) + 1
        self._header[self._l.ref_seq] = -1.0  # being written
        self._header[self._l.ref_q:self._l.ref_q + self.n_joints] = q
        self._header[self._l.ref_qd:self._l.ref_qd + self.n_joints] = qd
        self._header[self._l.ref_kind] = 0.0
        self._header[self._l.ref_seq] = seq
        return seq

    def write_cartesian(self, reference: CartesianReference) -> int:
        """Publish the next reference as a Cartesian one; returns its sequence number (shared with joint references:
        a STOP cancels either)."""
        seq = int(self._header[self._l.ref_seq]) + 1
        self._header[self._l.ref_seq] = -1.0
        self._header[self._l.ref_cart:self._l.ref_cart + CARTESIAN_WORDS] = reference.words()
        self._header[self._l.ref_kind] = 1.0
        self._header[self._l.ref_seq] = seq
        return seq

    def request_stop(self) -> None:
        """Stop now: the driver holds and ignores every reference published before this call."""
        self._header[self._l.stop_ref] = self._header[self._l.ref_seq]
        self._header[self._l.stop_count] += 1

    def read_stop(self) -> tuple[int, int]:
        """(stop requests so far, the last reference they cancel)."""
        return int(self._header[self._l.stop_count]), int(self._header[self._l.stop_ref])

    def request_freedrive(self, enabled: bool) -> int:
        """Ask for freedrive on or off; returns the request's sequence number. It carries the STOPs requested so far,
        and the driver drops it if a later STOP has reached it first. Only the newest request counts."""
        seq = int(self._header[self._l.drive_seq]) + 1
        self._header[self._l.drive_seq] = -1.0  # being written
        self._header[self._l.drive_on] = 1.0 if enabled else 0.0
        self._header[self._l.drive_stops] = self._header[self._l.stop_count]
        self._header[self._l.drive_seq] = seq
        return seq

    def read_freedrive(self) -> tuple[int, bool, int] | None:
        """(seq, on, STOPs requested before it) of the newest freedrive request (seq 0: none yet), or None while it
        is being written."""
        seq = self._header[self._l.drive_seq]
        on, stops = self._header[self._l.drive_on], self._header[self._l.drive_stops]
        if seq < 0 or self._header[self._l.drive_seq] != seq:
            return None
        return int(seq), bool(on), int(stops)

    def read_reference(self) -> tuple[int, np.ndarray, np.ndarray] | tuple[int, CartesianReference] | None:
        """(seq, q, qd) or (seq, `CartesianReference`) of the latest reference, or None while it is being written."""
        seq = self._header[self._l.ref_seq]
        kind = self._header[self._l.ref_kind]
        if kind == 1.0:
            cartesian = CartesianReference.of_words(self._header[self._l.ref_cart:self._l.ref_cart + CARTESIAN_WORDS])
        else:
            q = self._header[self._l.ref_q:self._l.ref_q + self.n_joints].copy()
            qd = self._header[self._l.ref_qd:self._l.ref_qd + self.n_joints].copy()
        if seq < 0 or self._header[self._l.ref_seq] != seq:
            return None
        return (int(seq), cartesian) if kind == 1.0 else (int(seq), q, qd)

    # ------------------------------------------------------- driver → app
    def write_cycle(self, t: float, q, qd, target, tcp, force, mode: DriverMode, robot_mode: int, safety_mode: int,
                    runtime_state: int, speed_scaling: float, program_running: bool) -> None:
        lay = self._l
        index = int(self._header[lay.written])
        record = self._ring[index % RING]
        record[lay.seq] = -1.0
        record[lay.t] = t
        record[lay.q:lay.q + lay.n] = q
        record[lay.qd:lay.qd + lay.n] = qd
        record[lay.target:lay.target + lay.n] = target
        record[lay.tcp:lay.tcp + 6] = tcp
        record[lay.force:lay.force + 6] = force
        record[lay.mode] = int(mode)
        record[lay.robot_mode] = robot_mode
        record[lay.safety_mode] = safety_mode
        record[lay.runtime] = runtime_state
        record[lay.speed] = speed_scaling
        record[lay.program] = 1.0 if program_running else 0.0
        record[lay.end] = index
        record[lay.seq] = index
        self._header[self._l.written] = index + 1

    def write_text(self, text: str) -> None:
        """The current fault's explanation (read when a cycle reports FAULT)."""
        data = text.encode()[:TEXT_BYTES]
        seq = self._header[self._l.text_seq] + 1
        self._header[self._l.text_seq] = -1.0
        raw = np.zeros(TEXT_BYTES, dtype=np.uint8)
        raw[:len(data)] = np.frombuffer(data, dtype=np.uint8)
        self._text[:] = raw.view(np.float64)
        self._header[self._l.text_len] = len(data)
        self._header[self._l.text_seq] = seq

    def read_text(self) -> str:
        for _ in range(3):
            seq = self._header[self._l.text_seq]
            raw = self._text.copy().view(np.uint8)[:int(self._header[self._l.text_len])]
            if seq >= 0 and self._header[self._l.text_seq] == seq:
                return raw.tobytes().decode(errors="replace")
        return ""

    @property
    def written(self) -> int:
        return int(self._header[self._l.written])

    @property
    def unread(self) -> int:
        """Cycles written that `read_cycles` has not returned yet, as many as the ring still holds."""
        return max(0, min(self.written - self._read, RING - 16))

    def read_cycles(self, limit: int = RING) -> tuple[list[Cycle], int]:
        """Cycles written since the last call (oldest first) and how many were lost to the ring."""
        written = self.written
        lost = 0
        if written - self._read > min(limit, RING - 16):
            skip_to = written - min(limit, RING - 16)
            lost = skip_to - self._read
            self._read = skip_to
        out = []
        lay = self._l
        while self._read < written:
            record = self._ring[self._read % RING].copy()
            if record[lay.seq] != self._read or record[lay.end] != self._read:
                lost += 1  # overwritten while we copied it
            else:
                out.append(_cycle(record, lay))
            self._read += 1
        return out, lost


def _cycle(record: np.ndarray, lay: _Layout) -> Cycle:
    return Cycle(int(record[lay.seq]), float(record[lay.t]), record[lay.q:lay.q + lay.n], record[lay.qd:lay.qd + lay.n],
                 record[lay.target:lay.target + lay.n], record[lay.tcp:lay.tcp + 6], record[lay.force:lay.force + 6],
                 DriverMode(int(record[lay.mode])), int(record[lay.robot_mode]), int(record[lay.safety_mode]),
                 int(record[lay.runtime]), float(record[lay.speed]), bool(record[lay.program]))
