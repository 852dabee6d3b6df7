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

    import time

    from kinteach_gui.ui.app import AppController, LaunchOptions, create_application, default_link, take_screenshot
    from kinteach_gui.ui.error_notifier import ErrorNotifier
    from kinteach_gui.ui.settings import open_settings

    app = create_application()
    notifier = ErrorNotifier()
    engine = default_link()
    engine.require_heartbeat = False  # nothing moves here, and the demo drives the event loop itself
    controller = AppController(open_settings(), engine, notifier)
    controller.show_first_screen(LaunchOptions(workspace=args.out / "workspace"))
    screen = controller.connect_screen
    screen.resize(820, 620)

    def settle(seconds: float = 0.0, until=lambda: True) -> None:
        deadline = time.monotonic() + max(seconds, 30.0 if seconds == 0.0 else seconds)
        while time.monotonic() < deadline:
            app.processEvents()
            if until() and seconds == 0.0:
                break
            time.sleep(0.01)
        for _ in range(5):
            app.processEvents()

    def shoot(widget, name: str) -> None:
        take_screenshot(widget, args.out / name)
        print(args.out / name)

    try:
        screen.set_choices(backend="ur-rtde", host="192.168.1.300")
        settle()
        shoot(screen, "02-connect-ur-rtde-bad-address.png")
        screen.set_choices(robot="ur5e", backend="sim")
        settle()
        shoot(screen, "01-connect-simulation.png")
        screen.request_connect()
        settle(until=screen.start_button.isEnabled)
        shoot(screen, "03-connected.png")
        screen.start_button.click()
        settle()
        controller.main_window.resize(1100, 700)
        settle()
        shoot(controller.main_window, "04-main-window.png")
        controller.main_window.close()
        app.processEvents()
    finally:
        engine.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
