"""Local accounts (``accounts.yaml`` in the user's data folder): names, roles and salted password hashes.

Passwords are never stored: each account keeps a random 16-byte salt and the scrypt hash of its
password (``hashlib.scrypt``, n = 2¹⁴, r = 8, p = 1: ~50 ms and 16 MB per try, which makes guessing
slow), compared in constant time. The file is written atomically, readable by its owner only.
No file, or a file without accounts, means an open machine (`core.roles.OPEN`). A damaged file
is reported and never taken as "no accounts": signing in then fails, saying why.

The roles protect a cell from mistakes, not from someone with the machine's own login: whoever
can edit this file can change it (a teach pendant's passwords work the same way).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
from pathlib import Path

import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.roles import OPEN, AccessDenied, Identity, Role
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.atomic import atomic_write_text
from kinteach_gui.storage.locations import accounts_path

SCHEMA_VERSION = 1
SCRYPT = {"n": 2**14, "r": 8, "p": 1}
MIN_PASSWORD = 8
MAX_PASSWORD = 1024
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,39}$")


def _hash(password: str, salt: bytes, n: int, r: int, p: int) -> bytes:
    # Text that is not valid Unicode (a stray byte from a terminal or the environment) hashes as what it is.
    data = password.encode("utf-8", "surrogateescape")
    return hashlib.scrypt(data, salt=salt, n=n, r=r, p=p, maxmem=64 * 1024 * 1024, dklen=32)


def check_account_name(name: str) -> str:
    name = str(name).strip()
    if not _NAME.match(name):
        raise InputError(f"an account name is 1 to 40 letters, digits, '.', '_' or '-', starting with a letter or "
                         f"digit; got {name!r}")
    return name


def check_password(password: str) -> str:
    if not isinstance(password, str) or not MIN_PASSWORD <= len(password) <= MAX_PASSWORD:
        raise InputError(f"a password has {MIN_PASSWORD} to {MAX_PASSWORD} characters")
    try:
        password.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError("a password is text: this one holds bytes that are not (check the terminal's or the "
                         "variable's encoding)") from None
    return password


class AccountBook:
    """The accounts of this machine (or of ``path``)."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = Path(path) if path is not None else accounts_path()

    # ---------------------------------------------------------------- read
    def _read(self) -> dict[str, dict]:
        if not self.path.exists():
            return {}
        data = load_yaml(self.path, "accounts file")
        where = f"accounts file {self.path}"
        if not isinstance(data, dict) or type(data.get("schema_version")) is not int \
                or data.get("schema_version") != SCHEMA_VERSION or not isinstance(data.get("accounts"), dict):
            raise InputError(f"{where}: expected schema_version {SCHEMA_VERSION} and a mapping 'accounts' of "
                             "name → role, salt, hash; repair it or ask the safety administrator")
        accounts = data["accounts"]
        for name, entry in accounts.items():
            if not isinstance(entry, dict) or entry.get("role") not in {r.value for r in Role} \
                    or not all(isinstance(entry.get(k), str) for k in ("salt", "hash")):
                raise InputError(f"{where}: account {name!r} needs a role ({', '.join(r.value for r in Role)}), "
                                 "a salt and a hash")
        return accounts

    def is_open(self) -> bool:
        """No accounts: everyone may do everything (`core.roles.OPEN`)."""
        return not self._read()

    def names(self) -> dict[str, Role]:
        """Account name → role, in the file's order."""
        return {str(name): Role(entry["role"]) for name, entry in self._read().items()}

    def verify(self, name: str, password: str) -> Identity:
        """The identity of account ``name`` if ``password`` is its password; `AccessDenied` otherwise (the same
        message for an unknown name and a wrong password). On an open machine, `OPEN`."""
        accounts = self._read()
        if not accounts:
            return OPEN
        entry = accounts.get(str(name).strip())
        if entry is None:
            _hash(str(password), b"0" * 16, **SCRYPT)  # as slow as a real try: the time says nothing either
            raise AccessDenied("unknown account or wrong password")
        try:
            salt, expected = bytes.fromhex(entry["salt"]), bytes.fromhex(entry["hash"])
            params = {k: int(entry.get(k, v)) for k, v in SCRYPT.items()}
            actual = _hash(str(password), salt, **params)
        except (ValueError, TypeError) as exc:
            raise InputError(f"accounts file {self.path}: account {name!r} is damaged ({exc})") from None
        if not hmac.compare_digest(actual, expected):
            raise AccessDenied("unknown account or wrong password")
        return Identity(str(name).strip(), Role(entry["role"]))

    # --------------------------------------------------------------- write
    def add(self, name: str, role: Role, password: str) -> None:
        """A new account. The first must be a safety administrator (someone must be able to manage the rest)."""
        name, role, password = check_account_name(name), Role(role), check_password(password)
        accounts = self._read()
        if name in accounts:
            raise InputError(f"there is an account {name!r} already; its role or password can be changed instead")
        if not accounts and role is not Role.SAFETY_ADMIN:
            raise InputError("the first account must be a safety administrator (role safety_admin), who can then "
                             "add the others")
        accounts[name] = self._entry(role, password)
        self._write(accounts)

    def set_password(self, name: str, password: str) -> None:
        accounts = self._existing(name)
        accounts[name] = self._entry(Role(accounts[name]["role"]), check_password(password))
        self._write(accounts)

    def set_role(self, name: str, role: Role) -> None:
        accounts = self._existing(name)
        role = Role(role)
        if role is not Role.SAFETY_ADMIN:
            self._keep_an_admin(accounts, name)
        accounts[name]["role"] = role.value
        self._write(accounts)

    def remove(self, name: str) -> None:
        accounts = self._existing(name)
        if len(accounts) == 1:
            raise InputError(f"{name!r} is the last account: without it the machine is open to everyone as a safety "
                             f"administrator; to open it deliberately, delete {self.path}")
        self._keep_an_admin(accounts, name)
        del accounts[name]
        self._write(accounts)

    def _existing(self, name: str) -> dict[str, dict]:
        accounts = self._read()
        if name not in accounts:
            raise InputError(f"there is no account {name!r}; there are {', '.join(map(repr, accounts)) or 'none'}")
        return accounts

    @staticmethod
    def _keep_an_admin(accounts: dict[str, dict], name: str) -> None:
        admins = [n for n, e in accounts.items() if e["role"] == Role.SAFETY_ADMIN.value]
        if admins == [name]:
            raise InputError(f"{name!r} is the last safety administrator; make another account one first")

    @staticmethod
    def _entry(role: Role, password: str) -> dict:
        salt = os.urandom(16)
        return {"role": role.value, "salt": salt.hex(), "hash": _hash(password, salt, **SCRYPT).hex(), **SCRYPT}

    def _write(self, accounts: dict[str, dict]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = "# KinTeach accounts: salted scrypt hashes, never passwords\n" + yaml.safe_dump(
            {"schema_version": SCHEMA_VERSION, "accounts": accounts}, sort_keys=False)
        atomic_write_text(self.path, text, mode=0o600)  # owner-only from its creation on
