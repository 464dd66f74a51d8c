"""Presets: published Cubli values, thesis prototype layout, lookups."""

from __future__ import annotations

import math

import pytest

from poise.plants import PRESET_NAMES, DriveMode, ParameterError, get_preset, make_plant


def test_cubli_values_are_the_published_ones() -> None:
    pr = get_preset("cubli")
    p = pr.params
    assert (p.body_mass, p.body_inertia, p.body_com_distance) == (0.419, 3.34e-3, 0.075)
    assert (p.wheel_mass, p.wheel_inertia, p.wheel_distance) == (0.204, 0.57e-3, 0.085)
    assert (p.pivot_viscous, p.wheel_viscous) == (1.02e-3, 0.05e-3)
    m = p.motor
    assert (m.torque_constant, m.current_limit, m.speed_limit) == (25.1e-3, 5.0, 548.7)
    assert p.drive is DriveMode.CURRENT
    assert any("24 V" in a for a in pr.assumptions)
    assert "Cubli" in pr.source or "cubli" in pr.source.lower()


def test_thesis_prototype_imu_ratio() -> None:
    pr = get_preset("THESIS")
    d1, d2 = pr.imu_distances
    assert d1 / d2 == pytest.approx(4.17, rel=1e-12)
    assert pr.params.drive is DriveMode.VOLTAGE
    assert len(pr.assumptions) >= 5


def test_lookup() -> None:
    assert set(PRESET_NAMES) == {"cubli", "thesis"}
    assert make_plant("cubli").n_states == 3
    assert get_preset("cubli").fall_angle == pytest.approx(math.pi / 4)
    with pytest.raises(ParameterError, match="unknown plant preset 'segway'"):
        get_preset("segway")
