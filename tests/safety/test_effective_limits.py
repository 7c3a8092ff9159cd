"""EffectiveLimits is the schema's Limits (fields and defaults declared once), tightened
field by field by a preset's SafetySettings."""

from __future__ import annotations

import dataclasses
import pickle

import pytest

from runtime.config.schema import Limits, SafetySettings
from runtime.safety.supervisor import EffectiveLimits

HARD = Limits(torque_limit_nm=0.5, overspeed_rad_s=345.0, twist_limit_rad=0.05,
              position_min_rad=-10.0, position_max_rad=10.0)


def test_its_fields_and_defaults_are_the_schemas() -> None:
    mine = {f.name: f for f in dataclasses.fields(EffectiveLimits)}
    assert list(mine) == list(Limits.model_fields)
    for name, info in Limits.model_fields.items():
        default = dataclasses.MISSING if info.is_required() else info.default
        assert (mine[name].type, mine[name].default) == (info.annotation, default), name


def test_it_is_frozen_and_pickles() -> None:
    effective = EffectiveLimits.of(HARD)
    with pytest.raises(dataclasses.FrozenInstanceError):
        effective.torque_limit_nm = 1.0  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(effective)) == effective


def test_every_safety_setting_names_a_limit() -> None:
    assert set(SafetySettings.model_fields) <= set(Limits.model_fields)


def test_without_settings_every_value_is_the_rigs() -> None:
    effective = EffectiveLimits.of(HARD)
    assert {name: getattr(effective, name) for name in Limits.model_fields} == HARD.model_dump()


TIGHTER = {"torque_limit_nm": 0.2, "overspeed_rad_s": 100.0, "twist_limit_rad": 0.01, "heartbeat_timeout_s": 0.2,
           "following_error_min_rad": 0.5, "following_error_max_rad": 2.0,
           "position_min_rad": -2.0, "position_max_rad": 3.0}
LOOSER = {"torque_limit_nm": 5.0, "overspeed_rad_s": 1000.0, "twist_limit_rad": 1.0, "heartbeat_timeout_s": 5.0,
          "following_error_min_rad": 4.0, "following_error_max_rad": 50.0,
          "position_min_rad": -20.0, "position_max_rad": 30.0}


def test_the_tables_cover_every_setting() -> None:
    assert set(TIGHTER) == set(LOOSER) == set(SafetySettings.model_fields)


@pytest.mark.parametrize("name", sorted(TIGHTER))
def test_a_setting_only_tightens(name: str) -> None:
    tighter = EffectiveLimits.of(HARD, SafetySettings(**{name: TIGHTER[name]}))
    looser = EffectiveLimits.of(HARD, SafetySettings(**{name: LOOSER[name]}))
    assert getattr(tighter, name) == TIGHTER[name]
    assert getattr(looser, name) == getattr(HARD, name)


def test_a_soft_limit_the_rig_leaves_open_is_the_presets() -> None:
    open_rig = Limits(torque_limit_nm=0.5, overspeed_rad_s=345.0, twist_limit_rad=0.05)
    effective = EffectiveLimits.of(open_rig, SafetySettings(position_min_rad=-1.0))
    assert (effective.position_min_rad, effective.position_max_rad) == (-1.0, None)
