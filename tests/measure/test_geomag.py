"""IGRF field at a place and date via the optional ppigrf package."""

from __future__ import annotations

import datetime as dt
import sys

import numpy as np
import pytest

from poise.errors import NonFiniteInputError
from poise.measure import GeomagneticField, geomagnetic_field
from poise.rotation import Frame

NT = 1e-9


def test_missing_package_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ppigrf", None)  # makes `import ppigrf` fail
    with pytest.raises(ImportError, match=r"pip install poise\[geomag\]"):
        geomagnetic_field(0.5, 0.1, dt.date(2020, 1, 1))


def test_published_value() -> None:
    """IGRF-12 check value (lat 65°, lon 85°, sea level, 2012-07-12 12:00 UT): N 9218.3 nT,
    E 2530.5 nT, down 59711.7 nT, F 60472.0 nT, I 80.9046°, D 15.3499° (the igrf12syn test
    of the space-physics/igrf package). IGRF-14's definitive 2010–2015 coefficients differ
    from IGRF-12's by a few nT, hence the tolerances."""
    pytest.importorskip("ppigrf")
    f = geomagnetic_field(
        np.radians(65.0), np.radians(85.0), dt.datetime(2012, 7, 12, 12), altitude=0.0
    )
    assert np.degrees(f.inclination) == pytest.approx(80.9046, abs=0.02)
    assert np.degrees(f.declination) == pytest.approx(15.3499, abs=0.05)
    assert f.strength == pytest.approx(60472.0 * NT, abs=20 * NT)
    assert f.north == pytest.approx(9218.3 * NT, abs=20 * NT)
    assert f.east == pytest.approx(2530.5 * NT, abs=20 * NT)
    assert -f.up == pytest.approx(59711.7 * NT, abs=20 * NT)


def test_own_calculation_from_components() -> None:
    ppigrf = pytest.importorskip("ppigrf")
    lat, lon, when = 48.2, 16.4, dt.datetime(2024, 3, 1)  # Vienna
    be, bn, bu = (float(np.ravel(x)[0]) for x in ppigrf.igrf(lon, lat, 0.35, when))
    f = geomagnetic_field(np.radians(lat), np.radians(lon), when, altitude=350.0)
    h = np.hypot(be, bn)
    assert f.inclination == pytest.approx(np.arctan2(-bu, h), abs=1e-12)  # dip = atan2(Z, H)
    assert f.declination == pytest.approx(np.arctan2(be, bn), abs=1e-12)  # decl = atan2(E, N)
    assert f.strength == pytest.approx(np.sqrt(be**2 + bn**2 + bu**2) * NT, rel=1e-12)
    # central Europe: ~64° dip, a few degrees east, ~48 µT
    assert 60 < np.degrees(f.inclination) < 68
    assert 2 < np.degrees(f.declination) < 8
    assert 45e-6 < f.strength < 51e-6
    # reference vector in ENU equals the components; in µT with unit=1e-6; NED down positive
    np.testing.assert_allclose(f.reference(), [f.east, f.north, f.up], rtol=1e-12)
    np.testing.assert_allclose(
        f.reference(frame=Frame.NED, unit=1e-6), [f.north / 1e-6, f.east / 1e-6, -f.up / 1e-6]
    )
    # a date and midnight of that date agree
    g = geomagnetic_field(np.radians(lat), np.radians(lon), when.date(), altitude=350.0)
    assert g == f
    assert isinstance(f, GeomagneticField)


def test_southern_hemisphere_dips_upward() -> None:
    pytest.importorskip("ppigrf")
    f = geomagnetic_field(np.radians(-35.0), np.radians(149.0), dt.date(2020, 6, 1))  # Canberra
    assert np.degrees(f.inclination) < -50


def test_bad_input() -> None:
    with pytest.raises(NonFiniteInputError, match="latitude"):
        geomagnetic_field(np.nan, 0.0, dt.date(2020, 1, 1))
    with pytest.raises(ValueError, match="latitude must be in"):
        geomagnetic_field(2.0, 0.0, dt.date(2020, 1, 1))
    with pytest.raises(TypeError, match="date"):
        geomagnetic_field(0.5, 0.0, "2020-01-01")  # type: ignore[arg-type]
