r"""Aligning two sensors' frames from common measurements (thesis 5.2).

Two IMUs on one rigid body (the thesis's pair at :math:`d_1, d_2`) have axes that differ by a
fixed rotation :math:`q_{AB}`: a physical vector :math:`v` reads :math:`v_A = q_{AB} \otimes v_B
\otimes q_{AB}^*`. Vectors that both sensors see identically give :math:`q_{AB}`:

* gravity at rest (each static pose averaged over a window) — the thesis's method;
* angular rate while moving (the same for every point of a rigid body), e.g. paired gyro
  samples. Accelerations while moving are *not* common (they depend on the lever arm).

The thesis measures gravity in one pose and rotates one sensor by "the angle between both":
that is :func:`align_single_pose`, the minimal rotation taking one vector onto the other.
One direction cannot fix the rotation about itself, so this leaves the rotation about
gravity undetermined (set to the minimal one, which is only right if the sensors' axes differ
by a tilt alone). :func:`align_sensor_frames` uses ≥ 2 non-parallel poses and solves for the
full rotation by SVD (Kabsch / Wahba), refusing when it is not determined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, restore
from poise.errors import DegenerateInputError, InputShapeError
from poise.measure._common import check_nonzero
from poise.measure.vector_pair import _wahba_rotation, quaternion_between_vectors
from poise.rotation.dcm import quaternion_from_matrix

__all__ = ["SensorAlignment", "align_single_pose", "align_sensor_frames"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SensorAlignment:
    """Result of :func:`align_sensor_frames`.

    Attributes
    ----------
    q_ab : ndarray, shape (4,)
        Unit quaternion ``[w, x, y, z]`` (``w ≥ 0``) mapping sensor-B vectors into sensor A's
        frame: ``v_A = q_ab ⊗ v_B ⊗ q_ab*``.
    residuals : ndarray, shape (M,)
        Angle (rad) between each ``a_k`` and the rotated ``b_k``.
    residual : float
        RMS of ``residuals`` (rad): the misfit (noise, or poses that moved).
    """

    q_ab: Array
    residuals: Array
    residual: float


def align_single_pose(acc_a: ArrayLike, acc_b: ArrayLike) -> Array:
    """Minimal rotation taking sensor B's gravity reading onto sensor A's (thesis 5.2).

    .. warning::
       One vector leaves the rotation about it undetermined: the result is the *smallest*
       rotation that aligns the two gravity directions, correct only if the sensors' frames
       differ by a tilt with no turn about gravity. Use :func:`align_sensor_frames` with
       ≥ 2 non-parallel poses for the full rotation.

    Parameters
    ----------
    acc_a, acc_b : array_like, shape (3,) or (N, 3)
        Gravity readings (specific force at rest, any unit) of sensors A and B in the same pose.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        ``q_ab`` with ``q_ab ⊗ â_b ⊗ q_ab* = â_a`` (unit vectors), ``w ≥ 0``.
    """
    a, single = as_batch(acc_a, "acc_a", (3,))
    b, _ = as_batch(acc_b, "acc_b", (3,))
    if a.shape != b.shape:
        raise InputShapeError(f"acc_a and acc_b must have the same shape; got {a.shape}, {b.shape}")
    check_nonzero(a, "acc_a", "its gravity direction")
    check_nonzero(b, "acc_b", "its gravity direction")
    return restore(quaternion_between_vectors(b, a), single)


def align_sensor_frames(
    acc_a: ArrayLike, acc_b: ArrayLike, weights: ArrayLike | None = None
) -> SensorAlignment:
    r"""Rotation between two sensors' frames from ≥ 2 non-parallel common measurements.

    Solves :math:`\min_R \sum_k w_k |\hat a_k - R \hat b_k|^2` by SVD (Kabsch/Wahba, with
    :math:`\det R = +1`); only directions are used.

    Parameters
    ----------
    acc_a, acc_b : array_like, shape (M, 3)
        The same physical vector in M poses (rows paired), as read by sensors A and B: gravity
        at rest (average each static pose), or angular rate while moving.
    weights : array_like, shape (M,), optional
        Non-negative weights of the poses (default: equal).

    Returns
    -------
    SensorAlignment
        ``q_ab`` (B → A), the per-pose angular ``residuals`` and their RMS ``residual``.

    Raises
    ------
    DegenerateInputError
        "too few poses" (M < 2) or "all poses parallel" (the rotation about their common
        direction is undetermined; use :func:`align_single_pose` if that is acceptable).
    """
    a = np.asarray(acc_a, dtype=np.float64)
    b = np.asarray(acc_b, dtype=np.float64)
    for name, x in (("acc_a", a), ("acc_b", b)):
        if x.ndim != 2 or x.shape[1] != 3:
            raise InputShapeError(f"{name} must have shape (M, 3), a row per pose; got {x.shape}")
    if a.shape != b.shape:
        raise InputShapeError(f"acc_a and acc_b must have the same shape; got {a.shape}, {b.shape}")
    if len(a) < 2:
        raise DegenerateInputError(
            f"too few poses: got {len(a)}, need at least 2 non-parallel poses for the full "
            "rotation (align_single_pose gives the minimal rotation from one)"
        )
    try:
        rot, _, _ = _wahba_rotation(b, a, weights, names=("acc_b", "acc_a"))
    except DegenerateInputError as exc:
        if "parallel" in str(exc):
            raise DegenerateInputError(
                "all poses parallel: the gravity (or rate) directions do not span two "
                "dimensions, so the rotation about them is undetermined; tilt the body into "
                "at least one more, non-parallel pose"
            ) from exc
        raise
    r = rot[0]
    a_u = a / np.linalg.norm(a, axis=1, keepdims=True)
    b_rot = b @ r.T
    b_rot /= np.linalg.norm(b_rot, axis=1, keepdims=True)
    residuals = np.arctan2(
        np.linalg.norm(np.cross(a_u, b_rot), axis=1), np.einsum("ij,ij->i", a_u, b_rot)
    )
    return SensorAlignment(
        q_ab=quaternion_from_matrix(r, check=False),
        residuals=residuals,
        residual=float(np.sqrt(np.mean(residuals**2))),
    )
