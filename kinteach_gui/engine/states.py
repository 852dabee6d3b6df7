"""The engine's states and the one table of transitions between them.

Recording is not a state: it runs alongside freedrive, a scripted demonstration or an
execution (``EngineStatus.recording``). A transition missing from `TRANSITIONS` is refused
with a message that names the state and the actions it allows.
"""

from __future__ import annotations

import enum

from kinteach_gui.core.errors import EngineRefused


class EngineState(str, enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    IDLE = "idle"  # holding still, ready for anything
    FREEDRIVE = "freedrive"  # hand-guided (a person or the simulated operator moves the arm)
    EXECUTING = "executing"  # a certified motion is streamed
    STOPPING = "stopping"  # STOP was given; until the arm has come to rest
    FAULT = "fault"  # the robot or the engine stopped it; stays until acknowledged


class Action(str, enum.Enum):
    CONNECT = "connect"
    CONNECTED = "connected"
    CONNECT_FAILED = "connect failed"
    FREEDRIVE_ON = "freedrive on"
    FREEDRIVE_OFF = "freedrive off"
    RUN = "run a motion"
    RUN_ENDED = "end of the motion"
    STOP = "STOP"
    AT_REST = "at rest"
    FAULT = "fault"
    ACKNOWLEDGE = "acknowledge the fault"
    DISCONNECT = "disconnect"


S, A = EngineState, Action
_CONNECTED = (S.IDLE, S.FREEDRIVE, S.EXECUTING, S.STOPPING, S.FAULT)

TRANSITIONS: dict[tuple[EngineState, Action], EngineState] = {
    (S.DISCONNECTED, A.CONNECT): S.CONNECTING,
    (S.CONNECTING, A.CONNECTED): S.IDLE,
    (S.CONNECTING, A.CONNECT_FAILED): S.DISCONNECTED,
    (S.IDLE, A.FREEDRIVE_ON): S.FREEDRIVE,
    (S.FREEDRIVE, A.FREEDRIVE_ON): S.FREEDRIVE,
    (S.FREEDRIVE, A.FREEDRIVE_OFF): S.IDLE,
    (S.IDLE, A.FREEDRIVE_OFF): S.IDLE,
    (S.IDLE, A.RUN): S.EXECUTING,  # the later motions of a sequence (a plan after its approach) need no transition
    (S.EXECUTING, A.RUN_ENDED): S.IDLE,
    **{(state, A.STOP): S.STOPPING for state in (S.IDLE, S.FREEDRIVE, S.EXECUTING, S.STOPPING)},
    (S.FAULT, A.STOP): S.FAULT,
    (S.STOPPING, A.AT_REST): S.IDLE,
    **{(state, A.FAULT): S.FAULT for state in _CONNECTED},
    (S.FAULT, A.ACKNOWLEDGE): S.IDLE,
    **{(state, A.DISCONNECT): S.DISCONNECTED for state in (*_CONNECTED, S.CONNECTING)},
}

_WHY = {
    S.FAULT: "the robot is in a fault; acknowledge it first",
    S.STOPPING: "the robot is stopping; wait until it is at rest",
    S.EXECUTING: "a motion is running; wait for it to end or press STOP",
    S.FREEDRIVE: "freedrive is on; turn it off first",
    S.DISCONNECTED: "not connected; connect first",
    S.CONNECTING: "still connecting",
}


def allowed(state: EngineState) -> tuple[Action, ...]:
    return tuple(action for (source, action) in TRANSITIONS if source is state)


def next_state(state: EngineState, action: Action) -> EngineState:
    """The state after ``action``; raises `EngineRefused` saying why not and what is allowed."""
    try:
        return TRANSITIONS[(state, action)]
    except KeyError:
        why = _WHY.get(state, f"the engine is {state.value}")
        options = ", ".join(a.value for a in allowed(state))
        raise EngineRefused(f"cannot {action.value}: {why} (allowed now: {options})") from None
