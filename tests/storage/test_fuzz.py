"""Every loader answers arbitrary bytes with an `InputError` (or a result), never a crash. Bounded in time."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinteach_gui.core.errors import InputError
from kinteach_gui.robot.scene import load_scene
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.joint_csv import read_plan_csv
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.storage.thesis_motion import load_thesis_motion
from tests.storage.helpers import trajectory, write_ros1_bag

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_STAMPS, _Q = trajectory(50)
with tempfile.TemporaryDirectory() as _scratch:
    _VALID_BAG = write_ros1_bag(Path(_scratch) / "valid.bag", _STAMPS, _Q).read_bytes()


def _try(loader, suffix: str, data: bytes) -> None:
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / f"fuzz{suffix}"
        path.write_bytes(data)
        try:
            loader(path)
        except InputError:
            pass


@FUZZ
@given(st.binary(max_size=4096))
@pytest.mark.parametrize("suffix", [".bag", ".mcap", ".db3", ".csv"])
def test_recording_loaders_on_random_bytes(suffix: str, data: bytes) -> None:
    _try(load_demonstration, suffix, data)


@FUZZ
@given(st.integers(0, len(_VALID_BAG) - 1), st.binary(min_size=1, max_size=64), st.booleans())
def test_a_ros1_bag_with_damage(position: int, patch: bytes, truncate: bool) -> None:
    data = _VALID_BAG[:position] if truncate else _VALID_BAG[:position] + patch + _VALID_BAG[position + len(patch):]
    _try(load_demonstration, ".bag", data)


_YAMLISH = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(allow_nan=True), st.integers(), st.text(max_size=20)),
    lambda children: st.one_of(st.lists(children, max_size=5), st.dictionaries(st.text(max_size=10), children, max_size=5)),
    max_leaves=30,
)


@FUZZ
@given(st.one_of(st.text(max_size=2000), _YAMLISH.map(repr)))
@pytest.mark.parametrize("loader", [load_motion, load_thesis_motion, load_scene])
def test_yaml_loaders_on_random_text(loader, text: str) -> None:
    _try(loader, ".yaml", text.encode("utf-8", "surrogatepass"))


@FUZZ
@given(st.text(alphabet="t,0123456789.-enaif\n xyz_", max_size=500))
def test_plan_csv_on_random_text(text: str) -> None:
    _try(read_plan_csv, ".csv", text.encode())
