"""Qt's own warnings go to KinTeach's log instead of bare stderr lines."""

from __future__ import annotations

import logging

from PySide6.QtCore import QMessageLogContext, QtMsgType, qInstallMessageHandler

log = logging.getLogger("kinteach_gui.qt")

_LEVELS = {
    QtMsgType.QtDebugMsg: logging.DEBUG,
    QtMsgType.QtInfoMsg: logging.INFO,
    QtMsgType.QtWarningMsg: logging.WARNING,
    QtMsgType.QtCriticalMsg: logging.ERROR,
    QtMsgType.QtFatalMsg: logging.CRITICAL,
}

#: Messages that say nothing about KinTeach: the offscreen platform cannot resize windows to hints.
_NOISE = ("This plugin does not support propagateSizeHints()",)


def _handle(kind: QtMsgType, context: QMessageLogContext, message: str) -> None:
    del context
    if message in _NOISE:
        return
    log.log(_LEVELS.get(kind, logging.WARNING), "%s", message)


def route_qt_messages_to_log() -> None:
    """Install the handler for the whole process."""
    qInstallMessageHandler(_handle)
