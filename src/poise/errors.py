"""Exceptions and warnings raised by poise.

Every check in poise raises one of these (never ``assert``, which ``python -O`` removes).
They subclass the built-in exception a user would expect, so ``except ValueError`` works too.
"""

from __future__ import annotations

__all__ = [
    "PoiseError",
    "InputShapeError",
    "NonFiniteInputError",
    "NotUnitQuaternionError",
    "DegenerateInputError",
    "ParameterError",
    "GimbalLockWarning",
    "UnitsWarning",
]


class PoiseError(ValueError):
    """Base class of poise's input errors (a :class:`ValueError`)."""


class InputShapeError(PoiseError):
    """An array has the wrong shape (e.g. ``(N, 3)`` where ``(N, 4)`` is required)."""


class NonFiniteInputError(PoiseError):
    """An array holds NaN or Inf where finite values are required."""


class NotUnitQuaternionError(PoiseError):
    """A quaternion that must have unit norm does not (beyond the tolerance)."""


class DegenerateInputError(PoiseError):
    """Input that is well-formed but cannot determine the result.

    Examples: a zero-norm accelerometer sample, a magnetometer parallel to gravity, two
    accelerometers at the same lever arm, too few non-parallel vectors for an alignment.
    """


class ParameterError(PoiseError):
    """A parameter that cannot be used: an unknown name, a malformed ``KEY=VALUE`` or a value of
    the wrong type (estimator parameters, :mod:`poise.fusion.params`), or a non-physical value
    (negative mass, NaN, I < m l², …: plants and controllers, :mod:`poise.plants.base`).

    One class for both, re-exported by those modules.
    """


class GimbalLockWarning(UserWarning):
    """Euler angles were requested at (or within tolerance of) a gimbal lock.

    The first and third angles are then not unique; poise sets the third to zero and
    reports which samples were affected.
    """


class UnitsWarning(UserWarning):
    """Input values whose magnitude suggests the wrong unit (e.g. °/s where rad/s is expected)."""
