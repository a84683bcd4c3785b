"""Protocol 2.0 wire format: CRC against the e-Manual, byte stuffing, the packet parser, and the
SDK's own encoder agreeing with ours."""

from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.hw.dynamixel.protocol import (
    INST,
    PacketReader,
    crc16,
    describe_hardware_error,
    describe_status_error,
    instruction_packet,
    status_packet,
    stuff,
    unstuff,
)

# ROBOTIS e-Manual, Protocol 2.0, "Ping" example: instruction packet for ID 1.
EMANUAL_PING_ID1 = bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
# e-Manual "Read" example: read Present_Position (132, 4 bytes) of ID 1.
EMANUAL_READ_ID1 = bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")


def test_crc_matches_emanual_ping_example():
    assert crc16(EMANUAL_PING_ID1[:-2]) == 0x4E19
    assert instruction_packet(1, INST["PING"]) == EMANUAL_PING_ID1


def test_crc_matches_emanual_read_example():
    assert instruction_packet(1, INST["READ"], bytes([0x84, 0, 4, 0])) == EMANUAL_READ_ID1


def test_crc_agrees_with_the_sdk_table():
    from dynamixel_sdk import PacketHandler

    ph = PacketHandler(2.0)
    data = bytes(range(256)) * 3
    assert crc16(data) == ph.updateCRC(0, list(data), len(data))


def test_stuffing_example():
    assert stuff(b"\x03\xff\xff\xfd\x01") == b"\x03\xff\xff\xfd\xfd\x01"
    assert unstuff(b"\x03\xff\xff\xfd\xfd\x01") == b"\x03\xff\xff\xfd\x01"


# bytes drawn mostly from FF and FD, so header-like runs (FF FF FD, FF FF FD FD) are common
BODY = st.lists(st.sampled_from([0xFF, 0xFF, 0xFD, 0xFD, 0x00, 0x55]) | st.integers(0, 255),
                max_size=64).map(bytes)


@settings(max_examples=300, deadline=None)
@given(BODY)
def test_stuffing_round_trip(body):
    s = stuff(body)
    assert unstuff(s) == body
    # every FF FF FD in the stuffed body is followed by FD: no header can appear inside
    hits = [i for i in range(len(s) - 2) if s[i:i + 3] == b"\xff\xff\xfd"]
    assert all(s[i + 3:i + 4] == b"\xfd" for i in hits)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 252), st.sampled_from(sorted(v for k, v in INST.items() if k != "STATUS")),
       BODY)
def test_packet_round_trip_through_parser_and_sdk(dxl_id, inst, params):
    from dynamixel_sdk import PacketHandler

    pkt = instruction_packet(dxl_id, inst, params)
    got = PacketReader().feed(b"\x00\xfd" + pkt)
    assert len(got) == 1 and got[0].dxl_id == dxl_id and got[0].inst == inst
    assert got[0].params == params
    # the SDK's txPacket builds the same bytes (stuffing and CRC) for the same packet
    ph = PacketHandler(2.0)
    tx = [0] * 7 + [inst] + list(params) + [0, 0]
    tx[4] = dxl_id
    tx[5], tx[6] = (len(params) + 3) & 0xFF, (len(params) + 3) >> 8
    tx = ph.addStuffing(tx)
    n = tx[5] | (tx[6] << 8)
    tx[:4] = [0xFF, 0xFF, 0xFD, 0x00]
    crc = ph.updateCRC(0, tx, n + 5)
    assert bytes(tx[:n + 5]) + crc.to_bytes(2, "little") == pkt


def test_parser_drops_bad_crc_and_splits_stream():
    a = status_packet(3, 0, b"\x01\x02")
    b = status_packet(4, 0x80, b"")
    bad = a[:-1] + bytes([a[-1] ^ 1])
    r = PacketReader()
    out = r.feed(bad + a[:5]) + r.feed(a[5:] + b)
    assert [(p.dxl_id, p.error, p.params) for p in out] == [(3, 0, b"\x01\x02"), (4, 0x80, b"")]
    assert r.bad_crc == 1


def test_error_words():
    assert describe_status_error(0) == "ok"
    assert describe_status_error(0x80 | 6) == "data limit error, hardware error alert"
    assert describe_hardware_error(1 << 5) == "overload"
