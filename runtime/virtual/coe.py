"""CoE for a virtual drive: its object dictionary and the SDO server (ETG.1000.6 5.6).

The server answers exactly the SDO services SOEM's `ecx_SDOread` / `ecx_SDOwrite` use:
expedited and normal upload and download, segmented upload and download, each with
and without complete access (CA), and aborts with CiA 301 abort codes. In a CA transfer
starting at subindex 0, subindex 0 travels as a UINT8 plus a padding byte (SOEM's
`ec_PDOassignt`, pysoem's `struct.pack("<BxH", ...)`).

Mailbox frame: header (length UINT16, address UINT16, channel/priority UINT8,
type | counter << 4 UINT8), CoE header UINT16 (service << 12), then the SDO command
byte, index UINT16, subindex UINT8 and data.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

MBX_HEADER = 6
MBX_TYPE_ERR, MBX_TYPE_COE = 0x00, 0x03
COE_SDO_REQUEST, COE_SDO_RESPONSE, COE_SDO_INFO = 2, 3, 8

# CiA 301 / CiA 402 object indices the drive's PDO handling knows (the drive's own table)
RX_ASSIGN, TX_ASSIGN = 0x1C12, 0x1C13  # SM2 / SM3 PDO assignment
RX_MAPPINGS, TX_MAPPINGS = range(0x1600, 0x1800), range(0x1A00, 0x1C00)

# CiA 301 SDO abort codes
ABORT_TOGGLE = 0x05030000
ABORT_COMMAND = 0x05040001
ABORT_UNSUPPORTED_ACCESS = 0x06010000
ABORT_READ_ONLY = 0x06010002
ABORT_SUB0_NOT_ZERO = 0x06010003
ABORT_NO_OBJECT = 0x06020000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_TOO_LONG = 0x06040042
ABORT_LENGTH = 0x06070010
ABORT_NO_SUBINDEX = 0x06090011
ABORT_VALUE_RANGE = 0x06090030
ABORT_STATE = 0x08000022


class SdoAbort(Exception):
    """An SDO request the drive refuses; `code` is the CiA 301 abort code."""

    def __init__(self, code: int) -> None:
        super().__init__(f"SDO abort 0x{code:08X}")
        self.code = code


@dataclass(slots=True)
class Entry:
    """One subindex: a struct format character, its value and access."""

    fmt: str  # "B", "b", "H", "h", "I", "i"
    value: int = 0
    writable: bool = False
    mappable: bool = False
    name: str = ""

    @property
    def size(self) -> int:
        return struct.calcsize("<" + self.fmt)

    def pack(self) -> bytes:
        return struct.pack("<" + self.fmt, self.value)


def _array(fmt: str, values: list[int], capacity: int, writable: bool) -> dict[int, Entry]:
    obj = {0: Entry("B", len(values), writable, name="Number of entries")}
    for sub in range(1, capacity + 1):
        obj[sub] = Entry(fmt, values[sub - 1] if sub <= len(values) else 0, writable, name=f"SubIndex {sub:03d}")
    return obj


def mapping_fields(entry: int) -> tuple[int, int, int]:
    """(index, subindex, bit length) of a UINT32 PDO mapping entry (CiA 301 7.4.8.1)."""
    return entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF


# the drive's objects: index -> name (CiA 301, CiA 402)
OBJECT_NAMES = {
    0x1000: "Device type", 0x1018: "Identity", 0x1C00: "Sync manager type", RX_ASSIGN: "RxPDO assign",
    TX_ASSIGN: "TxPDO assign", 0x1600: "RxPDO mapping 1", 0x1A00: "TxPDO mapping 1", 0x603F: "Error code",
    0x6040: "Controlword", 0x6041: "Statusword", 0x605A: "Quick stop option code",
    0x6060: "Modes of operation", 0x6061: "Modes of operation display", 0x6064: "Position actual value",
    0x606C: "Velocity actual value", 0x6071: "Target torque", 0x6076: "Motor rated torque",
    0x6077: "Torque actual value", 0x607A: "Target position", 0x60B2: "Torque offset",
    0x6502: "Supported drive modes",
}


@dataclass
class ObjectDictionary:
    """The objects of a CiA 402 drive in CST mode; `objects[index][subindex]`.

    Power-on PDO mapping is the drive's default (controlword + target position out,
    statusword + position in), so the master must write the CST mapping of `pdo`.
    """

    vendor_id: int
    product_code: int
    revision: int
    serial: int
    rated_torque_mnm: int  # 0x6076, mN*m
    quick_stop_option: int = 2  # 0x605A: 2 = stop on the quick stop ramp, then switch on disabled
    complete_access_ignored: bool = False  # imitates a slave that acknowledges CA downloads, keeps nothing
    complete_access_refused: bool = False  # imitates a slave that aborts CA downloads (announced or not)
    objects: dict[int, dict[int, Entry]] = field(default_factory=dict)
    mapping_version: int = 0  # counts changes of the PDO mapping or assignment

    def __post_init__(self) -> None:
        o = self.objects
        o[0x1000] = {0: Entry("I", 0x00020192)}  # device type: CiA 402 servo drive
        o[0x1018] = _array("I", [self.vendor_id, self.product_code, self.revision, self.serial], 4, False)
        o[0x1C00] = _array("B", [1, 2, 3, 4], 4, False)  # SM0..3: mbx out, mbx in, outputs, inputs
        o[RX_ASSIGN] = _array("H", [0x1600], 2, True)
        o[TX_ASSIGN] = _array("H", [0x1A00], 2, True)
        o[0x1600] = _array("I", [0x60400010, 0x607A0020], 8, True)
        o[0x1A00] = _array("I", [0x60410010, 0x60640020], 8, True)
        for index, fmt, out in ((0x6040, "H", True), (0x6071, "h", True), (0x60B2, "h", True), (0x6060, "b", True),
                                (0x607A, "i", True), (0x6041, "H", False), (0x6064, "i", False),
                                (0x606C, "i", False), (0x6077, "h", False), (0x603F, "H", False),
                                (0x6061, "b", False)):
            o[index] = {0: Entry(fmt, 0, writable=out, mappable=True)}
        o[0x6076] = {0: Entry("I", self.rated_torque_mnm, writable=True)}
        o[0x605A] = {0: Entry("h", self.quick_stop_option, writable=True)}
        o[0x6502] = {0: Entry("I", 1 << 9)}  # supported modes: bit 9 = CST
        for index, obj in o.items():
            if len(obj) == 1:
                obj[0].name = OBJECT_NAMES[index]

    def entry(self, index: int, subindex: int) -> Entry:
        if index not in self.objects:
            raise SdoAbort(ABORT_NO_OBJECT)
        if subindex not in self.objects[index]:
            raise SdoAbort(ABORT_NO_SUBINDEX)
        return self.objects[index][subindex]

    # -- PDO mapping ---------------------------------------------------------------

    def assigned_entries(self, assign_index: int) -> list[Entry]:
        """The mapped objects of the PDOs an assignment object lists, in order."""
        entries = []
        assign = self.objects[assign_index]
        for n in range(1, assign[0].value + 1):
            mapping = self.objects.get(assign[n].value)
            if mapping is None:
                continue
            for sub in range(1, mapping[0].value + 1):
                index, subindex, _ = mapping_fields(mapping[sub].value)
                entries.append(self.objects[index][subindex])
        return entries

    def pdo_size(self, assign_index: int) -> int:
        return sum(e.size for e in self.assigned_entries(assign_index))

    def _check_mapping(self, mapping_index: int, count: int) -> None:
        bits = 0
        for sub in range(1, count + 1):
            index, subindex, length = mapping_fields(self.objects[mapping_index][sub].value)
            target = self.objects.get(index, {}).get(subindex)
            if target is None or not target.mappable or target.size * 8 != length:
                raise SdoAbort(ABORT_NOT_MAPPABLE)
            bits += length
        if bits > 8 * 64:
            raise SdoAbort(ABORT_PDO_TOO_LONG)

    def _check_assignment(self, assign_index: int, count: int) -> None:
        allowed = RX_MAPPINGS if assign_index == RX_ASSIGN else TX_MAPPINGS
        for sub in range(1, count + 1):
            if self.objects[assign_index][sub].value not in allowed:
                raise SdoAbort(ABORT_VALUE_RANGE)

    # -- SDO access ------------------------------------------------------------------

    def upload(self, index: int, subindex: int, complete: bool) -> bytes:
        """The bytes of one subindex, or of the whole object from `subindex` (CA)."""
        if not complete:
            return self.entry(index, subindex).pack()
        self.entry(index, 0)
        obj = self.objects[index]
        if len(obj) == 1:
            return obj[0].pack()
        data = obj[0].pack() + b"\x00" if subindex == 0 else b""  # sub 0 padded to 16 bits
        for sub in range(1, obj[0].value + 1):
            data += obj[sub].pack()
        return data

    def download(self, index: int, subindex: int, data: bytes, complete: bool, pdo_config_allowed: bool) -> None:
        """Write one subindex, or the object from `subindex` on (CA); checks sizes and rules."""
        self.entry(index, subindex)
        is_pdo_object = index in (RX_ASSIGN, TX_ASSIGN) or 0x1600 <= index < 0x1C00
        if is_pdo_object and not pdo_config_allowed:
            raise SdoAbort(ABORT_STATE)
        if complete and self.complete_access_refused:
            raise SdoAbort(ABORT_UNSUPPORTED_ACCESS)
        if complete and self.complete_access_ignored:
            return  # acknowledged, nothing kept: what some third-party slaves do
        if complete:
            self._download_complete(index, subindex, data)
        else:
            self._download_one(index, subindex, data)
        if is_pdo_object:
            self.mapping_version += 1

    def _download_one(self, index: int, subindex: int, data: bytes) -> None:
        entry = self.entry(index, subindex)
        if not entry.writable:
            raise SdoAbort(ABORT_READ_ONLY)
        if len(data) != entry.size:
            raise SdoAbort(ABORT_LENGTH)
        value = struct.unpack("<" + entry.fmt, data)[0]
        obj = self.objects[index]
        if len(obj) > 1 and subindex > 0 and obj[0].value != 0 and index != 0x6076:
            raise SdoAbort(ABORT_SUB0_NOT_ZERO)  # CiA 301: sub 0 must be 0 while entries change
        if len(obj) > 1 and subindex == 0:
            self._check_count(index, value)
        entry.value = value

    def _check_count(self, index: int, count: int) -> None:
        if count > len(self.objects[index]) - 1:
            raise SdoAbort(ABORT_VALUE_RANGE)
        if 0x1600 <= index < 0x1C00:
            self._check_mapping(index, count)
        elif index in (RX_ASSIGN, TX_ASSIGN):
            self._check_assignment(index, count)

    def _download_complete(self, index: int, subindex: int, data: bytes) -> None:
        obj = self.objects[index]
        if len(obj) == 1:
            return self._download_one(index, 0, data)
        at, count = 0, None
        if subindex == 0:
            count, at = data[0], 2  # UINT8 + padding
        fmt = obj[1].fmt
        size = struct.calcsize("<" + fmt)
        values = [struct.unpack_from("<" + fmt, data, at + i * size)[0] for i in range((len(data) - at) // size)]
        if (len(data) - at) % size or len(values) > len(obj) - 1:
            raise SdoAbort(ABORT_LENGTH)
        if not obj[1].writable:
            raise SdoAbort(ABORT_READ_ONLY)
        saved = {sub: e.value for sub, e in obj.items()}
        for sub, value in enumerate(values, start=1):
            obj[sub].value = value
        try:
            if count is not None:
                self._check_count(index, count)
                obj[0].value = count
        except SdoAbort:
            for sub, value in saved.items():
                obj[sub].value = value
            raise


def mailbox_header(length: int, counter: int, kind: int = MBX_TYPE_COE) -> bytes:
    """The 6-byte mailbox header; `counter` cycles 1..7."""
    return struct.pack("<HHBB", length, 0, 0, kind | (counter << 4))


@dataclass
class SdoServer:
    """Answers one mailbox request at a time with one response."""

    od: ObjectDictionary
    mailbox_size: int = 128
    counter: int = 0
    _upload: bytes = b""  # rest of a segmented upload
    _download: bytearray | None = None  # collected segments of a download
    _download_target: tuple[int, int, bool, int] = (0, 0, False, 0)
    _toggle: int = 0

    def _next_counter(self) -> int:
        self.counter = self.counter % 7 + 1
        return self.counter

    def _response(self, body: bytes) -> bytes:
        return self.framed(body + bytes(max(0, 10 - len(body))))  # the minimum CoE SDO frame is 10 bytes

    def framed(self, body: bytes) -> bytes:
        """`body` (CoE header on) behind a mailbox header with the next counter."""
        return mailbox_header(len(body), self._next_counter()) + body

    def _sdo(self, command: int, index: int, subindex: int, data: bytes) -> bytes:
        return self._response(struct.pack("<HBHB", COE_SDO_RESPONSE << 12, command, index, subindex) + data)

    def _abort(self, index: int, subindex: int, code: int) -> bytes:
        self._upload, self._download = b"", None
        return self._sdo(0x80, index, subindex, struct.pack("<I", code))

    def handle(self, request: bytes, pdo_config_allowed: bool) -> bytes:
        """The mailbox response to one mailbox request (SM0 -> SM1)."""
        length, _, _, kind = struct.unpack_from("<HHBB", request)
        if kind & 0x0F != MBX_TYPE_COE:  # mailbox error: unsupported protocol (detail 0x0002)
            return mailbox_header(4, self._next_counter(), MBX_TYPE_ERR) + struct.pack("<HH", 0x0001, 0x0002)
        coe, command = struct.unpack_from("<HB", request, MBX_HEADER)
        index, subindex = struct.unpack_from("<HB", request, MBX_HEADER + 3)
        if coe >> 12 != COE_SDO_REQUEST:
            return self._abort(index, subindex, ABORT_COMMAND)
        body = request[MBX_HEADER + 2:MBX_HEADER + length]
        try:
            return self._dispatch(command, index, subindex, body, pdo_config_allowed)
        except SdoAbort as abort:
            return self._abort(index, subindex, abort.code)

    def _dispatch(self, command: int, index: int, subindex: int, body: bytes, allowed: bool) -> bytes:
        ccs = command >> 5
        if ccs == 1:
            return self._download_initiate(command, index, subindex, body, allowed)
        if ccs == 0:
            return self._download_segment(command, body, allowed)
        if ccs == 2:
            return self._upload_initiate(command, index, subindex)
        if ccs == 3:
            return self._upload_segment(command)
        raise SdoAbort(ABORT_COMMAND)

    def _download_initiate(self, command: int, index: int, subindex: int, body: bytes, allowed: bool) -> bytes:
        complete = bool(command & 0x10)
        if command & 0x02:  # expedited: 4 - n bytes in the data field
            size = 4 - ((command >> 2) & 0x03) if command & 0x01 else 4
            self.od.download(index, subindex, body[4:4 + size], complete, allowed)
            return self._sdo(0x60, index, subindex, bytes(4))
        total = struct.unpack_from("<I", body, 4)[0]
        first = body[8:8 + total]
        if len(first) < total:  # segments follow
            self._download, self._toggle = bytearray(first), 0
            self._download_target = (index, subindex, complete, total)
        else:
            self.od.download(index, subindex, first, complete, allowed)
        return self._sdo(0x60, index, subindex, bytes(4))

    def _download_segment(self, command: int, body: bytes, allowed: bool) -> bytes:
        index, subindex, complete, total = self._download_target
        if self._download is None:
            raise SdoAbort(ABORT_COMMAND)
        if command & 0x10 != self._toggle:
            raise SdoAbort(ABORT_TOGGLE)
        data = body[1:]
        if command & 0x01:  # last segment; n unused bytes only when the segment has 7 data bytes
            data = data[:7 - ((command >> 1) & 0x07)] if len(data) <= 7 else data
            self._download += data[:total - len(self._download)]
            collected, self._download = bytes(self._download), None
            self.od.download(index, subindex, collected, complete, allowed)
        else:
            self._download += data
        reply = self._response(struct.pack("<HB", COE_SDO_RESPONSE << 12, 0x20 | self._toggle))
        self._toggle ^= 0x10
        return reply

    def _upload_initiate(self, command: int, index: int, subindex: int) -> bytes:
        complete = bool(command & 0x10)
        data = self.od.upload(index, subindex, complete)
        if len(data) <= 4 and not complete:
            return self._sdo(0x43 | ((4 - len(data)) << 2), index, subindex, data + bytes(4 - len(data)))
        room = self.mailbox_size - MBX_HEADER - 10
        self._upload, self._toggle = data[room:], 0
        return self._sdo(0x41, index, subindex, struct.pack("<I", len(data)) + data[:room])

    def _upload_segment(self, command: int) -> bytes:
        if command & 0x10 != self._toggle:
            raise SdoAbort(ABORT_TOGGLE)
        room = self.mailbox_size - MBX_HEADER - 3
        part, self._upload = self._upload[:room], self._upload[room:]
        last = 0x01 if not self._upload else 0x00
        unused = (7 - len(part)) << 1 if last and len(part) < 7 else 0
        reply = self._response(struct.pack("<HB", COE_SDO_RESPONSE << 12, self._toggle | last | unused) + part)
        self._toggle ^= 0x10
        return reply
