"""``make demo``: run the application headless and save a screenshot of every screen it offers.

Usage: ``python -m kinteach_gui.ui.demo [--out demo-output]``. Exits 0 when every screenshot
was written. Settings go to a scratch file inside the output folder, never the user's.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kinteach_gui.ui.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("demo-output"), help="folder for the PNG files")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from kinteach_gui.ui.settings import SETTINGS_ENV

    os.environ[SETTINGS_ENV] = str(args.out / "demo-settings.ini")

    from kinteach_gui.ui.app import AppController, LaunchOptions, create_application, take_screenshot
    from kinteach_gui.ui.error_notifier import ErrorNotifier
    from kinteach_gui.ui.settings import open_settings

    app = create_application()
    notifier = ErrorNotifier()
    controller = AppController(open_settings(), None, notifier)
    controller.show_first_screen(LaunchOptions(workspace=Path("~/KinTeach workspace")))
    screen = controller.connect_screen
    screen.resize(820, 620)

    shots: list[tuple[str, object]] = [
        ("01-connect-simulation.png", lambda: None),
        ("02-connect-ur-rtde-bad-address.png", lambda: screen.set_choices(backend="ur-rtde", host="192.168.1.300")),
    ]
    for name, prepare in shots:
        prepare()
        for _ in range(5):
            app.processEvents()
        take_screenshot(screen, args.out / name)
        print(args.out / name)
    screen.close()
    app.processEvents()
    return 0


if __name__ == "__main__":
    sys.exit(main())
