"""``kinteach-cli``: KinTeach for scripts and batch work (docs/command-line.md).

Exit codes: 0 ok, 1 a check or validation said no, 2 bad input or usage, 3 robot or
connection failure. Every `KinTeachError` carries its exit code; anything else is a defect
and propagates with its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable

from kinteach_gui import __version__
from kinteach_gui.core.errors import KinTeachError

#: A subcommand: adds its arguments to its parser and returns the function that runs it.
Subcommand = Callable[[argparse.ArgumentParser], Callable[[argparse.Namespace], int]]


def _lazy(module: str) -> Callable[[], Subcommand]:
    """Import a command module only when its command runs: `--version` must not load Pinocchio."""
    return lambda: importlib.import_module(module).add_arguments


#: name → (one-line help, loader of the subcommand), in the order --help lists them.
SUBCOMMANDS: dict[str, tuple[str, Callable[[], Subcommand]]] = {
    "info": ("summary of a bag, recording CSV, motion, plan or scene file", _lazy("kinteach_gui.commands.info")),
    "import": (
        "import a ROS 1/ROS 2 bag, CSV or thesis motion YAML into the workspace",
        _lazy("kinteach_gui.commands.import_file"),
    ),
    "learn": ("learn a movement primitive (joint, Cartesian, ROS-DMP, reversible) from a recording",
              _lazy("kinteach_gui.commands.learn")),
    "plan": ("plan a joint trajectory (CSV) from a motion for a start, goal and duration", _lazy("kinteach_gui.commands.plan")),
    "record": ("record a scripted demonstration in simulation (unpaced)", _lazy("kinteach_gui.commands.record")),
    "execute": ("check a plan and run it on the simulation (or a robot)", _lazy("kinteach_gui.commands.execute")),
    "refine": ("refine a motion by pushing, on the simulation with a scripted person; saves a new version",
               _lazy("kinteach_gui.commands.refine")),
    "accounts": ("list, add, remove accounts, change their password or role (operator, programmer, safety_admin)",
                 _lazy("kinteach_gui.commands.accounts")),
    "ur-emulator": ("serve a loopback Universal Robots controller (dashboard, script, RTDE) on 127.0.0.1",
                    _lazy("kinteach_gui.commands.ur_emulator")),
    "check": (
        "check a plan: limits, workspace, self- and scene collision at and between samples",
        _lazy("kinteach_gui.commands.check"),
    ),
}


def build_parser(selected: str | None = None) -> argparse.ArgumentParser:
    """The parser; only the ``selected`` command's arguments are loaded."""
    parser = argparse.ArgumentParser(
        prog="kinteach-cli",
        description="KinTeach on the command line: inspect, import, learn, plan, check and execute "
        "robot motions taught by demonstration.",
        epilog="Exit codes: 0 ok, 1 check/validation failed, 2 bad input or usage, 3 robot/connection failure.",
    )
    parser.add_argument("--version", action="version", version=f"kinteach-cli {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name, (summary, load) in SUBCOMMANDS.items():
        sub = commands.add_parser(name, help=summary, description=summary)
        if name == selected:
            sub.set_defaults(run=load()(sub))
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(next((a for a in argv if not a.startswith("-")), None))
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_usage(sys.stderr)
        names = ", ".join(SUBCOMMANDS) or "none yet"
        sys.stderr.write(f"kinteach-cli: a command is required (available: {names}); see kinteach-cli --help\n")
        return 2
    from kinteach_gui.core.logs import configure_logging
    from kinteach_gui.storage.locations import log_dir

    configure_logging(log_dir(), console=False)  # stderr is for the one-line messages; details go to the log
    try:
        code = int(args.run(args))
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # the reader went away (`kinteach-cli info X | head -1`): nothing more to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KinTeachError as exc:
        sys.stderr.write(f"kinteach-cli {args.command}: {exc}\n")
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
