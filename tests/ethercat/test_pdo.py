"""Byte-exact CST process data and scaling (moteus builder-test style)."""

from __future__ import annotations

import math

import pytest

from runtime.backends import pdo


def test_rx_pdo_bytes() -> None:
    # controlword 0x000F, target torque -300 per mille, offset 5, mode 10 (CST)
    data = pdo.pack_rx(pdo.RxPdo(0x000F, -300, 5, pdo.MODE_CST))
    assert data == bytes([0x0F, 0x00, 0xD4, 0xFE, 0x05, 0x00, 0x0A])
    assert pdo.unpack_rx(data) == pdo.RxPdo(0x000F, -300, 5, 10)


def test_tx_pdo_bytes() -> None:
    tx = pdo.TxPdo(statusword=0x0237, position_counts=-2, velocity_units=0x01020304,
                   torque_permille=1000, error_code=0x2310)
    data = pdo.pack_tx(tx)
    assert data == bytes([0x37, 0x02, 0xFE, 0xFF, 0xFF, 0xFF, 0x04, 0x03, 0x02, 0x01, 0xE8, 0x03, 0x10, 0x23])
    assert pdo.unpack_tx(data) == tx
    assert (pdo.RX_SIZE, pdo.TX_SIZE) == (7, 14)


def test_mapping_entries() -> None:
    assert pdo.RX_MAPPING == (0x60400010, 0x60710010, 0x60B20010, 0x60600008)
    assert pdo.TX_MAPPING == (0x60410010, 0x60640020, 0x606C0020, 0x60770010, 0x603F0010)
    assert pdo.entry_fields(0x606C0020) == (0x606C, 0, 32)
    assert sum(e & 0xFF for e in pdo.RX_MAPPING) == 8 * pdo.RX_SIZE
    assert sum(e & 0xFF for e in pdo.TX_MAPPING) == 8 * pdo.TX_SIZE


def test_complete_access_objects() -> None:
    assert pdo.assignment_object_ca(0x1600) == bytes([0x01, 0x00, 0x00, 0x16])
    assert pdo.mapping_object_ca((0x60400010, 0x60600008)) == bytes(
        [0x02, 0x00, 0x10, 0x00, 0x40, 0x60, 0x08, 0x00, 0x60, 0x60])


SCALING = pdo.Scaling(counts_per_rev=20000, rated_torque_nm=0.17, velocity_rad_s_per_unit=2 * math.pi / 60e3)


@pytest.mark.parametrize(("nm", "permille"), [(0.17, 1000), (-0.085, -500), (0.0, 0), (0.000084, 0),
                                              (0.000086, 1), (100.0, 0x7FFF), (-100.0, -0x8000)])
def test_torque_per_mille_of_rated(nm: float, permille: int) -> None:
    assert SCALING.torque_permille(nm) == permille


def test_units_round_trip() -> None:
    assert SCALING.position_rad(20000) == pytest.approx(2 * math.pi)
    assert SCALING.position_counts(2 * math.pi * 0.5) == 10000
    assert SCALING.position_counts(-1e-9) == -1  # floor, as an incremental counter
    assert SCALING.velocity_units(2 * math.pi) == 60000  # 1 rev/s = 60 rpm = 60000 mrpm
    assert SCALING.torque_nm(500) == pytest.approx(0.085)
    reverse = pdo.Scaling(20000, 0.17, 1.0, direction=-1)
    assert reverse.position_rad(100) == pytest.approx(-100 * 2 * math.pi / 20000)
    assert reverse.torque_permille(0.17) == -1000
