r"""Orientation error metrics, with BROAD's definitions.

BROAD (Laidig et al. 2021) scores an estimate ``q_est`` against the reference ``q_ref`` (both
body → ENU) through the error quaternion expressed in the Earth frame,
:math:`q_e = q_{est} \otimes q_{ref}^{-1}`:

- total error :math:`2 \arccos |w_e|` — the whole rotation angle between the two;
- heading error :math:`2 \arctan |z_e / w_e|` — the part about the vertical;
- inclination error :math:`2 \arccos \sqrt{w_e^2 + z_e^2}` — the tilt part;

each as an RMSE over the samples of the ``movement`` mask (NaN samples ignored), in degrees.
This is an independent implementation of the definitions in BROAD's published example code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError

__all__ = ["OrientationErrors", "error_angles", "broad_rmse"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class OrientationErrors:
    """RMSE of the error angles in degrees (BROAD's definitions)."""

    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float

    def as_dict(self) -> dict[str, float]:
        """The three figures keyed by name."""
        return {
            "total_rmse_deg": self.total_rmse_deg,
            "heading_rmse_deg": self.heading_rmse_deg,
            "inclination_rmse_deg": self.inclination_rmse_deg,
        }


def error_angles(q_est: ArrayLike, q_ref: ArrayLike) -> tuple[Array, Array, Array]:
    """Per-sample total, heading and inclination error angles (rad), shape (N,) each.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (N, 4)
        Estimated and reference orientations, body → ENU (normalised here; NaN rows give NaN).
    """
    a = np.asarray(q_est, dtype=np.float64)
    b = np.asarray(q_ref, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 4 or a.shape != b.shape:
        raise InputShapeError(
            f"q_est and q_ref must both have shape (N, 4); got {a.shape} and {b.shape}"
        )
    with np.errstate(invalid="ignore", divide="ignore"):
        a = a / np.linalg.norm(a, axis=1, keepdims=True)
        b = b / np.linalg.norm(b, axis=1, keepdims=True)
        # q_e = a ⊗ b*  (only w and z are needed)
        w = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2] + a[:, 3] * b[:, 3]
        z = -a[:, 0] * b[:, 3] - a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1] + a[:, 3] * b[:, 0]
        total = 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))
        heading = 2.0 * np.arctan(np.abs(z / w))
        incl = 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0))
    return total, heading, incl


def broad_rmse(
    q_est: ArrayLike, q_ref: ArrayLike, movement: ArrayLike | None = None
) -> OrientationErrors:
    """Total, heading and inclination RMSE in degrees over the ``movement`` samples.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (N, 4)
        Estimated and reference orientations, body → ENU.
    movement : array_like of bool, shape (N,), optional
        Samples to score (BROAD's mask); all samples if None. NaN errors (reference dropouts)
        are ignored, as BROAD does.
    """
    total, heading, incl = error_angles(q_est, q_ref)
    if movement is not None:
        mask = np.asarray(movement)
        if mask.dtype != bool or mask.shape != total.shape:
            raise InputShapeError(
                f"movement must be a bool array of shape {total.shape}; got {mask.dtype} "
                f"{mask.shape}"
            )
        total, heading, incl = total[mask], heading[mask], incl[mask]

    def rmse_deg(x: Array) -> float:
        x = x[np.isfinite(x)]
        return float(np.degrees(np.sqrt(np.mean(x * x)))) if x.size else float("nan")

    return OrientationErrors(rmse_deg(total), rmse_deg(heading), rmse_deg(incl))
