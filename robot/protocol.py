"""Dynamixel Protocol 2.0 framing for the device side (the emulator), on top of the SDK's own
CRC and byte-stuffing code (``Protocol2PacketHandler.updateCRC/addStuffing/removeStuffing``).

Packet: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params... | CRC_L CRC_H``; LEN counts INST, the
params (after stuffing) and the CRC. Status packets use INST 0x55 and an error byte before params.
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamixel_sdk import robotis_def as rd
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = rd.BROADCAST_ID
MAX_ID = rd.MAX_ID
MAX_PACKET_LENGTH = 1024 + 256  # longest instruction packet we accept before resynchronising

PING, READ, WRITE, REG_WRITE, ACTION = rd.INST_PING, rd.INST_READ, rd.INST_WRITE, rd.INST_REG_WRITE, rd.INST_ACTION
FACTORY_RESET, REBOOT, CLEAR, STATUS = rd.INST_FACTORY_RESET, rd.INST_REBOOT, rd.INST_CLEAR, rd.INST_STATUS
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = rd.INST_SYNC_READ, rd.INST_SYNC_WRITE, rd.INST_FAST_SYNC_READ
BULK_READ, BULK_WRITE, FAST_BULK_READ = rd.INST_BULK_READ, rd.INST_BULK_WRITE, rd.INST_FAST_BULK_READ

INSTRUCTION_NAMES = {
    PING: "PING", READ: "READ", WRITE: "WRITE", REG_WRITE: "REG_WRITE", ACTION: "ACTION",
    FACTORY_RESET: "FACTORY_RESET", REBOOT: "REBOOT", CLEAR: "CLEAR", SYNC_READ: "SYNC_READ",
    SYNC_WRITE: "SYNC_WRITE", FAST_SYNC_READ: "FAST_SYNC_READ", BULK_READ: "BULK_READ",
    BULK_WRITE: "BULK_WRITE", FAST_BULK_READ: "FAST_BULK_READ",
}

# Error numbers of the status packet (bits 6-0); bit 7 is the Alert flag.
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE = 1, 2, 3, 4
ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 5, 6, 7
ERR_ALERT = 0x80

_PH = Protocol2PacketHandler()


def crc16(data, crc: int = 0) -> int:
    """CRC-16 (poly 0x8005) of ``data``, continuing from ``crc``: the SDK's own table code."""
    return _PH.updateCRC(crc, data, len(data))


@dataclass(frozen=True)
class Instruction:
    """A received instruction packet, unstuffed."""

    id: int
    instruction: int
    params: bytes

    @property
    def name(self) -> str:
        return INSTRUCTION_NAMES.get(self.instruction, f"0x{self.instruction:02X}")


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A stuffed status packet with its CRC."""
    length = len(params) + 4
    packet = list(HEADER) + [servo_id, length & 0xFF, length >> 8, STATUS, error] + list(params) + [0, 0]
    packet = _PH.addStuffing(packet)
    crc = crc16(packet[:-2])
    packet[-2], packet[-1] = crc & 0xFF, crc >> 8
    return bytes(packet)


def fast_status_packet(segments: list[tuple[int, int, bytes]]) -> bytes:
    """One Fast Sync/Bulk Read reply: ``FF FF FD 00 FE LEN 55 |ERR ID DATA CRC|...``, unstuffed.

    Each device's CRC is the running CRC of every byte before it; the last one is the packet's.
    """
    length = 1 + sum(len(data) + 4 for _, _, data in segments)
    out = bytearray(HEADER + bytes([BROADCAST_ID, length & 0xFF, length >> 8, STATUS]))
    for error, servo_id, data in segments:
        out += bytes([error, servo_id]) + data
        crc = crc16(out)
        out += bytes([crc & 0xFF, crc >> 8])
    return bytes(out)


def instruction_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A stuffed instruction packet (for tests and tools; the runtime sends through the SDK)."""
    length = len(params) + 3
    packet = list(HEADER) + [servo_id, length & 0xFF, length >> 8, instruction] + list(params) + [0, 0]
    packet = _PH.addStuffing(packet)
    crc = crc16(packet[:-2])
    packet[-2], packet[-1] = crc & 0xFF, crc >> 8
    return bytes(packet)


class PacketReader:
    """Splits a byte stream into instruction packets: finds headers, checks CRCs, unstuffs.

    Corrupt, truncated or oversized packets are dropped, as a servo drops them; the reader then
    resynchronises on the next header. ``dropped`` counts them.
    """

    def __init__(self):
        self.buffer = bytearray()
        self.dropped = 0

    def feed(self, data: bytes) -> list[Instruction]:
        self.buffer += data
        out: list[Instruction] = []
        while True:
            start = self.buffer.find(HEADER)
            if start < 0:
                # keep a possible partial header at the end
                keep = 3 if len(self.buffer) >= 3 else len(self.buffer)
                del self.buffer[: len(self.buffer) - keep]
                return out
            if start:
                del self.buffer[:start]
            if len(self.buffer) < 7:
                return out
            length = self.buffer[5] | (self.buffer[6] << 8)
            if length < 3 or length > MAX_PACKET_LENGTH:
                self.dropped += 1
                del self.buffer[:1]
                continue
            total = 7 + length
            if len(self.buffer) < total:
                return out
            raw = list(self.buffer[:total])
            crc = raw[-2] | (raw[-1] << 8)
            if crc16(raw[:-2]) != crc:
                self.dropped += 1
                del self.buffer[:1]
                continue
            del self.buffer[:total]
            raw = _PH.removeStuffing(raw)
            length = raw[5] | (raw[6] << 8)
            out.append(Instruction(id=raw[4], instruction=raw[7], params=bytes(raw[8:8 + length - 3])))

    def discard(self) -> None:
        """Forget a partial packet (after an inter-byte gap, as a servo does)."""
        self.buffer.clear()
