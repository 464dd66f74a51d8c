"""Earth frames — ENU (default), NED, NWU — and conversions between them.

A vector's components in one Earth frame become its components in another by a fixed rotation
``C`` (``v_to = C v_from``); an orientation ``q`` (body → Earth) becomes ``q_C ⊗ q``. The body
frame itself is not changed by these conversions.
"""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, restore
from poise.rotation.dcm import quaternion_from_matrix
from poise.rotation.quaternion import quat_multiply

__all__ = ["Frame", "frame_matrix", "frame_quaternion", "convert_vectors", "convert_orientation"]

Array = NDArray[np.float64]


class Frame(enum.Enum):
    """An Earth-fixed, right-handed frame; the value names its axes (x, y, z)."""

    ENU = "enu"  #: x East, y North, z Up (poise's default; BROAD and VQF use it)
    NED = "ned"  #: x North, y East, z Down (aerospace)
    NWU = "nwu"  #: x North, y West, z Up

    @property
    def up(self) -> Array:
        """Unit vector pointing up (away from the Earth's centre), in this frame."""
        return _AXES[self][2].copy()

    @property
    def north(self) -> Array:
        """Unit vector pointing to true (geographic) north, in this frame."""
        return _AXES[self][1].copy()

    @property
    def east(self) -> Array:
        """Unit vector pointing east, in this frame."""
        return _AXES[self][0].copy()

    @classmethod
    def parse(cls, value: Frame | str) -> Frame:
        """Accept a :class:`Frame` or its name (``"enu"``, ``"NED"``, …) at the edges (CLI).

        Parameters
        ----------
        value : Frame or str
            A frame, or its name in any case.

        Returns
        -------
        Frame

        Raises
        ------
        ValueError
            If ``value`` names no frame; the message lists the valid names.
        """
        if isinstance(value, Frame):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise ValueError(
                f"unknown frame {value!r}; choose one of {', '.join(f.value for f in cls)}"
            ) from None


# Rows: East, North, Up unit vectors expressed in each frame.
_AXES: dict[Frame, Array] = {
    Frame.ENU: np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]),
    Frame.NED: np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, -1.0]]),
    Frame.NWU: np.array([[0, -1.0, 0], [1.0, 0, 0], [0, 0, 1.0]]),
}


def frame_matrix(src: Frame, dst: Frame) -> Array:
    """Rotation ``C`` (3, 3) with ``v_dst = C v_src`` for the same physical vector.

    Parameters
    ----------
    src, dst : Frame or str
        Source and destination Earth frames: a :class:`Frame` or its value (``"enu"``,
        ``"ned"``, ``"nwu"``; any case).

    Returns
    -------
    ndarray, shape (3, 3)
    """
    # Columns of E_f are (east, north, up) in frame f: v_f = E_f v_enu.
    e_src = _AXES[Frame.parse(src)].T
    e_dst = _AXES[Frame.parse(dst)].T
    return e_dst @ e_src.T


def frame_quaternion(src: Frame, dst: Frame) -> Array:
    """Unit quaternion of :func:`frame_matrix`: ``q_dst = frame_quaternion(src, dst) ⊗ q_src``.

    Parameters
    ----------
    src, dst : Frame or str
        Source and destination Earth frames: a :class:`Frame` or its value (``"enu"``,
        ``"ned"``, ``"nwu"``; any case).

    Returns
    -------
    ndarray, shape (4,)
    """
    return quaternion_from_matrix(frame_matrix(src, dst))


def convert_vectors(v: ArrayLike, src: Frame, dst: Frame) -> Array:
    """Components of Earth-frame vectors ``v`` (3,)/(N, 3) in ``src`` re-expressed in ``dst``.

    Parameters
    ----------
    v : array_like, shape (3,) or (N, 3)
        Vectors in ``src`` components (any unit); NaN passes through.
    src, dst : Frame or str
        Source and destination Earth frames: a :class:`Frame` or its value (``"enu"``,
        ``"ned"``, ``"nwu"``; any case).

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
    """
    b, single = as_batch(v, "v", (3,), finite=False)
    return restore(b @ frame_matrix(src, dst).T, single)


def convert_orientation(q: ArrayLike, src: Frame, dst: Frame) -> Array:
    """Body → ``src`` orientations (4,)/(N, 4) as body → ``dst`` orientations.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``, body → ``src``.
    src, dst : Frame or str
        Source and destination Earth frames: a :class:`Frame` or its value (``"enu"``,
        ``"ned"``, ``"nwu"``; any case).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        ``frame_quaternion(src, dst) ⊗ q``.
    """
    return quat_multiply(frame_quaternion(src, dst), q)
