"""The controller's DBC: generated exactly from its I/O, or a user's, checked by name."""

from __future__ import annotations

import struct
import sys

import cantools
import numpy as np
import pytest
from rt_support import USER_DBC, pi_controller, wide_controller

from mbd.targets.posix.dbc import DbcError, bus_layout, generate_dbc


def test_generated_dbc_carries_names_units_ranges_and_cycle_time(pi_system):
    db = cantools.database.load_string(generate_dbc(pi_system), "dbc")
    sensors, commands = db.get_message_by_name("pi_in0"), db.get_message_by_name("pi_out0")
    assert sensors.is_fd and commands.is_fd
    assert sensors.senders == ["plant"] and commands.senders == ["pi"]
    assert sensors.cycle_time == commands.cycle_time == 10  # Ts = 10 ms
    r, y = sensors.get_signal_by_name("r"), sensors.get_signal_by_name("y")
    u = commands.get_signal_by_name("u")
    assert (r.unit, y.unit, u.unit) == ("rad", "rad", "N m")
    assert (y.minimum, y.maximum, u.minimum, u.maximum) == (-10, 10, -5, 5)
    assert (r.minimum, r.maximum) == (-sys.float_info.max, sys.float_info.max)  # open
    assert r.comment == "reference"
    assert all(s.is_float and s.length == 64 for s in (r, y, u))


def test_generated_dbc_round_trips_doubles_bit_exactly(pi_system):
    db = cantools.database.load_string(generate_dbc(pi_system), "dbc")
    rng = np.random.default_rng(1)
    for v in [*rng.normal(size=50) * 10.0 ** rng.integers(-300, 300, 50), 5e-324, -0.0]:
        data = db.encode_message("pi_in0", {"r": float(v), "y": 0.0})
        assert data[:8] == struct.pack("<d", v)  # IEEE float64, little endian
        assert db.decode_message("pi_in0", data)["r"] == v


def test_many_signals_spread_over_fd_frames():
    system = wide_controller(19, 3)
    db = cantools.database.load_string(generate_dbc(system), "dbc")
    lengths = {m.name: m.length for m in db.messages}
    assert lengths == {"wide_in0": 64, "wide_in1": 64, "wide_in2": 24, "wide_out0": 24}
    layout = bus_layout(system, generate_dbc(system))
    assert [s.index for f in layout.rx for s in f.signals] == list(range(19))


def test_user_dbc_with_scaled_integers_is_accepted(pi_system):
    layout = bus_layout(pi_system, USER_DBC, source="user.dbc")
    (rx,), (tx,) = layout.rx, layout.tx
    assert (rx.name, tx.name, rx.fd) == ("sensors", "commands", False)
    assert [s.name for s in rx.signals] == ["r", "y"]  # 'status' is not the controller's
    # the saturation range is the DBC range intersected with the model's
    assert (rx.signals[1].minimum, rx.signals[1].maximum) == (-10, 10)
    assert (tx.signals[0].minimum, tx.signals[0].maximum) == (-5, 5)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("SG_ y : 16|16", "SG_ q : 16|16"), "does not carry controller input 'y'"),
        (("SG_ u : 7|16@0-", "SG_ w : 7|16@0-"), "does not carry controller output 'u'"),
        (
            ("SG_ y : 16|16", "SG_ y : 8|16"),
            "frame 'sensors' (0x10), signal 'y': overlaps signal 'r'",
        ),
        (
            ("[-10|10]", "[-100|100]"),
            "signal 'y': minimum -100 is out of the range [-32.768, 32.767]",
        ),
        (("SG_ status : 32|8", "SG_ status : 60|8"), "signal 'status': bits 60..67 leave"),
        (
            ('SG_ status : 32|8@1+ (1,0) [0|255] "" pi', 'SG_ u : 32|8@1+ (1,0) [0|255] "" pi'),
            "frame 'sensors' (0x10): carries controller inputs (r, y) and outputs (u)",
        ),
    ],
)
def test_user_dbc_errors_name_the_signal(pi_system, edit, message):
    _refused(pi_system, USER_DBC.replace(*edit), message)


def _refused(system, text: str, message: str) -> None:
    with pytest.raises(
        DbcError,
        match=message.replace("(", r"\(")
        .replace(")", r"\)")
        .replace("[", r"\[")
        .replace("]", r"\]"),
    ):
        bus_layout(system, text, source="user.dbc")


@pytest.mark.parametrize(
    "edit, message",
    [
        # cantools only warns "Overwriting message" and keeps one of the two
        (
            ("BO_ 17 commands", "BO_ 16 commands"),
            "frame 'commands' (0x10): shares its identifier with frame 'sensors'",
        ),
        (
            ("SG_ y : 16|16@1- (0.001,0) [-10|10]", "SG_ y : 16|16@1- (0,0) [0|0]"),
            "frame 'sensors' (0x10), signal 'y': scale factor 0: every raw value decodes to "
            "the offset 0",
        ),
        (
            ("SG_ y : 16|16@1- (0.001,0) [-10|10]", "SG_ y : 16|1@1+ (1,0) [0|1]"),
            "frame 'sensors' (0x10), signal 'y': its 1 bit (scale 1) carry 2 values in the "
            "range [0, 1], too few for the real-valued controller input 'y'",
        ),
        (  # 16 bits, but a scale so coarse that the range [0, 10] holds only 0 and 10
            ("SG_ y : 16|16@1- (0.001,0) [-10|10]", "SG_ y : 16|16@1+ (10,0) [0|10]"),
            "signal 'y': its 16 bits (scale 10) carry 2 values in the range [0, 10]",
        ),
        (
            (
                'SG_ u : 7|16@0- (0.0002,0) [-5|5] "N m" plant',
                'SG_ u : 0|64@1- (1,0) [-5|5] "N m" plant\n\nSIG_VALTYPE_ 17 u : 1;',
            ),
            "frame 'commands' (0x11), signal 'u': value type IEEE float32 (SIG_VALTYPE_ 1) on "
            "a 64-bit signal",
        ),
    ],
    ids=["shared_identifier", "scale_zero", "one_bit", "coarse_scale", "float32_on_64_bits"],
)
def test_dbc_that_cannot_carry_the_controller_is_refused(pi_system, edit, message):
    """Observation 10 of issue 15: each of these built a target that decoded wrong values."""
    assert edit[0] in USER_DBC
    _refused(pi_system, USER_DBC.replace(*edit), message)


def test_generated_dbc_with_a_float32_value_type_is_refused(pi_system):
    text = generate_dbc(pi_system).replace("SIG_VALTYPE_ 256 r : 2;", "SIG_VALTYPE_ 256 r : 1;")
    _refused(pi_system, text, "frame 'pi_in0' (0x100), signal 'r': value type IEEE float32")
    bus_layout(pi_system, generate_dbc(pi_system))  # the generated one, as it is, is fine


def test_refuses_a_model_without_controller():
    import casadi as ca

    from mbd.system import Continuous, System

    x = ca.SX.sym("x")
    plant = Continuous.from_sx(
        states=["x"], inputs=[], outputs=["x"], x=x, u=[], p=[], xdot=-x, y=x
    )
    with pytest.raises(DbcError, match="model 'lag' has no discrete partition"):
        generate_dbc(System("lag", continuous=plant))


def test_user_dbc_drives_the_built_target(tmp_path):
    """A user DBC builds, and the target's glue uses its frames (cantools packing)."""
    from mbd.targets.posix.build import build

    path = tmp_path / "user.dbc"
    path.write_text(USER_DBC)
    result = build(pi_controller(), tmp_path / "out", dbc=path)
    assert result.info["rx_frames"] == 1 and result.info["tx_frames"] == 1
    glue = (tmp_path / "out" / "pi_rt_glue.c").read_text()
    assert "pi_can_sensors_unpack" in glue and "pi_can_commands_pack" in glue
