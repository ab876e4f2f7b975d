"""The Tello twin's pieces without a network: the SDK grammar, the state string, the firmware's command
logic on a simulated reading, and the H.264 packetiser (decodable by PyAV, as djitellopy decodes it)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_land.tello.firmware import AUTO_LAND_S, TAKEOFF_HEIGHT, Firmware, Reading
from marl_land.tello.protocol import Command, parse, state_string


@pytest.mark.parametrize(
    ("text", "name", "args"),
    [
        ("command", "command", ()),
        ("forward 50", "forward", (50,)),
        ("cw 90", "cw", (90,)),
        ("go 100 -20 0 50", "go", (100, -20, 0, 50)),
        ("rc -100 0 100 5", "rc", (-100, 0, 100, 5)),
        ("speed 10", "speed", (10,)),
        ("battery?", "battery?", ()),
        (" takeoff \r\n", "takeoff", ()),
    ],
)
def test_valid_commands_parse(text, name, args):
    cmd = parse(text.encode())
    assert isinstance(cmd, Command) and (cmd.name, cmd.args) == (name, args)
    assert cmd.replies == (name != "rc")


@pytest.mark.parametrize(
    "text",
    [
        "bogus", "forward", "forward 19", "forward 501", "forward 5.5", "forward x", "back 50 50", "cw 0",
        "cw 361", "ccw -5", "go 10 10 10 50", "go 600 0 0 50", "go 100 0 0 5", "go 1 2 3", "speed 101",
        "speed", "takeoff now", "battery? 1", "flip l", "curve 20 20 20 40 40 40 50", "forward nan",
        "forward inf", "forward 1e9",
    ],
)  # fmt: skip
def test_bad_commands_get_an_error_reply(text):
    reply = parse(text.encode())
    assert isinstance(reply, str) and reply.startswith("error")


@pytest.mark.parametrize("text", ["rc 1 2 3", "rc 1 2 3 4 5", "rc 101 0 0 0", "rc a b c d", "rc 1.5 0 0 0"])
def test_a_bad_rc_is_dropped(text):
    assert parse(text.encode()) is None


def test_non_ascii_and_empty():
    assert parse(b"\xff\xfe forward 50").startswith("error")
    assert parse(b"   ").startswith("error")
    assert parse(b"") is None


@settings(max_examples=3000, deadline=None)
@given(st.one_of(st.binary(max_size=400), st.text(max_size=80).map(str.encode)))
@pytest.mark.slow
def test_fuzz_parse_never_raises(data):
    out = parse(data)
    assert out is None or isinstance(out, Command) or out.startswith("error")
    if isinstance(out, Command):
        # what parses is a known command whose arguments are in range
        assert (
            out.name in {"rc", "command", "takeoff", "land", "emergency", "stop", "keepalive"}
            or out.args
            or (out.name.endswith("?") or out.name.startswith("stream"))
        )


FIELDS = {
    "pitch": -1.4, "roll": 2.6, "yaw": -90.2, "vgx": 5.0, "vgy": 0.0, "vgz": -1.0, "templ": 60, "temph": 63,
    "tof": 81.2, "h": 80.6, "bat": 97, "baro": 0.8123, "time": 12.0, "agx": 1.234, "agy": -2.0,
    "agz": -1000.4,
}  # fmt: skip


def test_state_string_is_the_tellos_and_djitellopy_parses_it():
    text = state_string(FIELDS)
    assert text.startswith("pitch:-1;roll:3;yaw:-90;vgx:5;vgy:0;vgz:-1;templ:60;temph:63;tof:81;h:81;bat:97;")
    assert text.endswith("baro:0.81;time:12;agx:1.23;agy:-2.00;agz:-1000.40;\r\n")
    djitellopy = pytest.importorskip("djitellopy")
    state = djitellopy.Tello.parse_state(text)
    assert state["tof"] == 81 and state["agz"] == pytest.approx(-1000.4) and isinstance(state["bat"], int)


def _reading(t, z=0.0, mode="landed", yaw=0.0, v=(0.0, 0.0, 0.0)):
    return Reading(t, (0.0, 0.0, z), v, yaw, 0.0, mode)


READS = {"battery?": "100"}


def test_firmware_needs_sdk_mode_then_takes_off():
    fw = Firmware()
    fw.submit(parse(b"takeoff"), "client")
    fw.step(_reading(0.0), READS)
    assert fw.replies == [("client", "error Not in SDK mode (send 'command' first)")]
    fw.replies.clear()
    fw.submit(parse(b"command"), "client")
    fw.submit(parse(b"takeoff"), "client")
    rc = fw.step(_reading(0.1), READS)
    assert fw.replies == [("client", "ok")] and rc[2] > 0.2  # motors start
    fw.replies.clear()
    rc = fw.step(_reading(0.2, z=0.1, mode="flying"), READS)
    assert rc[2] > 0 and not fw.replies
    fw.submit(parse(b"forward 50"), "client")
    fw.step(_reading(0.3, z=0.2, mode="flying"), READS)
    assert fw.replies == [("client", "error Busy: takeoff")]
    fw.replies.clear()
    fw.step(_reading(0.4, z=TAKEOFF_HEIGHT, mode="flying"), READS)
    assert fw.replies == [("client", "ok")]


def test_firmware_moves_along_the_heading_and_answers_when_there():
    fw = Firmware(sdk_mode=True)
    yaw = math.radians(90)  # facing +y
    fw.submit(parse(b"right 50"), "c")
    rc = fw.step(_reading(0.0, z=1.0, mode="flying", yaw=yaw), READS)
    assert rc[0] > 0.3 and abs(rc[1]) < 1e-9  # right stick only
    assert fw.task.target == pytest.approx((0.5, 0.0, 1.0))  # right of +y is +x
    fw.step(Reading(0.1, (0.495, 0.0, 1.0), (0.0, 0.0, 0.0), yaw, 0.0, "flying"), READS)
    assert fw.replies == [("c", "ok")]


def test_firmware_rc_holds_ignored_when_landed_and_auto_land():
    fw = Firmware(sdk_mode=True)
    fw.submit(parse(b"rc 0 0 80 0"), "c")
    assert fw.step(_reading(0.0), READS) == (0.0, 0.0, 0.0, 0.0)  # landed: rc does not take off
    fw.submit(parse(b"rc 10 -20 30 40"), "c")
    assert fw.step(_reading(1.0, z=1.0, mode="flying"), READS) == pytest.approx((0.1, -0.2, 0.3, 0.4))
    assert fw.step(_reading(1.1, z=1.0, mode="flying"), READS) == pytest.approx((0.1, -0.2, 0.3, 0.4))
    rc = fw.step(_reading(1.0 + AUTO_LAND_S + 0.1, z=1.0, mode="flying"), READS)
    assert fw.task.name == "auto-land" and rc[2] < 0 and not fw.replies


def test_firmware_emergency_and_reads():
    fw = Firmware(sdk_mode=True)
    fw.submit(parse(b"battery?"), "c")
    fw.submit(parse(b"emergency"), "c")
    fw.step(_reading(0.0, z=1.0, mode="flying"), READS)
    assert fw.replies == [("c", "100"), ("c", "ok")] and fw.kill_requested and fw.emergency_in_flight


def test_video_packets_are_tello_sized_and_decode_to_720p():
    av = pytest.importorskip("av")
    from marl_land.tello.video import PACKET_SIZE, Encoder, packets

    enc = Encoder(960, 720)
    dec = av.CodecContext.create("h264", "r")
    decoded = []
    yy, xx = np.mgrid[0:720, 0:960]
    base = np.stack([xx * 255 // 959, yy * 255 // 719, (xx + yy) % 256], axis=2).astype(np.uint8)
    base[300:420, 400:560] = (250, 30, 30)  # a red block on smooth gradients
    for i in range(12):
        data = enc.encode(np.roll(base, 8 * i, axis=1))
        chunks = list(packets(data))
        assert all(len(c) == PACKET_SIZE for c in chunks[:-1]) and 0 < len(chunks[-1]) <= PACKET_SIZE
        assert b"".join(chunks) == data and data.startswith(b"\x00\x00\x00\x01")  # Annex B
        for chunk in chunks:
            for packet in dec.parse(chunk):
                decoded += [f.to_ndarray(format="rgb24") for f in dec.decode(packet)]
    assert len(decoded) >= 10 and decoded[0].shape == (720, 960, 3)
    # lossy, but the picture survives
    assert np.abs(decoded[0].astype(int) - base.astype(int)).mean() < 8
