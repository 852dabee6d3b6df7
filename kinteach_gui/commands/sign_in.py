"""Signing in on the command line: ``--user NAME`` with the password in ``KINTEACH_PASSWORD`` (else asked).

The same accounts and rules as the GUI (`core.roles`, `storage.accounts`): on a machine without
accounts nothing is needed; with accounts, a command that records, learns or changes settings
needs an account that may, and the simulation runs signed out with an operator's rights.
"""

from __future__ import annotations

import argparse
import getpass
import os
import sys

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.roles import GUEST, OPEN, AccessDenied, Identity, Permission
from kinteach_gui.storage.accounts import AccountBook

PASSWORD_VARIABLE = "KINTEACH_PASSWORD"


def add_user_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--user", metavar="NAME",
                        help=f"sign in as this account (its password in {PASSWORD_VARIABLE}, else asked); needed on a "
                             "machine with accounts for anything beyond running motions on the simulation")


def read_password(prompt: str, variable: str) -> str:
    """A password from environment ``variable`` (then removed from it: child processes do not inherit it), else asked
    on the terminal (never echoed)."""
    password = os.environ.pop(variable, None)
    if password is not None:
        return password
    if not sys.stdin.isatty():
        raise InputError(f"no password: set {variable} (standard input is not a terminal to ask on)")
    return getpass.getpass(prompt)


def signed_in(args: argparse.Namespace, permission: Permission | None = None, simulation: bool = True) -> Identity:
    """Who ``args.user`` is (signed in with the password), or `OPEN` / `GUEST`; `AccessDenied` when that identity may
    not ``permission``, saying how to sign in. ``simulation``: the command drives only the simulation."""
    book = AccountBook()
    user = getattr(args, "user", None)
    if user is None:
        if book.is_open():
            identity = OPEN
        elif simulation:
            identity = GUEST
        else:
            raise AccessDenied("this machine has accounts: sign in with --user NAME (password in "
                               f"{PASSWORD_VARIABLE}) to drive a real robot")
    else:
        if book.is_open():
            raise InputError("this machine has no accounts; leave out --user")
        identity = book.verify(user, read_password(f"password for {user}: ", PASSWORD_VARIABLE))
    if permission is not None:
        try:
            identity.require(permission)
        except AccessDenied as exc:
            hint = f" (--user NAME, password in {PASSWORD_VARIABLE})" if identity.kind == "guest" else ""
            raise AccessDenied(f"{exc}{hint}") from None
    return identity
