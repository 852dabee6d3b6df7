"""Named positions in a workspace: round trip, other robots kept, bad names and damaged files refused clearly."""

from __future__ import annotations

from pathlib import Path

import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.positions import FILE_NAME, PositionBook


def test_positions_round_trip_per_robot_in_their_order(tmp_path: Path) -> None:
    ur5, ur3 = PositionBook(tmp_path, "ur5", 6), PositionBook(tmp_path, "ur3", 6)
    ur5.save("above the tray", [0.1, -1.2, 1.6, -1.9, -1.57, 0.0])
    ur5.save("pick (left)", [0, 0, 0, 0, 0, 1])
    ur3.save("above the tray", [1, 1, 1, 1, 1, 1])
    assert list(ur5.positions()) == ["above the tray", "pick (left)"]
    assert ur5.positions()["above the tray"] == (0.1, -1.2, 1.6, -1.9, -1.57, 0.0)
    ur5.save("above the tray", [0.2] * 6)  # replaced, not doubled
    assert ur5.positions()["above the tray"] == (0.2,) * 6 and len(ur5.positions()) == 2
    ur5.delete("pick (left)")
    assert list(ur5.positions()) == ["above the tray"] and ur3.positions()["above the tray"] == (1.0,) * 6
    with pytest.raises(InputError, match="no position 'gone' for the ur5; it has 'above the tray'"):
        ur5.delete("gone")


@pytest.mark.parametrize(("name", "problem"), [("", "1 to 60"), ("x" * 61, "1 to 60"), ("a/b", "letters, digits"),
                                               ("-a", "starting with"), ("Home", "own home position")])
def test_a_bad_name_is_refused_saying_what_a_name_may_be(tmp_path: Path, name: str, problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        PositionBook(tmp_path, "ur5", 6).save(name, [0.0] * 6)
    assert not (tmp_path / FILE_NAME).exists()


@pytest.mark.parametrize(("joints", "problem"), [([0.0] * 5, "expected 6 joint positions"),
                                                 ([0.0] * 5 + [float("nan")], "not a joint position"),
                                                 ([0.0] * 5 + [True], "not a joint position"),
                                                 ([0.0] * 5 + [1e9], "not a joint position")])
def test_bad_joints_are_refused(tmp_path: Path, joints, problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        PositionBook(tmp_path, "ur5", 6).save("p", joints)


@pytest.mark.parametrize(("text", "problem"), [
    ("ur5: {a: [1, 2, 3, 4, 5, .nan]}\n", "not a joint position"),
    ("ur5: {a: !!python/object/apply:os.system [echo]}\n", "tag that is not allowed"),
    ("[1, 2]\n", "expected robot ids mapping names"),
    ("ur5: {a: [1, 2, 3, 4, 5, 6]}\nur3: {b: 7}\n", "of the ur3"),
    ("ur5: {Home: [1, 2, 3, 4, 5, 6]}\n", "robot's own home position; rename"),
    ("a: &a [1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
     "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\nf: [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n", "refused"),
])
def test_a_damaged_file_is_reported_and_never_rewritten(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / FILE_NAME
    path.write_text(text)
    book = PositionBook(tmp_path, "ur5", 6)
    with pytest.raises(InputError, match=problem):
        book.positions()
    with pytest.raises(InputError, match=problem):
        book.save("new", [0.0] * 6)
    assert path.read_text() == text
