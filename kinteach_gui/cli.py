"""``kinteach-cli``: KinTeach for scripts and batch work (SPEC §9).

Exit codes: 0 ok, 1 a check or validation said no, 2 bad input or usage, 3 robot or
connection failure. Every `KinTeachError` carries its exit code; anything else is a defect
and propagates with its traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from kinteach_gui import __version__
from kinteach_gui.commands import check
from kinteach_gui.core.errors import KinTeachError

#: A subcommand: adds its arguments to its parser and returns the function that runs it.
Subcommand = Callable[[argparse.ArgumentParser], Callable[[argparse.Namespace], int]]

#: name → (one-line help, subcommand), in the order --help lists them.
SUBCOMMANDS: dict[str, tuple[str, Subcommand]] = {
    "check": (check.SUMMARY, check.add_arguments),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kinteach-cli",
        description="KinTeach on the command line: inspect, import, learn, plan, check and execute "
        "robot motions taught by demonstration.",
        epilog="Exit codes: 0 ok, 1 check/validation failed, 2 bad input or usage, 3 robot/connection failure.",
    )
    parser.add_argument("--version", action="version", version=f"kinteach-cli {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name, (summary, subcommand) in SUBCOMMANDS.items():
        sub = commands.add_parser(name, help=summary, description=summary)
        sub.set_defaults(run=subcommand(sub))
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_usage(sys.stderr)
        names = ", ".join(SUBCOMMANDS) or "none yet"
        sys.stderr.write(f"kinteach-cli: a command is required (available: {names}); see kinteach-cli --help\n")
        return 2
    try:
        return int(args.run(args))
    except KinTeachError as exc:
        sys.stderr.write(f"kinteach-cli {args.command}: {exc}\n")
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
