"""The conventions of poise, in one place.

Everything in poise follows these; :mod:`tests.test_conventions` pins them.

- Quaternions are ``[w, x, y, z]`` (scalar first), Hamilton product (``i j = k``), unit norm.
- A quaternion ``q`` (and its matrix ``R(q)``) maps body-frame vectors to the Earth frame:
  ``v_E = q ⊗ v_B ⊗ q*`` and ``v_E = R v_B``. Its columns are the body axes seen in the
  Earth frame.
- The Earth frame is ENU (x East, y North, z Up) unless a :class:`poise.rotation.Frame` says
  otherwise; NED and NWU are selectable.
- Accelerometers measure specific force: at rest the up axis reads ``+GRAVITY``.
- Euler angles default to intrinsic Z-Y-X: ``R = Rz(yaw) Ry(pitch) Rx(roll)`` with the angles
  stored in sequence order ``[yaw, pitch, roll]``.
- SI units inside (rad, rad/s, m/s², s, T or µT for magnetic field as given); degrees only at
  the edges, in names ending ``_deg``.
- scipy's :class:`~scipy.spatial.transform.Rotation` is scalar-last: use
  :func:`poise.rotation.scipy_from_quaternion` / :func:`poise.rotation.quaternion_from_scipy`.
"""

from __future__ import annotations

__all__ = ["GRAVITY", "QUATERNION_ORDER", "DEFAULT_EULER_SEQUENCE"]

#: Standard gravity in m/s² (ISO 80000-3), the default magnitude of the gravity reference.
GRAVITY = 9.80665

#: Component order of every quaternion array in poise.
QUATERNION_ORDER = ("w", "x", "y", "z")

#: Default Euler sequence: intrinsic Z-Y-X (yaw, pitch, roll), angles in sequence order.
DEFAULT_EULER_SEQUENCE = "ZYX"
