"""Who may do what: roles, permissions, and the identity a session runs under.

Three roles, each able to do what the one before can (as on a teach pendant):

- **operator**: run motions — Check, Execute, STOP, jog and go to positions;
- **programmer**: also record, learn and refine motions, manage the motion library, and approve a
  version for operators (an operator runs approved versions only);
- **safety administrator**: also change the cell's safety settings (scene, clearance, joint
  margin, speed limit) and the accounts.

A workspace machine without accounts is open: everyone is a safety administrator, as before
accounts existed. With accounts, a session signs in (`storage.accounts.AccountBook.verify`); the
simulation may also run signed out, as a guest with an operator's rights. The engine and every
command check the identity they run under (`Identity.require`), so the GUI and the command line
obey the same rules.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from kinteach_gui.core.errors import KinTeachError


class Role(str, enum.Enum):
    OPERATOR = "operator"
    PROGRAMMER = "programmer"
    SAFETY_ADMIN = "safety_admin"

    @property
    def label(self) -> str:
        return {"operator": "operator", "programmer": "programmer", "safety_admin": "safety administrator"}[self.value]


class Permission(str, enum.Enum):
    RUN = "run motions (check, execute, jog)"
    RECORD = "record demonstrations"
    LEARN = "learn motions and manage the library (import, rename, delete)"
    APPROVE = "approve a motion version for operators"
    RUN_UNAPPROVED = "run motion versions no one has approved"
    SAFETY = "change the cell's safety settings"
    ACCOUNTS = "manage accounts"


#: What each role may do; each role may do what the one before it may.
PERMISSIONS: dict[Role, frozenset[Permission]] = {
    Role.OPERATOR: frozenset({Permission.RUN}),
    Role.PROGRAMMER: frozenset({Permission.RUN, Permission.RECORD, Permission.LEARN, Permission.APPROVE,
                                Permission.RUN_UNAPPROVED}),
    Role.SAFETY_ADMIN: frozenset(Permission),
}


class AccessDenied(KinTeachError):
    """The identity a session runs under may not do what was asked; the message says which roles may."""

    exit_code = 2


@dataclass(frozen=True, slots=True)
class Identity:
    """Who a session runs as.

    Attributes
    ----------
    name : str
        The account's name ("" when no one signed in).
    role : Role
    kind : str
        ``"account"`` (signed in), ``"open"`` (this machine has no accounts) or ``"guest"`` (signed
        out on the simulation).
    """

    name: str
    role: Role
    kind: str = "account"

    def may(self, permission: Permission) -> bool:
        return permission in PERMISSIONS[self.role]

    def require(self, permission: Permission) -> None:
        """Raise `AccessDenied` unless this identity may ``permission``, saying which roles may."""
        if self.may(permission):
            return
        roles = " or ".join(f"a {r.label}" for r in Role if permission in PERMISSIONS[r])
        raise AccessDenied(f"only {roles} may {permission.value}; {self.describe()}")

    def describe(self) -> str:
        """For people: who this is."""
        if self.kind == "open":
            return "no accounts on this machine (everyone may do everything)"
        if self.kind == "guest":
            return "signed out (a guest on the simulation, with an operator's rights): sign in for more"
        return f"signed in as {self.name!r} ({self.role.label})"


#: The identity on a machine without accounts.
OPEN = Identity("", Role.SAFETY_ADMIN, "open")
#: The identity of a signed-out session on the simulation.
GUEST = Identity("", Role.OPERATOR, "guest")
