"""Default places for the user's files."""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs

APP_NAME = "KinTeach"


def default_workspace() -> Path:
    """The workspace used until the user picks another: ``<user data dir>/KinTeach/workspace``."""
    return platformdirs.user_data_path(APP_NAME, appauthor=False) / "workspace"


def log_dir() -> Path:
    """Where KinTeach writes its log file (``<user state dir>/KinTeach/log``)."""
    return platformdirs.user_log_path(APP_NAME, appauthor=False)


def accounts_path() -> Path:
    """This machine's accounts (``<user data dir>/KinTeach/accounts.yaml``; ``KINTEACH_ACCOUNTS`` names another)."""
    override = os.environ.get("KINTEACH_ACCOUNTS", "").strip()
    return Path(override) if override else platformdirs.user_data_path(APP_NAME, appauthor=False) / "accounts.yaml"
