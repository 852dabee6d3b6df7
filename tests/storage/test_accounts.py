"""Local accounts: salted scrypt hashes, one message for a wrong name or password, an administrator always kept,
and a damaged file never taken for "no accounts"."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest
import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.roles import OPEN, AccessDenied, Permission, Role
from kinteach_gui.storage.accounts import AccountBook


@pytest.fixture
def book(tmp_path: Path) -> AccountBook:
    made = AccountBook(tmp_path / "accounts.yaml")
    made.add("admin", Role.SAFETY_ADMIN, "admin-secret")
    made.add("op", Role.OPERATOR, "operator-secret")
    return made


def test_a_machine_without_accounts_is_open(tmp_path: Path) -> None:
    book = AccountBook(tmp_path / "accounts.yaml")
    assert book.is_open() and book.verify("anyone", "anything") is OPEN and OPEN.may(Permission.SAFETY)


def test_passwords_are_stored_as_salted_hashes_readable_by_the_owner_only(book: AccountBook) -> None:
    text = book.path.read_text()
    assert "admin-secret" not in text and "operator-secret" not in text
    assert stat.S_IMODE(book.path.stat().st_mode) == 0o600
    book.add("op2", Role.OPERATOR, "operator-secret")  # the same password, another salt: another hash
    entries = yaml.safe_load(book.path.read_text())["accounts"]
    assert entries["op"]["hash"] != entries["op2"]["hash"] and entries["op"]["salt"] != entries["op2"]["salt"]


def test_signing_in_gives_the_accounts_role_and_nothing_for_a_wrong_name_or_password(book: AccountBook) -> None:
    identity = book.verify("op", "operator-secret")
    assert (identity.name, identity.role, identity.kind) == ("op", Role.OPERATOR, "account")
    for name, password in (("op", "operator-secreT"), ("nobody", "operator-secret"), ("op", "")):
        with pytest.raises(AccessDenied, match=r"^unknown account or wrong password$"):
            book.verify(name, password)


def test_roles_build_on_each_other_and_a_refusal_says_who_may(book: AccountBook) -> None:
    op = book.verify("op", "operator-secret")
    assert op.may(Permission.RUN) and not op.may(Permission.RECORD)
    with pytest.raises(AccessDenied, match=r"only a safety administrator may change the cell's safety settings; "
                                           r"signed in as 'op' \(operator\)"):
        op.require(Permission.SAFETY)
    with pytest.raises(AccessDenied, match=r"only a programmer or a safety administrator may record"):
        op.require(Permission.RECORD)


def test_the_first_account_is_an_administrator_and_the_last_one_stays(tmp_path: Path, book: AccountBook) -> None:
    with pytest.raises(InputError, match="the first account must be a safety administrator"):
        AccountBook(tmp_path / "other.yaml").add("op", Role.OPERATOR, "operator-secret")
    with pytest.raises(InputError, match="'admin' is the last safety administrator"):
        book.remove("admin")
    with pytest.raises(InputError, match="'admin' is the last safety administrator"):
        book.set_role("admin", Role.PROGRAMMER)
    book.set_role("op", Role.SAFETY_ADMIN)
    book.set_role("admin", Role.PROGRAMMER)  # another administrator exists now
    assert book.names() == {"admin": Role.PROGRAMMER, "op": Role.SAFETY_ADMIN}
    book.set_password("admin", "new-secret-1")
    assert book.verify("admin", "new-secret-1").role is Role.PROGRAMMER
    with pytest.raises(AccessDenied):
        book.verify("admin", "admin-secret")


@pytest.mark.parametrize(("call", "problem"), [
    (lambda b: b.add("op", Role.OPERATOR, "operator-secret"), "there is an account 'op' already"),
    (lambda b: b.add("x y", Role.OPERATOR, "operator-secret"), "an account name is 1 to 40 letters"),
    (lambda b: b.add("short", Role.OPERATOR, "1234567"), "a password has 8 to 1024 characters"),
    (lambda b: b.remove("ghost"), "there is no account 'ghost'; there are 'admin', 'op'"),
])
def test_bad_changes_are_refused_and_change_nothing(book: AccountBook, call, problem: str) -> None:
    before = book.path.read_text()
    with pytest.raises(InputError, match=problem):
        call(book)
    assert book.path.read_text() == before


@pytest.mark.parametrize(("text", "problem"), [
    ("- just a list\n", "expected schema_version 1"),
    ("schema_version: 1\naccounts: {op: {role: king, salt: a, hash: b}}\n", "account 'op' needs a role"),
    ("schema_version: 1\naccounts: {op: {role: operator, salt: zz, hash: zz}}\n", "account 'op' is damaged"),
    ("schema_version: !!python/object/apply:os.system [id]\n", "python"),
    ("schema_version: 1\n", "expected schema_version 1 and a mapping 'accounts'"),  # cut short: not "no accounts"
    ("schema_version: true\naccounts: {}\n", "expected schema_version 1"),
])
def test_a_damaged_file_is_never_taken_for_no_accounts(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "accounts.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=problem):
        AccountBook(path).verify("op", "operator-secret")
    if "zz" not in text:
        with pytest.raises(InputError, match=problem):
            AccountBook(path).is_open()


def test_a_password_that_is_not_text_is_a_wrong_password_or_refused_when_set(book: AccountBook) -> None:
    bad = "operator-secret\udcff"  # a stray byte, as os.environ or a terminal give it
    for name in ("op", "nobody"):
        with pytest.raises(AccessDenied, match=r"^unknown account or wrong password$"):
            book.verify(name, bad)
    with pytest.raises(InputError, match="a password is text"):
        book.set_password("op", bad)
