"""Units of IMU data as files and users write them, and their factors to SI.

One table for every reader (the CSV header suffixes, the ``--columns`` map, DataFrames, ROS
bags): a unit is looked up by kind (``t``, ``gyr``, ``acc``, ``mag``) and spelling, and gives a
factor to poise's internal units — s, rad/s, m/s² and µT. A magnetometer in *arbitrary* units
(``arb``: counts of an uncalibrated sensor, a normalised field) is kept as it is: poise's
filters use the field's direction and its norm relative to its own running mean, never the
absolute µT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from poise.conventions import GRAVITY
from poise.errors import PoiseError

__all__ = [
    "Unit",
    "UnitError",
    "parse_unit",
    "unit_names",
    "SI_UNITS",
    "KINDS",
]

#: Kinds of quantity, by the sensor name's stem (``gyr2`` is a ``gyr``).
KINDS = ("t", "gyr", "acc", "mag")

#: The unit each kind is converted to (as the CSV suffix spells it).
SI_UNITS = {"t": "s", "gyr": "rad_s", "acc": "m_s2", "mag": "uT"}

_DEG = math.pi / 180.0

#: Canonical unit → factor to SI, per kind. The canonical names are the CSV header suffixes.
_FACTORS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9},
    "gyr": {"rad_s": 1.0, "deg_s": _DEG, "mrad_s": 1e-3},
    "acc": {"m_s2": 1.0, "g": GRAVITY, "mg": 1e-3 * GRAVITY},
    "mag": {"ut": 1.0, "nt": 1e-3, "t": 1e6, "gauss": 100.0, "mgauss": 0.1, "arb": 1.0},
}

#: Other spellings (lower case, spaces removed) → canonical name, per kind.
_ALIASES: dict[str, dict[str, str]] = {
    "t": {"sec": "s", "msec": "ms", "µs": "us", "usec": "us", "nsec": "ns"},
    "gyr": {
        "rad/s": "rad_s",
        "rads": "rad_s",
        "rad/sec": "rad_s",
        "deg/s": "deg_s",
        "°/s": "deg_s",
        "dps": "deg_s",
        "degs": "deg_s",
        "deg/sec": "deg_s",
        "mrad/s": "mrad_s",
    },
    "acc": {
        "m/s2": "m_s2",
        "m/s^2": "m_s2",
        "m/s²": "m_s2",
        "ms2": "m_s2",
        "ms^-2": "m_s2",
        "m_s^2": "m_s2",
        "gee": "g",
        "milli-g": "mg",
    },
    "mag": {
        "µt": "ut",
        "μt": "ut",
        "microtesla": "ut",
        "nanotesla": "nt",
        "tesla": "t",
        "g": "gauss",
        "mg": "mgauss",
        "milligauss": "mgauss",
        "au": "arb",
        "a.u.": "arb",
        "arbitrary": "arb",
        "counts": "arb",
        "lsb": "arb",
        "norm": "arb",
        "normalised": "arb",
        "normalized": "arb",
        "1": "arb",
    },
}

#: How to write a canonical name back (case matters for T, µT and nT only).
_SPELLING = {"ut": "uT", "nt": "nT", "t": "T"}


class UnitError(PoiseError):
    """A unit that poise does not know for that quantity."""


@dataclass(frozen=True)
class Unit:
    """A unit of one kind of quantity.

    Attributes
    ----------
    kind : str
        ``"t"``, ``"gyr"``, ``"acc"`` or ``"mag"``.
    name : str
        Canonical spelling, as in a CSV header suffix (``"deg_s"``, ``"g"``, ``"uT"``,
        ``"arb"``).
    factor : float
        Multiply a value in this unit by it to get SI (s, rad/s, m/s², µT); 1 for ``arb``.
    """

    kind: str
    name: str
    factor: float

    @property
    def arbitrary(self) -> bool:
        """True for a magnetometer in arbitrary units (kept as read)."""
        return self.name == "arb"


def _kind(kind: str) -> str:
    k = kind.rstrip("2")
    if k not in _FACTORS:
        raise ValueError(f"unknown kind of quantity {kind!r}; use one of {', '.join(KINDS)}")
    return k


def unit_names(kind: str) -> list[str]:
    """The canonical unit names of ``kind`` (for messages and help texts).

    Parameters
    ----------
    kind : str
        ``"t"``, ``"gyr"``, ``"acc"`` or ``"mag"`` (a trailing ``2`` is ignored).

    Returns
    -------
    list of str
    """
    return [_SPELLING.get(u, u) for u in _FACTORS[_kind(kind)]]


def parse_unit(kind: str, text: str | None) -> Unit:
    """Look up a unit of ``kind`` by any of its usual spellings.

    Parameters
    ----------
    kind : str
        ``"t"``, ``"gyr"``, ``"acc"`` or ``"mag"`` (``"gyr2"`` etc. accepted).
    text : str or None
        The unit as written: a CSV suffix (``deg_s``, ``m_s2``, ``uT``) or a common spelling
        (``deg/s``, ``dps``, ``°/s``, ``m/s^2``, ``µT``, ``G``, ``mG``, ``arb``, ``a.u.``);
        case-insensitive except that for the magnetometer ``T`` is tesla and ``G`` gauss.
        None or ``""`` gives the SI unit.

    Returns
    -------
    Unit

    Raises
    ------
    UnitError
        ``text`` is not a unit of ``kind``; the message lists the accepted ones.
    """
    k = _kind(kind)
    if text is None or not text.strip():
        canon = SI_UNITS[k].lower()
        return Unit(k, _SPELLING.get(canon, canon), _FACTORS[k][canon])
    key = "".join(text.split()).lower()
    canon = key if key in _FACTORS[k] else _ALIASES[k].get(key)
    if canon is None:
        what = {"t": "time", "gyr": "angular rate", "acc": "specific force", "mag": "field"}[k]
        raise UnitError(
            f"unknown {what} unit {text!r} for {kind}; use one of {', '.join(unit_names(k))}"
            + (" (arb: arbitrary units, kept as read)" if k == "mag" else "")
        )
    return Unit(k, _SPELLING.get(canon, canon), _FACTORS[k][canon])
