"""``kinteach``: the desktop application (docs/command-line.md).

Arguments are parsed before Qt is imported so that ``--help``, ``--version`` and a missing
display are answered in words instead of a Qt abort.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path

from kinteach_gui import __version__
from kinteach_gui.backends.catalog import BACKEND_IDS
from kinteach_gui.robot.catalog import ROBOT_IDS

NO_DISPLAY_HELP = """\
kinteach: no display found (neither DISPLAY nor WAYLAND_DISPLAY is set).
KinTeach is a desktop application and needs a screen. Without one you can:
  - run it on a virtual X server:   xvfb-run -a kinteach   (Debian/Ubuntu: apt-get install xvfb)
  - check it without any screen:    QT_QPA_PLATFORM=offscreen kinteach --smoke --screenshot shot.png
  - use the command line instead:   kinteach-cli --help
"""

DEFAULT_SMOKE_SECONDS = 1.0


def _smoke_seconds(text: str) -> float:
    try:
        seconds = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(seconds) or seconds < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number of seconds, got {text!r}")
    return seconds


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kinteach",
        description="KinTeach: teach a collaborative robot by demonstration.",
        epilog="With both --robot and --backend the connect screen is skipped and KinTeach connects at once.",
    )
    parser.add_argument("--version", action="version", version=f"kinteach {__version__}")
    parser.add_argument("--robot", choices=ROBOT_IDS, help="robot model")
    parser.add_argument("--backend", choices=BACKEND_IDS, help="robot backend (default: sim, the simulation)")
    parser.add_argument("--host", help="robot address (IPv4 or host name) for real-robot backends")
    parser.add_argument("--workspace", type=Path, metavar="DIR", help="workspace folder")
    parser.add_argument("--scene", type=Path, metavar="SCENE.yaml", help="scene file (default: the built-in scene)")
    parser.add_argument(
        "--smoke",
        nargs="?",
        const=DEFAULT_SMOKE_SECONDS,
        type=_smoke_seconds,
        metavar="SECONDS",
        help=f"self-test: check the installed components, show the first screen for SECONDS "
        f"(default {DEFAULT_SMOKE_SECONDS:g}), save --screenshot, quit; exit 0 when all is well",
    )
    parser.add_argument("--screenshot", type=Path, metavar="PATH", help="with --smoke: save the first screen as PNG")
    return parser


def has_display(environ: Mapping[str, str] = os.environ, platform: str = sys.platform) -> bool:
    """Whether Qt can open windows: a display server, or a platform plugin chosen explicitly."""
    if not platform.startswith("linux"):
        return True
    return any(environ.get(name) for name in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"))


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.screenshot is not None and args.smoke is None:
        parser.error("--screenshot is only used with --smoke")
    if not has_display():
        sys.stderr.write(NO_DISPLAY_HELP)
        return 2

    from kinteach_gui.ui.app import LaunchOptions, run

    return run(
        LaunchOptions(
            robot=args.robot,
            backend=args.backend,
            host=args.host,
            workspace=args.workspace,
            scene=args.scene,
            smoke_seconds=args.smoke,
            screenshot=args.screenshot,
        )
    )


if __name__ == "__main__":
    sys.exit(main())
