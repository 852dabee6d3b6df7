"""A client of the UR dashboard server (port 29999): one text line out, one line back.

KinTeach uses it for the checks before connecting (is this a UR controller, remote control,
model, safety and power) and for recovery (stop the program, unlock a protective stop).
"""

from __future__ import annotations

import re
import socket
import threading
import time

from kinteach_gui.core.errors import RobotConnectionError

PORT = 29999
GREETING = "Connected: Universal Robots Dashboard Server"


def unresolved(host: str, exc: socket.gaierror) -> RobotConnectionError:
    return RobotConnectionError(f"the robot address {host!r} could not be resolved ({exc.strerror}); "
                                "check the host name or use the robot's IP address")


def check_resolves(host: str, timeout_s: float, cancel: threading.Event | None = None) -> None:
    """Raise `RobotConnectionError` at once when ``host`` does not resolve.

    Done before the driver process is started, so the message does not depend on how fast a
    busy machine starts a process. A lookup still running after ``timeout_s`` [s], or when
    ``cancel`` is set, is left to the driver (its own steps are timed); getaddrinfo cannot be
    cancelled, so it runs in a daemon thread.
    """
    failure: list[socket.gaierror] = []

    def lookup() -> None:
        try:
            socket.getaddrinfo(host, PORT)
        except socket.gaierror as exc:
            failure.append(exc)
        except OSError:
            pass  # the connection itself will say what is wrong

    thread = threading.Thread(target=lookup, name="kinteach-ur-resolve", daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout_s
    while thread.is_alive() and time.monotonic() < deadline and not (cancel is not None and cancel.is_set()):
        thread.join(0.05)
    if failure:
        raise unresolved(host, failure[0])


class DashboardClient:
    """Parameters
    ----------
    host : str
    timeout_s : float
        For connecting and for each answer [s].
    """

    def __init__(self, host: str, timeout_s: float = 2.0, port: int = PORT) -> None:
        self.host = host
        self.port = port
        self.timeout_s = timeout_s
        self._sock: socket.socket | None = None
        self._file = None

    def connect(self) -> None:
        """Connect and read the greeting; raises `RobotConnectionError` naming the cause."""
        where = f"{self.host}:{self.port}"
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except socket.gaierror as exc:
            raise unresolved(self.host, exc) from None
        except ConnectionRefusedError:
            raise RobotConnectionError(f"nothing answers on {where} (connection refused): is the robot switched on, "
                                       "and is this the robot's address?") from None
        except TimeoutError:
            raise RobotConnectionError(f"{where} is unreachable: no answer within {self.timeout_s:g} s "
                                       "(check the cable, the IP address and the subnet)") from None
        except OSError as exc:
            raise RobotConnectionError(f"{where} is unreachable ({exc.strerror})") from None
        self._file = self._sock.makefile("rb")
        try:
            greeting = self._readline()
        except RobotConnectionError:
            self.close()
            raise RobotConnectionError(f"{where} accepted the connection but sent no dashboard greeting within "
                                       f"{self.timeout_s:g} s: it is not a Universal Robots controller, or it is "
                                       "still starting") from None
        if not greeting.startswith(GREETING):
            self.close()
            shown = greeting[:60] or "nothing"
            raise RobotConnectionError(f"{where} is not a Universal Robots controller: its dashboard server should "
                                       f"greet with {GREETING!r}, it sent {shown!r}")

    def _readline(self) -> str:
        try:
            line = self._file.readline(4096)
        except TimeoutError:
            raise RobotConnectionError(f"the dashboard server at {self.host} did not answer within "
                                       f"{self.timeout_s:g} s") from None
        except OSError as exc:
            raise RobotConnectionError(f"the dashboard connection to {self.host} failed ({exc})") from None
        return line.decode(errors="replace").strip()

    def ask(self, command: str) -> str:
        """Send one command and return the answer line."""
        if self._sock is None:
            self.connect()
        try:
            self._sock.sendall(command.encode() + b"\n")
        except OSError as exc:
            self.close()
            raise RobotConnectionError(f"the dashboard connection to {self.host} failed ({exc})") from None
        return self._readline()

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            finally:
                self._sock = None
                self._file = None

    # ------------------------------------------------------------- queries
    def polyscope_version(self) -> tuple[int, ...]:
        answer = self.ask("PolyscopeVersion")
        match = re.search(r"(\d+)\.(\d+)\.(\d+)", answer)
        if match is None:
            raise RobotConnectionError(f"the controller's PolyScope version could not be read (it answered {answer!r})")
        return tuple(int(g) for g in match.groups())

    def remote_control(self) -> bool | None:
        """True/False on PolyScope ≥ 5.6; None where the controller has no remote-control setting."""
        answer = self.ask("is in remote control").lower()
        if answer in ("true", "false"):
            return answer == "true"
        return None

    def value(self, command: str) -> str:
        """The part after ``Label:`` of an answer such as ``Safetystatus: NORMAL``."""
        answer = self.ask(command)
        return answer.split(":", 1)[1].strip() if ":" in answer else answer
