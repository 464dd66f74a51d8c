r"""The geomagnetic field at a place and date from the IGRF model (optional extra ``geomag``).

:func:`geomagnetic_field` evaluates the International Geomagnetic Reference Field with the
`ppigrf` package (pure Python; ``pip install poise[geomag]``), imported only when called, and
returns the inclination, declination and strength that :func:`poise.measure.magnetic_reference`
and the heading functions take:

.. math::

    \gamma = \operatorname{atan2}(Z, H), \quad \delta = \operatorname{atan2}(E, N), \quad
    H = \sqrt{N^2 + E^2},\ Z = -U,\ B = \sqrt{H^2 + Z^2}

with :math:`(E, N, U)` the geodetic east, north and up components of the field.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.errors import NonFiniteInputError
from poise.measure.magnetic import magnetic_reference
from poise.rotation.frames import Frame

__all__ = ["GeomagneticField", "geomagnetic_field"]

Array = NDArray[np.float64]

_NT = 1e-9  # tesla per nanotesla


@dataclass(frozen=True)
class GeomagneticField:
    """The main geomagnetic field at one place and date (SI).

    Attributes
    ----------
    inclination : float
        Dip angle in rad, positive when the field points below the horizontal.
    declination : float
        Angle of magnetic north from true north in rad, positive east.
    strength : float
        Total intensity in T (e.g. ≈ 5e-5 T = 50 µT at mid latitudes).
    east, north, up : float
        Field components in T (geodetic).
    """

    inclination: float
    declination: float
    strength: float
    east: float
    north: float
    up: float

    def reference(self, *, frame: Frame = Frame.ENU, unit: float = 1.0) -> Array:
        """The field vector in an Earth frame (see :func:`poise.measure.magnetic_reference`).

        Parameters
        ----------
        frame : Frame, default Frame.ENU
            Earth frame of the vector.
        unit : float, default 1.0
            Unit of the output in tesla (1e-6 for µT, to compare with most magnetometers).

        Returns
        -------
        ndarray, shape (3,)
        """
        return magnetic_reference(
            self.inclination, self.declination, self.strength / unit, frame=frame
        )


def _import_ppigrf() -> Any:
    try:
        import ppigrf
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "poise.measure.geomagnetic_field needs the optional package 'ppigrf' (the IGRF "
            "model); install it with: pip install poise[geomag]"
        ) from exc
    return ppigrf


def geomagnetic_field(
    latitude: float,
    longitude: float,
    date: _dt.date | _dt.datetime,
    *,
    altitude: float = 0.0,
) -> GeomagneticField:
    """Inclination, declination and strength of the IGRF main field at a place and date.

    Parameters
    ----------
    latitude : float
        Geodetic latitude in rad (positive north).
    longitude : float
        Longitude in rad (positive east).
    date : datetime.date or datetime.datetime
        Date of evaluation, within the IGRF's validity (1900 to the end of its forecast).
    altitude : float, default 0.0
        Height above the WGS-84 ellipsoid in m.

    Returns
    -------
    GeomagneticField
        Angles in rad, strength and components in T. Local (crustal) anomalies and
        time-varying external fields are not included.

    Raises
    ------
    ImportError
        ``ppigrf`` is not installed (``pip install poise[geomag]``).
    """
    for name, value in (("latitude", latitude), ("longitude", longitude), ("altitude", altitude)):
        if not math.isfinite(float(value)):
            raise NonFiniteInputError(f"{name} must be finite; got {value}")
    if abs(latitude) > 0.5 * math.pi:
        raise ValueError(f"latitude must be in [-π/2, π/2] rad; got {latitude}")
    if not isinstance(date, _dt.date):
        raise TypeError(f"date must be a datetime.date or datetime.datetime; got {date!r}")
    if not isinstance(date, _dt.datetime):
        date = _dt.datetime(date.year, date.month, date.day)
    ppigrf = _import_ppigrf()
    be, bn, bu = ppigrf.igrf(
        math.degrees(longitude), math.degrees(latitude), altitude / 1000.0, date
    )
    e, n, u = (float(np.ravel(x)[0]) * _NT for x in (be, bn, bu))
    h = math.hypot(e, n)
    return GeomagneticField(
        inclination=math.atan2(-u, h),
        declination=math.atan2(e, n),
        strength=math.hypot(h, u),
        east=e,
        north=n,
        up=u,
    )
