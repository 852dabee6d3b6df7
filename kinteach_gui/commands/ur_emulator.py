"""``kinteach-cli ur-emulator --robot R``: a loopback Universal Robots controller on 127.0.0.1.

Connect KinTeach to it with ``kinteach --backend ur-rtde --host 127.0.0.1`` (or the connect
screen). While it runs, type a fault name, ``demo NAME SECONDS`` (a simulated hand guides the
arm, which follows in freedrive), ``push FX FY FZ SECONDS`` (the hand leans on the tool: an
e-Series's sensor feels it), ``status`` or ``quit``. It stops at ``quit``, Ctrl+C or
SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import stat
import sys
import threading
from pathlib import Path

from kinteach_gui.backends.operator import DEMOS
from kinteach_gui.backends.ur.emulator import UNLOCK_DELAY_S, Fault, URControllerEmulator
from kinteach_gui.backends.ur.priority import raise_priority
from kinteach_gui.core.errors import InputError
from kinteach_gui.robot.scene import load_scene

ROBOTS = ("ur3", "ur5", "ur10", "ur5e")


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("--robot", required=True, choices=ROBOTS, help="the UR robot it pretends to be")
    parser.add_argument("--unlock-delay", type=float, default=UNLOCK_DELAY_S, metavar="S",
                        help=f"a protective stop can be unlocked this long after it (default {UNLOCK_DELAY_S:g} s, "
                             "as on a real controller)")
    parser.add_argument("--scene", type=Path, metavar="SCENE.yaml",
                        help="the cell the simulated arm works in: its tool, obstacles and contact surface (default: "
                             "the table and no tool)")
    parser.add_argument("--lockstep", action="store_true",
                        help="hold each controller cycle until the driver has answered the last one, so that a "
                             "loaded machine does not make cycles late (for tests; a real controller never waits)")
    return run


def run(args: argparse.Namespace) -> int:
    if not (0.0 <= args.unlock_delay <= 60.0):
        raise InputError(f"--unlock-delay must be between 0 and 60 s, got {args.unlock_delay}")
    scene = None if args.scene is None else load_scene(args.scene)
    raise_priority()
    emulator = URControllerEmulator(args.robot, unlock_delay_s=args.unlock_delay, lockstep=args.lockstep, scene=scene)
    emulator.start()
    done = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: done.set())
    p = emulator.profile
    print(f"UR emulator: {p.model} ({p.series}, PolyScope {p.polyscope}, {p.rate_hz:g} Hz) on 127.0.0.1 — dashboard "
          f"{emulator.ports[0]}, script {emulator.ports[1]}, RTDE {emulator.ports[2]}", flush=True)
    print(f"commands: {', '.join(f.value for f in Fault)}, demo NAME SECONDS ({', '.join(DEMOS)}), "
          "push FX FY FZ SECONDS, status, quit",
          flush=True)
    threading.Thread(target=_read_commands, args=(emulator, done), daemon=True).start()
    try:
        done.wait()
    finally:
        emulator.stop()
    print("UR emulator stopped", flush=True)
    return 0


def _read_commands(emulator: URControllerEmulator, done: threading.Event) -> None:
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        try:
            if words[0] == "quit":
                done.set()
                return
            if words[0] == "status":
                status = emulator.status()
                status.pop("log")
                print(json.dumps(status), flush=True)
            elif words[0] == "push":
                if len(words) != 5:
                    raise InputError("expected 'push FX FY FZ SECONDS' (a force on the tool [N, world frame] for a "
                                     "number of seconds)")
                emulator.push([float(w) for w in words[1:4]], float(words[4]))
                print("pushing on the tool", flush=True)
            elif words[0] == "demo":
                if len(words) != 3:
                    raise InputError(f"expected 'demo NAME SECONDS' with NAME one of {', '.join(DEMOS)}")
                emulator.start_demo(words[1], float(words[2]))
                print(f"demo {words[1]} started", flush=True)
            else:
                emulator.inject(words[0], float(words[1]) if len(words) > 1 else 3.0)
                print(f"{words[0]} injected", flush=True)
        except (InputError, ValueError) as exc:
            print(f"error: {exc}", flush=True)
    if stat.S_ISFIFO(os.fstat(sys.stdin.fileno()).st_mode):
        done.set()  # the program that piped commands in has gone: so does the emulator, freeing the ports
    # otherwise stdin was a file or /dev/null (started in the background): serve until a signal
