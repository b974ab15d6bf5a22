"""Protocol 2.0 framing: the e-Manual's check vectors, stuffing, fragmentation and resync."""

from hypothesis import given
from hypothesis import strategies as st

from armscript.robot import protocol as p


def test_check_vectors_from_the_emanual():
    assert p.instruction_packet(1, p.PING) == bytes.fromhex("FFFFFD0001030001194E")
    read = p.instruction_packet(1, p.READ, bytes([132, 0, 4, 0]))
    assert read[-2:] == bytes.fromhex("1D15")


def test_stuffing_inserts_fd_after_the_header_pattern():
    packet = p.instruction_packet(1, p.WRITE, bytes([116, 0, 0xFF, 0xFF, 0xFD, 0x00]))
    body = packet[7:-2]
    assert b"\xff\xff\xfd\xfd" in body
    assert packet[5] | packet[6] << 8 == len(packet) - 7  # LEN counts the stuffed bytes
    (inst,) = p.PacketReader().feed(packet)
    assert inst.params == bytes([116, 0, 0xFF, 0xFF, 0xFD, 0x00])


@given(st.binary(max_size=60), st.integers(0, 252), st.integers(1, 9))
def test_fragmented_stream_with_noise_yields_the_packet(params, servo_id, chunk):
    packet = p.instruction_packet(servo_id, p.WRITE, params)
    stream = b"\x00\xff\x13" + packet
    reader = p.PacketReader()
    got = []
    for i in range(0, len(stream), chunk):
        got += reader.feed(stream[i:i + chunk])
    assert [(g.id, g.instruction, g.params) for g in got] == [(servo_id, p.WRITE, params)]


def test_corrupt_packet_is_dropped_and_the_next_one_read():
    good = p.instruction_packet(3, p.PING)
    bad = bytearray(good)
    bad[4] ^= 0x01
    reader = p.PacketReader()
    got = reader.feed(bytes(bad) + good)
    assert [g.id for g in got] == [3] and reader.dropped == 1


def test_fast_reply_uses_running_crcs():
    packet = p.fast_status_packet([(0, 1, b"\x01\x02"), (0, 2, b"\x03\x04")])
    length = packet[5] | packet[6] << 8
    assert length == 1 + 2 * (2 + 4)
    first_crc_end = 8 + 4 + 2
    assert packet[first_crc_end - 2:first_crc_end] == p.crc16(packet[:first_crc_end - 2]).to_bytes(2, "little")
    assert packet[-2:] == p.crc16(packet[:-2]).to_bytes(2, "little")
