"""Reading YAML the user gave us: safe loaders only, one message for every way it can be broken."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import read_text_file


def load_yaml(path: Path, what: str, loader: type[yaml.SafeLoader] = yaml.SafeLoader) -> Any:
    """Parsed YAML of ``path``; ``loader`` must be `yaml.SafeLoader` or a subclass of it.

    Raises `InputError` naming the file for a missing or unreadable file, bad YAML, or a tag
    the loader does not allow (``!!python/object/apply:...`` never constructs anything).
    """
    text = read_text_file(path, what)
    try:
        return yaml.load(text, Loader=loader)  # noqa: S506 - only SafeLoader and its subclasses are passed
    except yaml.YAMLError as exc:
        problem = " ".join(str(exc).split())
        raise InputError(f"{what} {path} refused: not valid YAML, or a tag that is not allowed: {problem}") from None
