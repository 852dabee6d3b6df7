"""The RTDE wire format, protocol version 2, as UR's public "Real-Time Data Exchange (RTDE) Guide" describes it.

Every package is ``uint16 size`` (header included) + ``uint8 type`` + payload, big-endian.
Used by the loopback controller (`kinteach_gui.backends.ur.emulator`); the driver talks RTDE
through ur-rtde.
"""

from __future__ import annotations

import re
import struct

HEADER = struct.Struct(">HB")

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

PROTOCOL_VERSION = 2

#: struct codes of the RTDE data types.
FORMATS = {
    "BOOL": "?", "UINT8": "B", "UINT32": "I", "UINT64": "Q", "INT32": "i", "DOUBLE": "d",
    "VECTOR3D": "3d", "VECTOR6D": "6d", "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I",
}

_OUTPUTS = {
    "timestamp": "DOUBLE", "target_q": "VECTOR6D", "target_qd": "VECTOR6D", "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D", "target_moment": "VECTOR6D", "actual_q": "VECTOR6D", "actual_qd": "VECTOR6D",
    "actual_current": "VECTOR6D", "joint_control_output": "VECTOR6D", "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D", "actual_TCP_force": "VECTOR6D", "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D", "actual_digital_input_bits": "UINT64", "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE", "robot_mode": "INT32", "joint_mode": "VECTOR6INT32", "safety_mode": "INT32",
    "safety_status": "INT32", "actual_tool_accelerometer": "VECTOR3D", "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE", "actual_momentum": "DOUBLE", "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE", "actual_robot_current": "DOUBLE", "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64", "runtime_state": "UINT32", "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D", "robot_status_bits": "UINT32", "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32", "standard_analog_input0": "DOUBLE", "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE", "standard_analog_output1": "DOUBLE", "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32", "euromap67_output_bits": "UINT32", "euromap67_24V_voltage": "DOUBLE",
    "euromap67_24V_current": "DOUBLE", "tool_mode": "UINT32", "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE", "tool_analog_input1": "DOUBLE", "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE", "tool_temperature": "DOUBLE", "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32", "output_bit_registers32_to_63": "UINT32", "payload": "DOUBLE",
    "payload_cog": "VECTOR3D", "payload_inertia": "VECTOR6D", "script_control_line": "UINT32",
    "ft_raw_wrench": "VECTOR6D", "joint_position_deviation_ratio": "DOUBLE", "collision_detection_ratio": "DOUBLE",
    "actual_tool_flange_pose": "VECTOR6D",
}

_INPUTS = {
    "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE", "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8", "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8", "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8", "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE", "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
}

_REGISTER = re.compile(r"^(input|output)_(int|double|bit)_register_(\d+)$")
_REGISTER_TYPES = {"int": "INT32", "double": "DOUBLE", "bit": "BOOL"}
REGISTER_COUNT = 48


def register(name: str) -> tuple[str, str, int] | None:
    """``("input"|"output", "int"|"double"|"bit", index)`` for a register variable, else None."""
    match = _REGISTER.match(name)
    if match is None or int(match.group(3)) >= (128 if match.group(2) == "bit" else REGISTER_COUNT):
        return None
    return match.group(1), match.group(2), int(match.group(3))


def output_type(name: str) -> str:
    """The RTDE type of an output variable, or ``"NOT_FOUND"``."""
    reg = register(name)
    if reg is not None:
        return _REGISTER_TYPES[reg[1]]
    return _OUTPUTS.get(name, "NOT_FOUND")


def input_type(name: str) -> str:
    """The RTDE type of an input variable, or ``"NOT_FOUND"``."""
    reg = register(name)
    if reg is not None and reg[0] == "input":
        return _REGISTER_TYPES[reg[1]]
    return _INPUTS.get(name, "NOT_FOUND")


def recipe_struct(types: list[str]) -> struct.Struct:
    """The struct of a data package payload after its recipe id byte."""
    return struct.Struct(">" + "".join(FORMATS[t] for t in types))


def package(kind: int, payload: bytes = b"") -> bytes:
    """One RTDE package."""
    return HEADER.pack(HEADER.size + len(payload), kind) + payload


def text_message(text: str, source: str = "KinTeach emulator", level: int = 1) -> bytes:
    """A protocol-2 text message (level 0 exception, 1 error, 2 warning, 3 info)."""
    message, src = text.encode()[:255], source.encode()[:255]
    return package(TEXT_MESSAGE, bytes([len(message)]) + message + bytes([len(src)]) + src + bytes([level]))


class PackageReader:
    """Splits a byte stream into ``(type, payload)`` packages."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buffer += data
        out = []
        while len(self._buffer) >= HEADER.size:
            size, kind = HEADER.unpack_from(self._buffer)
            if size < HEADER.size:
                raise ValueError(f"RTDE package with impossible size {size} (at least {HEADER.size})")
            if len(self._buffer) < size:
                break
            out.append((kind, bytes(self._buffer[HEADER.size:size])))
            del self._buffer[:size]
        return out
