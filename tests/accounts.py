"""Three accounts on a scratch accounts file, one per role (the `accounts` fixture of tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

from kinteach_gui.core.roles import Role
from kinteach_gui.storage.accounts import AccountBook

PASSWORDS = {"admin": "admin-secret", "prog": "programmer-secret", "op": "operator-secret"}
ROLES = {"admin": Role.SAFETY_ADMIN, "prog": Role.PROGRAMMER, "op": Role.OPERATOR}


def three_accounts(path: Path) -> AccountBook:
    book = AccountBook(path)
    for name, role in ROLES.items():
        book.add(name, role, PASSWORDS[name])
    return book
