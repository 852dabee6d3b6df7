"""Errors, catalogs, addresses, connection settings and resources: the Qt-free foundation."""

from __future__ import annotations

import ipaddress
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.backends.hosts import validate_host
from kinteach_gui.core.errors import InputError, KinTeachError, UnknownChoiceError
from kinteach_gui.core.resources import resource_dir, resource_path
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.robot.catalog import robot_choice


def test_unknown_choices_list_the_valid_ones() -> None:
    with pytest.raises(UnknownChoiceError) as error:
        robot_choice("ur7")
    assert str(error.value) == "unknown robot 'ur7'; valid: ur3, ur5, ur10, ur5e, panda"
    assert isinstance(error.value, (KinTeachError, ValueError, KeyError))
    assert error.value.exit_code == 2
    with pytest.raises(UnknownChoiceError, match="valid: sim, ur-rtde"):
        backend_choice("ros")


@pytest.mark.parametrize("host", ["192.168.1.10", "10.0.0.1", "ur3-cell", "ur-cell.local", "robot.example.org.", " 127.0.0.1 "])
def test_valid_addresses(host: str) -> None:
    assert validate_host(host) == host.strip()


@pytest.mark.parametrize(
    ("host", "problem"),
    [
        ("", "the robot address is empty"),
        ("   ", "the robot address is empty"),
        ("192.168.1.300", "is not a valid IPv4 address"),
        ("192.168.1", "is not a valid IPv4 address"),
        ("-ur.local", "bad part '-ur'"),
        ("ur cell", "bad part 'ur cell'"),
        ("ur..cell", "bad part ''"),
        ("robot_1.local", "bad part 'robot_1'"),
        ("a" * 64 + ".local", "is not a valid host name"),
        ("x." * 130, "at most 253"),
    ],
)
def test_invalid_addresses_say_what_is_expected(host: str, problem: str) -> None:
    with pytest.raises(InputError) as error:
        validate_host(host)
    assert problem in str(error.value)
    assert "expected an IPv4 address such as 192.168.1.10 or a host name" in str(error.value)


@given(st.ip_addresses(v=4))
def test_every_ipv4_address_is_accepted(address: ipaddress.IPv4Address) -> None:
    assert validate_host(str(address)) == str(address)


@given(st.text(alphabet=st.sampled_from(" _/:@\t"), min_size=1), st.text(min_size=0, max_size=5))
def test_addresses_with_forbidden_characters_are_refused(bad: str, rest: str) -> None:
    with pytest.raises(InputError):
        validate_host(f"ur{bad}{rest}x")


def test_connection_settings_validate_and_normalise(tmp_path: Path) -> None:
    settings = ConnectionSettings("ur3", "ur-rtde", " 10.0.0.2 ", tmp_path / "ws").validated()
    assert (settings.host, settings.workspace, settings.scene) == ("10.0.0.2", tmp_path / "ws", None)
    assert ConnectionSettings("ur3", "sim", "garbage!", tmp_path).validated().host == ""
    for timeout in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="is not a positive number of seconds"):
            ConnectionSettings("ur3", "sim", "", tmp_path, timeout_s=timeout).validated()
    with pytest.raises(UnknownChoiceError, match="unknown robot 'kuka'"):
        ConnectionSettings("kuka", "sim", "", tmp_path).validated()


def test_the_default_workspace_is_in_the_user_data_dir() -> None:
    assert ConnectionSettings("ur5").workspace.parts[-2:] == ("KinTeach", "workspace")


def test_resources_are_found() -> None:
    assert (resource_dir() / "icons" / "kinteach.svg").is_file()
    with pytest.raises(KinTeachError, match="resource icons/nothing.png is missing"):
        resource_path("icons", "nothing.png")
