"""The loopback UR controller in a process of its own, driven through a pipe.

ur-rtde holds the GIL while it connects; an emulator in the same process could not answer
it. Tests and `kinteach-cli ur-emulator` use this class.
"""

from __future__ import annotations

import multiprocessing

from kinteach_gui.core.errors import RobotConnectionError


def _serve(robot: str, unlock_delay_s: float, lockstep: bool, scene_path: str | None, pipe) -> None:
    from kinteach_gui.backends.ur.emulator import URControllerEmulator
    from kinteach_gui.backends.ur.priority import raise_priority
    from kinteach_gui.core.errors import KinTeachError
    from kinteach_gui.robot.scene import load_scene

    raise_priority()
    try:
        scene = None if scene_path is None else load_scene(scene_path)
    except KinTeachError as exc:
        pipe.send(("failed", str(exc)))
        return
    emulator = URControllerEmulator(robot, unlock_delay_s=unlock_delay_s, lockstep=lockstep, scene=scene)
    try:
        emulator.start()
    except RobotConnectionError as exc:
        pipe.send(("failed", str(exc)))
        return
    pipe.send(("ready", emulator.profile.rate_hz))
    try:
        while True:
            try:
                request, *args = pipe.recv()
            except EOFError:
                return
            if request == "stop":
                return
            try:
                if request == "inject":
                    emulator.inject(*args)
                    pipe.send(("ok", None))
                elif request == "demo":
                    emulator.start_demo(*args)
                    pipe.send(("ok", None))
                elif request == "push":
                    emulator.push(*args)
                    pipe.send(("ok", None))
                elif request == "status":
                    pipe.send(("ok", emulator.status()))
                else:
                    pipe.send(("error", f"unknown request {request!r}; valid: inject, demo, push, status, stop"))
            except Exception as exc:  # answer the caller instead of dying: it decides what to do
                pipe.send(("error", str(exc)))
    finally:
        emulator.stop()


class EmulatorProcess:
    """Start with `start`; `inject`, `demo`, `push`, `status` while it runs; `stop` (or a ``with`` block) ends it."""

    def __init__(self, robot: str, unlock_delay_s: float = 5.0, lockstep: bool = False, scene_path=None) -> None:
        self.robot = robot
        self.unlock_delay_s = unlock_delay_s
        self.lockstep = lockstep
        self.scene_path = None if scene_path is None else str(scene_path)
        self._process = None
        self.rate_hz = 0.0

    def start(self, timeout_s: float = 20.0) -> EmulatorProcess:
        """Raises `RobotConnectionError` if a UR port is busy or the emulator does not come up."""
        context = multiprocessing.get_context("spawn")
        self._pipe, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(self.robot, self.unlock_delay_s, self.lockstep, self.scene_path, child), daemon=True,
                                        name="kinteach-ur-emulator")
        self._process.start()
        child.close()
        if not self._pipe.poll(timeout_s):
            self.stop()
            raise RobotConnectionError(f"the UR emulator did not start within {timeout_s:g} s")
        kind, value = self._pipe.recv()
        if kind == "failed":
            self.stop()
            raise RobotConnectionError(value)
        self.rate_hz = value
        return self

    def _ask(self, *request):
        self._pipe.send(request)
        if not self._pipe.poll(10.0):
            raise RobotConnectionError("the UR emulator did not answer within 10 s")
        kind, value = self._pipe.recv()
        if kind != "ok":
            raise RobotConnectionError(f"the UR emulator refused {request[0]}: {value}")
        return value

    def inject(self, fault: str, seconds: float = 3.0) -> None:
        self._ask("inject", fault, seconds)

    def demo(self, name: str, seconds: float, seed: int = 0) -> None:
        self._ask("demo", name, seconds, seed)

    def push(self, force, seconds: float) -> None:
        self._ask("push", [float(v) for v in force], float(seconds))

    def status(self) -> dict:
        return self._ask("status")

    def stop(self) -> None:
        if self._process is None:
            return
        try:
            self._pipe.send(("stop",))
        except OSError:
            pass
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(2.0)
        self._pipe.close()
        self._process = None

    def __enter__(self) -> EmulatorProcess:
        return self.start() if self._process is None else self

    def __exit__(self, *exc) -> None:
        self.stop()
