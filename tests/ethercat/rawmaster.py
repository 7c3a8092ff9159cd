"""A minimal EtherCAT master written from raw frames (ETG.1000.4/.6, CiA 301/402), for tests.

Independent of the project's code on both sides (no pysoem, no runtime.virtual): it
builds every datagram with `struct` from the standard's layouts, so a third party's
reading of the protocol is what the virtual drives must answer. It does what a master
needs for a bring-up: count the slaves, set station addresses, read the SII, set up the
mailbox, write a PDO mapping by SDO, walk SDO Information, program SyncManagers and
FMMUs, step the AL state machine, exchange process data with LRW.
"""

from __future__ import annotations

import select
import socket
import struct
import time

ETHERTYPE = 0x88A4
APRD, APWR, FPRD, FPWR, BRD, BWR, LRW = 1, 2, 4, 5, 7, 8, 12
PACKET_OUTGOING = 4
MBX_OUT, MBX_IN, MBX_SIZE = 0x1000, 0x1080, 128  # from the SII's standard mailbox words


class RawMaster:
    def __init__(self, ifname: str, timeout_s: float = 0.5) -> None:
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETHERTYPE))
        self.sock.bind((ifname, ETHERTYPE))
        self.timeout_s, self.index, self.counter = timeout_s, 0, {}

    def close(self) -> None:
        self.sock.close()

    # -- frames ------------------------------------------------------------------------

    def datagram(self, cmd: int, adp: int, ado: int, data: bytes) -> tuple[bytes, int]:
        """Send one datagram in one frame; returns (data, working counter) of the reply."""
        self.index = (self.index + 1) & 0xFF
        body = struct.pack("<BBHHHH", cmd, self.index, adp & 0xFFFF, ado & 0xFFFF, len(data), 0) + data + b"\x00\x00"
        frame = b"\xff" * 6 + b"\x02\x00\x00\x00\x00\x01" + struct.pack(">H", ETHERTYPE)
        frame += struct.pack("<H", len(body) | 0x1000) + body
        self.sock.send(frame.ljust(60, b"\x00"))
        deadline = time.monotonic() + self.timeout_s
        while (left := deadline - time.monotonic()) > 0:
            if not select.select([self.sock], [], [], left)[0]:
                break
            reply, address = self.sock.recvfrom(2048)
            if address[2] == PACKET_OUTGOING or reply[12:14] != b"\x88\xa4" or reply[17] != self.index:
                continue
            size = struct.unpack_from("<H", reply, 22)[0] & 0x07FF
            return reply[26:26 + size], struct.unpack_from("<H", reply, 26 + size)[0]
        raise TimeoutError(f"no reply to datagram {cmd} at 0x{ado:04X}")

    def write(self, station: int, ado: int, data: bytes) -> None:
        _, wkc = self.datagram(FPWR, station, ado, data)
        assert wkc == 1, f"FPWR 0x{ado:04X} to 0x{station:04X}: working counter {wkc}"

    def read(self, station: int, ado: int, size: int) -> bytes:
        data, wkc = self.datagram(FPRD, station, ado, bytes(size))
        assert wkc == 1, f"FPRD 0x{ado:04X} from 0x{station:04X}: working counter {wkc}"
        return data

    # -- SII ---------------------------------------------------------------------------------

    def sii_words(self, station: int, word: int, count: int) -> bytes:
        out = b""
        while len(out) < 2 * count:
            self.write(station, 0x0502, struct.pack("<HI", 0x0100, word + len(out) // 2))  # read command
            for _ in range(100):
                if not struct.unpack("<H", self.read(station, 0x0502, 2))[0] & 0x8000:  # not busy
                    break
            out += self.read(station, 0x0508, 8)[:8]
        return out[:2 * count]

    def sii_name(self, station: int) -> str:
        """The string the general category names (ETG.2010: category 30 byte 3, strings 10)."""
        word, strings, name_index = 0x40, [], 0
        while True:
            kind, length = struct.unpack("<HH", self.sii_words(station, word, 2))
            if kind == 0xFFFF:
                break
            data = self.sii_words(station, word + 2, length)
            if kind == 10:
                at = 1
                for _ in range(data[0]):
                    strings.append(data[at + 1:at + 1 + data[at]].decode("ascii"))
                    at += 1 + data[at]
            elif kind == 30:
                name_index = data[3]
            word += 2 + length
        return strings[name_index - 1]

    # -- AL state --------------------------------------------------------------------------

    def request_state(self, station: int, state: int) -> int:
        self.write(station, 0x0120, struct.pack("<H", state))
        for _ in range(200):
            status = struct.unpack("<H", self.read(station, 0x0130, 2))[0]
            if status & 0x0F == state or status & 0x10:
                return status
        return status

    # -- mailbox ---------------------------------------------------------------------------

    def mailbox(self, station: int, kind: int, body: bytes) -> bytes:
        """One mailbox request (SM0), its response (SM1) without the 6-byte header."""
        self.counter[station] = self.counter.get(station, 0) % 7 + 1
        request = struct.pack("<HHBB", len(body), 0, 0, kind | self.counter[station] << 4) + body
        self.write(station, MBX_OUT, request.ljust(MBX_SIZE, b"\x00"))
        for _ in range(200):
            if self.read(station, 0x0800 + 8 + 5, 1)[0] & 0x08:  # SM1 status: mailbox full
                response = self.read(station, MBX_IN, MBX_SIZE)
                length = struct.unpack_from("<H", response)[0]
                return response[6:6 + length]
        raise TimeoutError("no mailbox response")

    def sdo_download(self, station: int, index: int, subindex: int, data: bytes) -> None:
        command = 0x23 | (4 - len(data)) << 2  # expedited, size indicated
        reply = self.mailbox(station, 0x03, struct.pack("<HBHB", 0x2000, command, index, subindex)
                             + data.ljust(4, b"\x00"))
        assert reply[2] == 0x60, f"SDO download 0x{index:04X}:{subindex} refused: {reply.hex()}"

    def sdo_upload(self, station: int, index: int, subindex: int) -> bytes:
        reply = self.mailbox(station, 0x03, struct.pack("<HBHB", 0x2000, 0x40, index, subindex) + bytes(4))
        assert reply[2] & 0xE3 == 0x43, f"SDO upload 0x{index:04X}:{subindex}: not expedited: {reply.hex()}"
        return reply[6:10 - ((reply[2] >> 2) & 0x03)]

    def od_list(self, station: int) -> list[int]:
        """SDO Information: get OD list, all objects (opcode 0x01, list type 1)."""
        reply = self.mailbox(station, 0x03, struct.pack("<HBBHH", 0x8000, 0x01, 0, 0, 0x0001))
        assert reply[1] >> 4 == 8 and reply[2] & 0x7F == 0x02, reply.hex()
        return list(struct.unpack_from(f"<{(len(reply) - 8) // 2}H", reply, 8))

    def object_name(self, station: int, index: int) -> str:
        """SDO Information: get object description (opcode 0x03)."""
        reply = self.mailbox(station, 0x03, struct.pack("<HBBHH", 0x8000, 0x03, 0, 0, index))
        assert reply[2] & 0x7F == 0x04, reply.hex()
        return reply[12:].decode("ascii")
