"""``kinteach-cli accounts list|add|remove|passwd|role``: this machine's accounts and their roles.

On a machine without accounts the first one is added by anyone and must be a safety
administrator; after that, changing accounts needs a safety administrator (``--user``), except
that everyone may change their own password. New passwords come from ``KINTEACH_NEW_PASSWORD``,
else they are asked twice on the terminal.
"""

from __future__ import annotations

import argparse
import json
import os

from kinteach_gui.commands.sign_in import add_user_argument, read_password, signed_in
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.roles import Permission, Role
from kinteach_gui.storage.accounts import AccountBook

NEW_PASSWORD_VARIABLE = "KINTEACH_NEW_PASSWORD"
ROLES = [r.value for r in Role]


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("action", choices=["list", "add", "remove", "passwd", "role"])
    parser.add_argument("name", nargs="?", help="the account (add, remove, passwd, role)")
    parser.add_argument("--role", choices=ROLES, help="its role (add, role)")
    parser.add_argument("--json", action="store_true", help="list: print name → role as JSON")
    add_user_argument(parser)
    return run


def run(args: argparse.Namespace) -> int:
    book = AccountBook()
    if args.action == "list":
        names = book.names()
        print(json.dumps({n: r.value for n, r in names.items()}) if args.json else
              "\n".join(f"{n}\t{r.label}" for n, r in names.items()) or "no accounts: everyone may do everything")
        return 0
    if not args.name:
        raise InputError(f"accounts {args.action} needs the account's name")
    if args.action in ("add", "role") and args.role is None:
        raise InputError(f"accounts {args.action} needs --role ({', '.join(ROLES)})")
    if not book.is_open():
        identity = signed_in(args)
        if not (args.action == "passwd" and identity.name == args.name):
            identity.require(Permission.ACCOUNTS)
    if args.action == "add":
        book.add(args.name, Role(args.role), _new_password(args.name))
    elif args.action == "remove":
        book.remove(args.name)
    elif args.action == "passwd":
        book.set_password(args.name, _new_password(args.name))
    else:
        book.set_role(args.name, Role(args.role))
    print(f"accounts: {args.action} {args.name}: done ({book.path})")
    return 0


def _new_password(name: str) -> str:
    from_environment = NEW_PASSWORD_VARIABLE in os.environ
    first = read_password(f"new password for {name}: ", NEW_PASSWORD_VARIABLE)
    if not from_environment and read_password("again: ", NEW_PASSWORD_VARIABLE) != first:
        raise InputError("the two passwords differ; nothing was changed")
    return first
