"""Uncertainty of the attitude estimates: the MEKF's per-sample attitude covariance."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from poise.fusion.base import FilterResult
from poise.rotation.frames import Frame, frame_matrix

__all__ = ["attitude_covariance"]

Array = NDArray[np.float64]


def attitude_covariance(result: FilterResult) -> Array:
    r"""Per-sample covariance of the attitude error from a :class:`Mekf` or
    :class:`MekfSmoother` run, in rad², expressed in the result's Earth frame.

    The error is the small rotation :math:`\delta\theta` with
    :math:`q_{true} = \exp(\delta\theta) \otimes \hat q` about the Earth frame's axes: in
    ENU, entries ``[0, 0]`` and ``[1, 1]`` are the tilt variances about East and North and
    ``[2, 2]`` the heading variance (what ROS's ``sensor_msgs/Imu.orientation_covariance``
    holds, there about the body axes for an ENU fixed frame).

    Which covariance: the honest one, ``extra["att_cov"]``, when the run computed it (a
    filter built with ``covariance=True``): the covariance of the filter's actual error
    (:mod:`poise.fusion._mekf_consistent`; mean NEES 0.95–1.1 per axis on the matched
    synthetic runs at the default ``acc_tau`` = 3 s), for the smoother an approximation
    (:func:`poise.fusion.mekf.smoothed_covariance`). Else the filter's own P
    (``extra["p_diag"]``, ``extra["p_att_offdiag"]``), its state, which treats the low-passed
    accelerometer as independent measurements: at the default ``acc_tau`` it is smaller than
    the error's covariance by one to three orders of magnitude (it is close only for a short
    low-pass, ``acc_tau`` ≈ 0.3 s).

    Parameters
    ----------
    result : FilterResult
        From :meth:`Mekf.run` or :meth:`MekfSmoother.run`.

    Returns
    -------
    ndarray, shape (N, 3, 3)
    """
    ext = result.extra
    if "att_cov" in ext:
        a = ext["att_cov"]
        d, o = a[:, :3], a[:, 3:]
    else:
        try:
            d = ext["p_diag"]
            o = ext["p_att_offdiag"]
        except KeyError as e:
            raise ValueError(f"the result holds no MEKF covariance ({e.args[0]} missing)") from None
    c = np.empty((len(d), 3, 3))
    c[:, 0, 0], c[:, 1, 1], c[:, 2, 2] = d[:, 0], d[:, 1], d[:, 2]
    c[:, 0, 1] = c[:, 1, 0] = o[:, 0]
    c[:, 0, 2] = c[:, 2, 0] = o[:, 1]
    c[:, 1, 2] = c[:, 2, 1] = o[:, 2]
    if result.frame is not Frame.ENU:
        m = frame_matrix(Frame.ENU, result.frame)
        c = m @ c @ m.T
    return c
