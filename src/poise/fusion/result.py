"""The result of a filter's batch run: :class:`FilterResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.rotation.frames import Frame

__all__ = ["FilterResult"]

Array = NDArray[np.float64]


@dataclass
class FilterResult:
    """Output of a batch run.

    Attributes
    ----------
    quat : ndarray, shape (N, 4)
        Orientation after each sample, body → ``frame``.
    bias : ndarray, shape (N, 3) or None
        Estimated gyroscope bias in rad/s, body frame, for filters that estimate it.
    flags : dict of str to ndarray of bool, shape (N,)
        Per-sample diagnostics; keys from :data:`~poise.fusion.base.FLAG_NAMES`.
    frame : Frame
        Earth frame of ``quat``.
    extra : dict of str to ndarray
        Filter-specific internal signals (e.g. error covariance diagonal), for diagnostics.
    """

    quat: Array
    bias: Array | None = None
    flags: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    frame: Frame = Frame.ENU
    extra: dict[str, Array] = field(default_factory=dict)

    def to_pandas(self, t: ArrayLike | None = None) -> Any:
        """The result as a DataFrame: one row per sample, the orientation output's columns.

        Parameters
        ----------
        t : array_like, shape (N,), optional
            Sample times in s, the index (named ``t``); default the sample number.

        Returns
        -------
        pandas.DataFrame
            ``qw qx qy qz roll_deg pitch_deg yaw_deg`` (intrinsic Z-Y-X, degrees, in
            :attr:`frame`), ``flag_<name>`` (bool) per flag, ``bias_x_rad_s …`` when the
            filter estimates a gyro bias; ``attrs["frame"]`` names the frame.
        """
        import pandas as pd

        from poise.rotation import euler_from_quaternion

        n = len(self.quat)
        cols: dict[str, Any] = {c: self.quat[:, i] for i, c in enumerate(("qw", "qx", "qy", "qz"))}
        rpy = np.full((n, 3), np.nan)
        ok = np.all(np.isfinite(self.quat), axis=1)
        if ok.any():
            ypr, _gimbal = euler_from_quaternion(self.quat[ok], "ZYX", return_flags=True)
            rpy[ok] = np.degrees(np.asarray(ypr)[:, ::-1])
        for i, c in enumerate(("roll_deg", "pitch_deg", "yaw_deg")):
            cols[c] = rpy[:, i]
        for k, v in self.flags.items():
            cols[f"flag_{k}"] = np.asarray(v, dtype=bool)
        if self.bias is not None:
            for i, c in enumerate(("bias_x_rad_s", "bias_y_rad_s", "bias_z_rad_s")):
                cols[c] = self.bias[:, i]
        index = pd.RangeIndex(n, name="sample") if t is None else pd.Index(np.asarray(t), name="t")
        df = pd.DataFrame(cols, index=index)
        df.attrs["frame"] = self.frame.name
        return df
