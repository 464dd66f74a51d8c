"""Simulated static measurements for the measure tests, built independently of poise.measure.

Orientations come from scipy (intrinsic "ZYX" = Rz(yaw) Ry(pitch) Rx(roll), scalar-last
quaternions converted at the boundary); the Earth-frame field is written out per frame by hand.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from poise.rotation import Frame

G = 9.80665

# Earth-frame components of (east, north, up) unit vectors, written out by hand per frame.
_ENU_TO = {
    Frame.ENU: np.eye(3),
    Frame.NED: np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    Frame.NWU: np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


def field_in_frame(inclination: float, declination: float, strength: float, frame: Frame):
    """m_E: ENU (cγ sδ, cγ cδ, −sγ) B, re-expressed in ``frame``."""
    enu = strength * np.array(
        [
            np.cos(inclination) * np.sin(declination),
            np.cos(inclination) * np.cos(declination),
            -np.sin(inclination),
        ]
    )
    return _ENU_TO[frame] @ enu


def up_in_frame(frame: Frame) -> np.ndarray:
    return _ENU_TO[frame] @ np.array([0.0, 0.0, 1.0])


def random_euler(rng: np.random.Generator, n: int, max_pitch: float = 1.35) -> np.ndarray:
    """(n, 3) ``[yaw, pitch, roll]`` with |pitch| <= max_pitch (away from ±90°)."""
    return np.column_stack(
        [
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-max_pitch, max_pitch, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )


def measurements(
    euler: np.ndarray,
    frame: Frame,
    inclination: float = 1.15,
    declination: float = 0.0,
    strength: float = 48.0,
) -> tuple[np.ndarray, np.ndarray, Rotation]:
    """Noise-free accelerometer f_B = Rᵀ(g·up) and magnetometer m_B = Rᵀ m_E, (n, 3) each."""
    rot = Rotation.from_euler("ZYX", euler)
    r = rot.as_matrix()
    acc = np.einsum("nji,j->ni", r, G * up_in_frame(frame))
    mag = np.einsum("nji,j->ni", r, field_in_frame(inclination, declination, strength, frame))
    return acc, mag, rot


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| wrapped to [0, π]."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))
