"""The RTDE wire format of the emulator (pure; the real client's side is test_ur_emulator.py)."""

import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rehablfd.backends.ur5e.emulator import wire
from rehablfd.backends.ur5e.emulator.server import _complete_program, check_loopback
from rehablfd.errors import ParameterError

#: the 58 outputs RTDEReceiveInterface(host) of ur_rtde 1.6.5 sets up (captured on the wire)
RECEIVE_OUTPUTS = (
    b"timestamp,target_q,target_qd,target_qdd,target_current,target_moment,actual_q,actual_qd,actual_current,"
    b"joint_control_output,actual_TCP_pose,actual_TCP_speed,actual_TCP_force,target_TCP_pose,target_TCP_speed,"
    b"actual_digital_input_bits,joint_temperatures,actual_execution_time,robot_mode,joint_mode,safety_mode,"
    b"actual_tool_accelerometer,speed_scaling,target_speed_fraction,actual_momentum,actual_main_voltage,"
    b"actual_robot_voltage,actual_robot_current,actual_joint_voltage,actual_digital_output_bits,runtime_state,"
    b"standard_analog_input0,standard_analog_input1,standard_analog_output0,standard_analog_output1,"
    b"robot_status_bits,safety_status_bits,ft_raw_wrench,payload,payload_cog,payload_inertia,output_int_register_2,"
    b"output_int_register_12,output_int_register_13,output_int_register_14,output_int_register_15,"
    b"output_int_register_16,output_int_register_17,output_int_register_18,output_int_register_19,"
    b"output_double_register_12,output_double_register_13,output_double_register_14,output_double_register_15,"
    b"output_double_register_16,output_double_register_17,output_double_register_18,output_double_register_19,"
)


def test_every_output_the_receive_interface_asks_for_is_served():
    names = wire.names_of(RECEIVE_OUTPUTS)
    recipe = wire.output_recipe(1, names)
    assert len(names) == 58 and recipe.valid
    # ur_rtde's own sizes: 6-vectors of doubles, 3-vectors for these, 64-bit digital bits
    assert recipe.types[names.index("payload_cog")] == "VECTOR3D"
    assert recipe.types[names.index("actual_digital_input_bits")] == "UINT64"
    assert recipe.types[names.index("runtime_state")] == "UINT32"
    assert recipe.types[names.index("joint_mode")] == "VECTOR6INT32"


def test_unknown_and_taken_names_are_refused_as_the_controller_does():
    assert wire.output_recipe(1, ["timestamp", "no_such_output"]).types == ("DOUBLE", "NOT_FOUND")
    rec = wire.input_recipe(
        2, ["input_int_register_0", "input_double_register_0"], in_use={"input_int_register_0"}
    )
    assert rec.types == ("IN_USE", "DOUBLE") and not rec.valid
    assert rec.setup_reply() == b"\x02IN_USE,DOUBLE"


def test_messages_are_framed_with_the_size_including_the_header():
    msg = wire.frame(wire.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2))
    assert msg == b"\x00\x05V\x00\x02"  # the very bytes ur_rtde sends first
    buf = bytearray(msg + msg[:3])
    assert wire.split_messages(buf) == [(ord("V"), b"\x00\x02")]
    assert bytes(buf) == msg[:3]  # an incomplete message stays in the buffer
    with pytest.raises(wire.WireError):
        wire.split_messages(bytearray(b"\x00\x02V"))


@given(
    st.integers(-(2**31), 2**31 - 1),
    st.lists(st.floats(allow_nan=False, width=64), min_size=8, max_size=8),
)
def test_an_input_package_round_trips(cmd, doubles):
    names = ["input_int_register_0", *[f"input_double_register_{i}" for i in range(8)]]
    rec = wire.input_recipe(13, names)
    values = {
        "input_int_register_0": cmd,
        **{f"input_double_register_{i}": v for i, v in enumerate(doubles)},
    }
    payload = wire.pack_data(rec, values)[wire.HEADER_SIZE :]
    assert payload[0] == 13
    assert wire.unpack_data(rec, payload[1:]) == values
    with pytest.raises(wire.WireError):
        wire.unpack_data(rec, payload[1:-1])


def test_the_register_offsets_are_read_from_the_uploaded_script():
    script = (
        b"def rtde_control():\n    global reg_offset_float = # float register offset\n24"
        b"    global reg_offset_int = # int register offset\n24    x = 1\nend\n"
    )
    assert wire.script_register_offsets(script) == (24, 24)
    program, rest = _complete_program(script + b"tail")
    assert program == script and rest == b"tail"
    assert _complete_program(script[:-4])[0] is None  # not complete before its top-level end


@pytest.mark.parametrize("host", ["10.0.0.2", "0.0.0.0", "::1", "localhost", "192.168.56.101"])
def test_only_loopback_ipv4_is_served(host):
    with pytest.raises(ParameterError):
        check_loopback(host)
    assert check_loopback("127.0.0.42") == "127.0.0.42"
