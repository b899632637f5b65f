"""The RTDE wire format, as the UR controller speaks it on port 30004. Pure (no sockets).

Every message is a header ``>HB`` (size of the whole message *including* the 3-byte header,
type) followed by a payload (UR's RTDE guide; RTDE_Python_Client_Library ``rtde/serialize.py``).
The types the pinned client (ur_rtde 1.6.5) sends and expects:

====  ========================  =====================================================================
type  name                      payloads (client → controller / controller → client)
====  ========================  =====================================================================
V 86  request protocol version  ``>H`` version (2) / ``>B`` accepted
v 118 get controller version    empty / ``>IIII`` major, minor, bugfix, build
O 79  setup outputs             ``>d`` frequency [Hz] + names joined by "," / ``>B`` recipe id +
                                the types joined by "," (``NOT_FOUND`` for an unknown name)
I 73  setup inputs              names joined by "," / ``>B`` recipe id + types (``IN_USE`` for a
                                register another connection holds, ``NOT_FOUND``)
S 83  start                     empty / ``>B`` accepted
P 80  pause                     empty / ``>B`` accepted
U 85  data package              ``>B`` recipe id + the fields packed big-endian in recipe order
M 77  text message              (controller → client) ``>B`` length + message + ``>B`` length +
                                source + ``>B`` warning level (protocol 2)
====  ========================  =====================================================================

The client decodes the fields of a data package with **its own** type table
(``RobotState::state_types_``) and ignores the types announced in the setup reply: a field packed
with a type other than the one in :data:`OUTPUT_TYPES` is read as garbage without any error.
:data:`OUTPUT_TYPES` is therefore the table of record; tests/backends/test_ur_emulator_wire.py
checks it against what the real client decodes.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from rehablfd.errors import ParameterError

HEADER = struct.Struct(">HB")
HEADER_SIZE = HEADER.size

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

#: struct format of each RTDE type (big-endian, no padding)
TYPE_FORMATS: dict[str, str] = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

_OUTPUT_FIXED: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_qdd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "actual_moment": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "ft_raw_wrench": "VECTOR6D",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
}
#: RTDE type of every output the emulator serves (ur_rtde 1.6.5's decoding table)
OUTPUT_TYPES: dict[str, str] = {
    **_OUTPUT_FIXED,
    **{f"output_int_register_{i}": "INT32" for i in range(48)},
    **{f"output_double_register_{i}": "DOUBLE" for i in range(48)},
}
#: RTDE type of every input the emulator accepts
INPUT_TYPES: dict[str, str] = {
    **{f"input_int_register_{i}": "INT32" for i in range(48)},
    **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
    "external_force_torque": "VECTOR6D",
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
}

Value = float | int | bool | tuple[float, ...] | tuple[int, ...]


class WireError(ValueError):
    """A malformed RTDE message (the connection that sent it is closed)."""


def frame(msg_type: int, payload: bytes = b"") -> bytes:
    """One RTDE message: header (size including itself, type) + payload."""
    size = HEADER_SIZE + len(payload)
    if size > 0xFFFF:
        raise ParameterError(f"RTDE message of {size} bytes exceeds the 16-bit size field")
    return HEADER.pack(size, msg_type) + payload


def split_messages(buffer: bytearray) -> list[tuple[int, bytes]]:
    """Remove every complete message from ``buffer`` and return them as (type, payload)."""
    out: list[tuple[int, bytes]] = []
    while len(buffer) >= HEADER_SIZE:
        size, msg_type = HEADER.unpack_from(buffer, 0)
        if size < HEADER_SIZE:
            raise WireError(f"RTDE header announces {size} bytes, fewer than the header itself")
        if len(buffer) < size:
            break
        out.append((msg_type, bytes(buffer[HEADER_SIZE:size])))
        del buffer[:size]
    return out


def names_of(text: bytes) -> list[str]:
    """Variable names of a setup message ("a,b,c," as ur_rtde sends them, or "a,b,c")."""
    try:
        decoded = text.decode("ascii")
    except UnicodeDecodeError as exc:
        raise WireError("RTDE setup: variable names are not ASCII") from exc
    return [n.strip() for n in decoded.split(",") if n.strip()]


@dataclass(frozen=True)
class Recipe:
    """An output or input recipe: its id, variable names and their RTDE types."""

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]

    @property
    def valid(self) -> bool:
        return all(t in TYPE_FORMATS for t in self.types)

    @property
    def struct(self) -> struct.Struct:
        return struct.Struct(">" + "".join(TYPE_FORMATS[t] for t in self.types))

    def setup_reply(self) -> bytes:
        return bytes([self.recipe_id]) + ",".join(self.types).encode("ascii")


def output_recipe(recipe_id: int, names: Sequence[str]) -> Recipe:
    return Recipe(recipe_id, tuple(names), tuple(OUTPUT_TYPES.get(n, "NOT_FOUND") for n in names))


def input_recipe(recipe_id: int, names: Sequence[str], in_use: Iterable[str] = ()) -> Recipe:
    taken = set(in_use)
    types = tuple("IN_USE" if n in taken else INPUT_TYPES.get(n, "NOT_FOUND") for n in names)
    return Recipe(recipe_id, tuple(names), types)


def pack_data(recipe: Recipe, values: Mapping[str, Value]) -> bytes:
    """A data package of ``recipe`` with ``values`` (every name of the recipe must be there)."""
    flat: list[float | int | bool] = []
    for name, typ in zip(recipe.names, recipe.types, strict=True):
        v = values[name]
        if typ.startswith("VECTOR"):
            flat.extend(v)  # type: ignore[arg-type]
        else:
            flat.append(v)  # type: ignore[arg-type]
    return frame(DATA_PACKAGE, bytes([recipe.recipe_id]) + recipe.struct.pack(*flat))


def unpack_data(recipe: Recipe, payload_after_id: bytes) -> dict[str, Value]:
    """Decode the fields of an input data package (after its recipe id byte).

    Raises:
        WireError: the package does not have the recipe's size.
    """
    s = recipe.struct
    if len(payload_after_id) != s.size:
        raise WireError(
            f"data package for recipe {recipe.recipe_id}: {len(payload_after_id)} bytes, "
            f"the recipe has {s.size}"
        )
    flat = s.unpack(payload_after_id)
    out: dict[str, Value] = {}
    i = 0
    for name, typ in zip(recipe.names, recipe.types, strict=True):
        n = int(TYPE_FORMATS[typ][0]) if TYPE_FORMATS[typ][0].isdigit() else 1
        out[name] = tuple(flat[i : i + n]) if n > 1 else flat[i]
        i += n
    return out


def text_message(message: str, source: str = "rehab-emulator", level: int = 1) -> bytes:
    """An RTDE text message (protocol 2): message, source, warning level (0 exception … 3 info)."""
    m = message.encode("utf-8")[:255]
    s = source.encode("utf-8")[:255]
    return frame(TEXT_MESSAGE, bytes([len(m)]) + m + bytes([len(s)]) + s + bytes([level]))


_OFFSET = {
    "int": re.compile(rb"reg_offset_int\s*=\s*#\s*int register offset\s*\n\s*(\d+)"),
    "float": re.compile(rb"reg_offset_float\s*=\s*#\s*float register offset\s*\n\s*(\d+)"),
}


def script_register_offsets(script: bytes) -> tuple[int, int]:
    """(int, float) register offsets that ur_rtde injected into its control script (0 or 24)."""
    found = []
    for key in ("int", "float"):
        m = _OFFSET[key].search(script)
        found.append(int(m.group(1)) if m else 0)
    return found[0], found[1]
