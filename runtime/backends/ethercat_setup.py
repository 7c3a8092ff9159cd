"""Bring-up steps that meet drives where they are: the CST mapping with a checked
complete-access attempt, and the SM watchdog in the drive's own ticks.

Kept apart from `ethercat.py` (the only module that imports pysoem): these take a
pysoem `CdefSlave` as it is passed in, and the exception classes that mean "the drive
refused" (`refusals`), so they read as the protocol steps they are.
"""

from __future__ import annotations

import struct
from typing import Any

from runtime.backends import pdo
from runtime.errors import BackendError

WD_DIVIDER, WD_TIME_PDI, WD_TIME_PD = 0x0400, 0x0410, 0x0420  # ESC watchdog registers
STANDARD_WD_DIVIDER = 2498  # ticks of (2498 + 2) * 40 ns = 100 µs (ESC datasheet, 0x0400)
WD_RESOLUTION = 0.01  # largest relative error of a watchdog time set in the drive's own ticks
REGISTER_TIMEOUT_US = 4000
Refusals = tuple[type[BaseException], ...]


def write_cst_mapping(slave: Any, rx_pdo: int, tx_pdo: int, complete: bool) -> None:
    """Map and assign the CST PDOs in PRE-OP (called from SOEM through `config_func`).

    Without complete access, CiA 301's order: assignment count 0, mapping count 0,
    entries, mapping count, assignment entry, assignment count. With complete access,
    each object in one transfer from subindex 0 (UINT8 count + padding byte, entries).
    """
    for assign, index, entries in ((pdo.RX_ASSIGN_INDEX, rx_pdo, pdo.RX_MAPPING),
                                   (pdo.TX_ASSIGN_INDEX, tx_pdo, pdo.TX_MAPPING)):
        if complete:
            slave.sdo_write(index, 0, pdo.mapping_object_ca(entries), ca=True)
            slave.sdo_write(assign, 0, pdo.assignment_object_ca(index), ca=True)
            continue
        slave.sdo_write(assign, 0, b"\x00")
        slave.sdo_write(index, 0, b"\x00")
        for sub, entry in enumerate(entries, start=1):
            slave.sdo_write(index, sub, struct.pack("<I", entry))
        slave.sdo_write(index, 0, bytes([len(entries)]))
        slave.sdo_write(assign, 1, struct.pack("<H", index))
        slave.sdo_write(assign, 0, b"\x01")


def mapping_mismatch(slave: Any, rx_pdo: int, tx_pdo: int) -> str:
    """What differs between the drive's mapping, read back entry by entry (no complete
    access), and the CST mapping; "" when it took."""
    for assign, index, entries in ((pdo.RX_ASSIGN_INDEX, rx_pdo, pdo.RX_MAPPING),
                                   (pdo.TX_ASSIGN_INDEX, tx_pdo, pdo.TX_MAPPING)):
        assigned = [_read(slave, assign, sub, "<H") for sub in range(1, _read(slave, assign, 0, "<B") + 1)]
        if assigned != [index]:
            return f"0x{assign:04X} assigns {_hex(assigned)}, not [0x{index:04X}]"
        mapped = tuple(_read(slave, index, sub, "<I") for sub in range(1, _read(slave, index, 0, "<B") + 1))
        if mapped != entries:
            return f"0x{index:04X} maps {_hex(mapped)}, not {_hex(entries)}"
    return ""


def _read(slave: Any, index: int, subindex: int, fmt: str) -> int:
    data = slave.sdo_read(index, subindex)
    return struct.unpack_from(fmt, data.ljust(struct.calcsize(fmt), b"\x00"))[0]


def _hex(values: tuple[int, ...] | list[int]) -> str:
    return "[" + ", ".join(f"0x{v:X}" for v in values) + "]"


def map_cst(slave: Any, who: str, rx_pdo: int, tx_pdo: int, complete: bool, fallback: bool,
            refusals: Refusals) -> str:
    """Write the CST mapping and check that it took; returns how it was written.

    With `complete` the mapping goes by complete access first; if the drive refuses it or
    the mapping read back differs, `fallback` (the rig's `complete_access: auto`) writes
    it again entry by entry and tells SOEM to read it back the same way. The read-back is
    what catches a refusal too: SOEM's normal (non-expedited) download takes an abort
    that names the same index and subindex for success (`ecx_SDOwrite`).

    Raises:
        BackendError: the mapping did not take, naming the drive and what it holds.
    """
    why = ""
    if complete:
        try:
            write_cst_mapping(slave, rx_pdo, tx_pdo, True)
            why = mapping_mismatch(slave, rx_pdo, tx_pdo)
        except refusals as exc:
            why = f"refused: {exc}"
        if not why:
            return "complete access"
        if not fallback:
            raise BackendError(f"{who}: the CST mapping written by complete access did not take ({why}); "
                               "set the rig's ethercat.complete_access to 'auto' or 'off'")
        slave._disable_complete_access()  # SOEM reads the mapping back entry by entry too
    write_cst_mapping(slave, rx_pdo, tx_pdo, False)
    wrong = mapping_mismatch(slave, rx_pdo, tx_pdo)
    if wrong:
        raise BackendError(f"{who}: the CST mapping written entry by entry did not take ({wrong})")
    return "plain SDO writes" + (f" (complete access did not take: {why})" if why else "")


def set_sm_watchdog(slave: Any, who: str, wanted_ms: float, refusals: Refusals) -> str:
    """Set the SM (process data) watchdog 0x0420 to `wanted_ms`; returns what was set.

    The time is counted in ticks of (0x0400 + 2) * 40 ns. The drive's divider is kept
    when the time fits in 1..65535 of its ticks within 1 %; otherwise the standard
    divider (100 µs ticks) is written first and the PDI watchdog 0x0410, which counts
    the same ticks, is rescaled to keep its time.

    Raises:
        BackendError: a register cannot be read or written, or the time cannot be set.
    """
    try:
        divider = _register(slave, WD_DIVIDER)
        note = ""
        if _ticks(wanted_ms, divider) is None:
            _write_standard_divider(slave, who, wanted_ms, divider)
            note = f", divider 0x0400 written from {divider} to {STANDARD_WD_DIVIDER}"
            divider = STANDARD_WD_DIVIDER
        ticks = _ticks(wanted_ms, divider)
        if ticks is None:
            raise BackendError(f"{who}: sm_watchdog_ms {wanted_ms} cannot be set in 100 µs ticks "
                               "(allowed: 0.1 to 6553.5 ms)")
        _write(slave, WD_TIME_PD, ticks)
        if _register(slave, WD_TIME_PD) != ticks:
            raise BackendError(f"{who}: the SM watchdog 0x0420 did not take {ticks} ticks")
    except refusals as exc:
        raise BackendError(f"{who}: cannot set the SM watchdog ({exc.__class__.__name__}: the drive did not "
                           "answer the register access)") from exc
    return f"{ticks * _tick_ms(divider):g} ms ({ticks} ticks of {_tick_ms(divider) * 1000:g} µs{note})"


def _tick_ms(divider: int) -> float:
    return (divider + 2) * 40e-6


def _ticks(wanted_ms: float, divider: int) -> int | None:
    """0x0420 for `wanted_ms` at `divider`, or None when it does not fit within WD_RESOLUTION."""
    ticks = round(wanted_ms / _tick_ms(divider))
    if not 1 <= ticks <= 0xFFFF or abs(ticks * _tick_ms(divider) - wanted_ms) > WD_RESOLUTION * wanted_ms:
        return None
    return ticks


def _write_standard_divider(slave: Any, who: str, wanted_ms: float, divider: int) -> None:
    pdi_ms = _register(slave, WD_TIME_PDI) * _tick_ms(divider)
    _write(slave, WD_DIVIDER, STANDARD_WD_DIVIDER)
    if _register(slave, WD_DIVIDER) != STANDARD_WD_DIVIDER:
        low, high = _tick_ms(divider), 0xFFFF * _tick_ms(divider)
        raise BackendError(f"{who}: sm_watchdog_ms {wanted_ms} cannot be set: the drive's watchdog divider "
                           f"0x0400 is {divider} (ticks of {low * 1000:g} µs, so {low:g} to {high:g} ms) and "
                           f"writing the standard {STANDARD_WD_DIVIDER} did not take; set sm_watchdog_ms "
                           "within that range")
    if pdi_ms:  # 0 = off stays off
        _write(slave, WD_TIME_PDI, max(1, min(0xFFFF, round(pdi_ms / _tick_ms(STANDARD_WD_DIVIDER)))))


def _register(slave: Any, address: int) -> int:
    return int.from_bytes(slave._fprd(address, 2, REGISTER_TIMEOUT_US), "little")


def _write(slave: Any, address: int, value: int) -> None:
    slave._fpwr(address, value.to_bytes(2, "little"), REGISTER_TIMEOUT_US)
