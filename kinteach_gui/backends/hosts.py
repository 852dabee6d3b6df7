"""Robot addresses: an IPv4 address or a host name (RFC 1123)."""

from __future__ import annotations

import ipaddress
import re

from kinteach_gui.core.errors import InputError

_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")


def validate_host(text: str) -> str:
    """Return the stripped address, or raise `InputError` saying what is expected.

    Parameters
    ----------
    text : str
        What the user typed, e.g. ``"192.168.1.10"`` or ``"ur3-cell.local"``.
    """
    host = text.strip()
    expected = "expected an IPv4 address such as 192.168.1.10 or a host name such as ur-cell.local"
    if not host:
        raise InputError(f"the robot address is empty; {expected}")
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ipaddress.AddressValueError:
            raise InputError(f"{host!r} is not a valid IPv4 address; {expected}") from None
        return host
    if len(host) > 253:
        raise InputError(f"the host name is {len(host)} characters long (at most 253); {expected}")
    bad = [label for label in host.rstrip(".").split(".") if not _LABEL.match(label)]
    if bad:
        raise InputError(
            f"{host!r} is not a valid host name (bad part {bad[0]!r}: letters, digits and inner hyphens only); "
            f"{expected}"
        )
    return host
