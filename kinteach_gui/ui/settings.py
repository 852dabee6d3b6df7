"""Where the GUI remembers window geometry and the user's last choices (QSettings)."""

from __future__ import annotations

import os

from PySide6.QtCore import QByteArray, QSettings

#: Overrides the settings file; tests and the packaged self-test point it at a scratch file.
SETTINGS_ENV = "KINTEACH_SETTINGS"


def open_settings() -> QSettings:
    """The INI settings file: ``$KINTEACH_SETTINGS`` or ``<config dir>/KinTeach/KinTeach.ini``."""
    path = os.environ.get(SETTINGS_ENV)
    if path:
        return QSettings(path, QSettings.Format.IniFormat)
    return QSettings(QSettings.Format.IniFormat, QSettings.Scope.UserScope, "KinTeach", "KinTeach")


def read_str(settings: QSettings, key: str, default: str = "") -> str:
    """A string setting; anything unreadable (a hand-edited file, an old type) gives ``default``."""
    value = settings.value(key, default)
    return value if isinstance(value, str) else default


def read_bytes(settings: QSettings, key: str) -> QByteArray | None:
    """A binary setting such as a saved window geometry; anything else gives ``None``."""
    value = settings.value(key)
    return value if isinstance(value, QByteArray) else None


def read_choice(settings: QSettings, key: str, valid: tuple[str, ...], default: str) -> str:
    """A setting that must be one of ``valid``; anything else gives ``default``."""
    value = read_str(settings, key, default)
    return value if value in valid else default
