"""Measure how late the GUI's event loop runs while the Record tab records at 500 Hz.

``python -m kinteach_gui.ui.latency SECONDS on|off`` prints one JSON list: the lateness [s]
of each tick of a 10 ms precise timer, with the Record tab's live plots on or off, while the
simulated operator's pick-and-place is recorded from the real-time simulation. The
``ui_latency`` bench group runs it (in a process of its own, so the bench stays Qt-free).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt, QTimer

from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.ui.app import AppController, create_application, default_link, start_heartbeat
from kinteach_gui.ui.error_notifier import ErrorNotifier
from kinteach_gui.ui.settings import SETTINGS_ENV, open_settings

TICK_S = 0.010


def measure(seconds: float, live_plots: bool, workspace: Path) -> np.ndarray:
    """Lateness of each tick [s] while a demonstration is recorded with the live plots on or off."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # read when the QApplication is created
    app = create_application()
    engine = default_link()
    heartbeat = start_heartbeat(engine, app)
    controller = AppController(open_settings(), engine, ErrorNotifier())
    try:
        engine.connect(ConnectionSettings("ur5e", "sim", workspace=workspace))
        controller.open_main_window(ConnectionSettings("ur5e", "sim", workspace=workspace))
        window = controller.main_window
        window.resize(1360, 860)
        record = controller.record_tab
        window.tabs.setCurrentWidget(record)
        record.live_plots = live_plots
        record.name_edit.setText(f"latency {'on' if live_plots else 'off'} {time.monotonic_ns()}")
        record.demo_seconds.setValue(seconds + 3.0)
        record.record_demo()
        ticks: list[float] = []
        timer = QTimer()
        timer.setTimerType(Qt.TimerType.PreciseTimer)
        timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
        deadline = time.monotonic() + 30
        while not engine.status.recording and time.monotonic() < deadline:
            app.processEvents()
        timer.start(int(TICK_S * 1000))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            app.processEvents()
            time.sleep(0.0005)  # the event loop's own wait, without busy-spinning the GIL away
        timer.stop()
        engine.stop()
        window.close()
        app.processEvents()
    finally:
        heartbeat.stop()
        engine.shutdown()
    return np.maximum(np.diff(np.array(ticks)) - TICK_S, 0.0)



def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2 or args[1] not in ("on", "off"):
        print("usage: python -m kinteach_gui.ui.latency SECONDS on|off", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as folder:
        os.environ[SETTINGS_ENV] = str(Path(folder) / "settings.ini")
        lateness = measure(float(args[0]), args[1] == "on", Path(folder) / "workspace")
    print(json.dumps([round(float(v), 6) for v in lateness]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
