"""The estimators :mod:`poise.fusion.bench` runs: poise's filters and the peers, frames converted.

Every estimator turns a trial's IMU data into body → ENU quaternions. Peers (optional
packages):

- ``vqf`` — ``vqf.VQF(dt).updateBatch(gyr, acc, mag)`` (online, ENU);
- ``vqf-offline`` — ``vqf.offlineVQF(gyr, acc, mag, dt, None)`` (ENU);
- ``fusion`` — imufusion's ``Ahrs`` with the settings its README recommends (gain 0.5,
  gyroscope range 2000 °/s, acceleration and magnetic rejection 10°, rejection timeout 5 s) and
  its gyroscope ``Bias`` (offset) algorithm; NWU convention, gyro in °/s, acc in g;
- ``ahrs-madgwick`` and ``ahrs-mahony`` — ``ahrs.filters.Madgwick``/``Mahony`` with their
  defaults and ``frequency``; ahrs 0.4's Madgwick reports NWU and its Mahony ENU (tests pin
  both); pure Python, hence slow: :attr:`Estimator.sample_limit` can cap their samples.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from dataclasses import asdict, is_dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.rotation.frames import Frame, convert_orientation

__all__ = [
    "Estimator",
    "FilterEstimator",
    "PeerEstimator",
    "PEER_NAMES",
    "available_peers",
    "peer_estimators",
]

Array = NDArray[np.float64]
_WARMUP = 200  # samples run once before timing (numba compilation, caches)


class Estimator:
    """Something that turns a trial's IMU data into body → ENU quaternions.

    Attributes
    ----------
    label : str
        Name in tables and JSON.
    sample_limit : int or None
        Run (and score) only the first ``sample_limit`` samples of each trial.
    """

    label: str = "estimator"
    sample_limit: int | None = None

    def estimate(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
        """Orientation after each sample, body → ENU, shape (N, 4).

        Parameters
        ----------
        gyr : ndarray, shape (N, 3)
            Angular rate in rad/s, body frame.
        acc : ndarray, shape (N, 3)
            Specific force in m/s².
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (N, 4)
            Orientation after each sample, body → ENU ``[w, x, y, z]``.
        """
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """Settings, for the JSON report."""
        return {"label": self.label}


class FilterEstimator(Estimator):
    """A registered poise filter (:func:`poise.fusion.registry.get_filter`).

    Parameters
    ----------
    name : str
        Registry name, e.g. ``"mekf"``.
    params : params dataclass, optional
        The filter's ``params_type`` instance; its defaults if None.
    use_mag : bool, default True
        9-D; False runs 6-D (magnetometer ignored).
    label : str, optional
        Defaults to ``name`` (with ``-6d`` appended for 6-D).
    """

    def __init__(
        self, name: str, params: Any = None, *, use_mag: bool = True, label: str | None = None
    ) -> None:
        from poise.fusion.registry import get_filter

        self.cls = get_filter(name)
        self.name = name
        self.params = params if params is not None else self.cls.params_type()
        self.use_mag = use_mag
        self.label = label or (name if use_mag else f"{name}-6d")

    def estimate(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
        """Run a fresh filter over the samples (``mag`` is dropped when ``use_mag`` is False).

        Parameters
        ----------
        gyr : ndarray, shape (N, 3)
            Angular rate in rad/s, body frame.
        acc : ndarray, shape (N, 3)
            Specific force in m/s².
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (N, 4)
            Orientation after each sample, body → ENU ``[w, x, y, z]``.
        """
        f = self.cls(self.params, dt)
        return f.run(gyr, acc, mag if self.use_mag else None).quat

    def warm_up(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> None:
        """Run a short prefix once (compiles numba kernels before timing).

        Parameters
        ----------
        gyr, acc : ndarray, shape (N, 3)
            Angular rate (rad/s) and specific force (m/s²); the first 200 samples are used.
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.
        """
        self.estimate(gyr[:_WARMUP], acc[:_WARMUP], None if mag is None else mag[:_WARMUP], dt)

    def describe(self) -> dict[str, Any]:
        p = asdict(self.params) if is_dataclass(self.params) else repr(self.params)
        return {"label": self.label, "filter": self.name, "use_mag": self.use_mag, "params": p}


#: Peer estimator names, in table order.
PEER_NAMES = ("vqf", "vqf-offline", "fusion", "ahrs-madgwick", "ahrs-mahony")
_PEER_PACKAGE = {
    "vqf": "vqf",
    "vqf-offline": "vqf",
    "fusion": "imufusion",
    "ahrs-madgwick": "ahrs",
    "ahrs-mahony": "ahrs",
}
_SLOW_PEERS = ("ahrs-madgwick", "ahrs-mahony")


def available_peers() -> list[str]:
    """The peers whose package is installed."""
    return [p for p in PEER_NAMES if importlib.util.find_spec(_PEER_PACKAGE[p]) is not None]


def _vqf(gyr: Array, acc: Array, mag: Array | None, dt: float, offline: bool) -> Array:
    import vqf

    g, a = np.ascontiguousarray(gyr), np.ascontiguousarray(acc)
    m = None if mag is None else np.ascontiguousarray(mag)
    key = "quat6D" if m is None else "quat9D"
    if offline:
        return np.asarray(vqf.offlineVQF(g, a, m, dt, None)[key])
    v = vqf.VQF(dt)
    out = v.updateBatch(g, a) if m is None else v.updateBatch(g, a, m)
    return np.asarray(out[key])


def _fusion(gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
    import imufusion

    rate = 1.0 / dt
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(
            sample_rate=rate,
            convention=imufusion.CONVENTION_NWU,
            gain=0.5,
            gyroscope_range=2000.0,
            acceleration_rejection=10.0,
            magnetic_rejection=10.0,
            rejection_timeout=5.0,  # s (imufusion >= 1.3; README: "5 seconds")
        )
    )
    bias = imufusion.Bias()
    bias.set_settings(imufusion.BiasSettings(sample_rate=rate))
    g_dps = np.degrees(gyr)
    a_g = acc / 9.80665
    q = np.empty((len(gyr), 4))
    for k in range(len(gyr)):
        g = bias.update(g_dps[k])
        if mag is None:
            ahrs.update_no_magnetometer(g, a_g[k])
        else:
            ahrs.update(g, a_g[k], mag[k])
        q[k] = ahrs.get_quaternion()
    return convert_orientation(q, Frame.NWU, Frame.ENU)


def _ahrs(gyr: Array, acc: Array, mag: Array | None, dt: float, which: str) -> Array:
    from ahrs.filters import Madgwick, Mahony

    cls, frame = (Madgwick, Frame.NWU) if which == "madgwick" else (Mahony, Frame.ENU)
    f = cls(gyr=gyr, acc=acc, mag=mag, frequency=1.0 / dt)
    return convert_orientation(np.asarray(f.Q, dtype=np.float64), frame, Frame.ENU)


class PeerEstimator(Estimator):
    """A peer library's estimator (one of :data:`PEER_NAMES`), output converted to ENU.

    Parameters
    ----------
    name : str
        One of :data:`PEER_NAMES`.
    use_mag : bool, default True
        9-D; False runs the peer's 6-D variant.
    sample_limit : int, optional
        Run only the first ``sample_limit`` samples of each trial (for the slow ahrs peers).
    """

    def __init__(self, name: str, *, use_mag: bool = True, sample_limit: int | None = None):
        if name not in PEER_NAMES:
            raise ValueError(f"unknown peer {name!r}; available: {', '.join(PEER_NAMES)}")
        if importlib.util.find_spec(_PEER_PACKAGE[name]) is None:
            raise ImportError(f"peer {name!r} needs the package {_PEER_PACKAGE[name]!r}")
        self.name = name
        self.use_mag = use_mag
        self.sample_limit = sample_limit
        self.label = name if use_mag else f"{name}-6d"

    def estimate(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
        """Run the peer over the samples (``mag`` is dropped when ``use_mag`` is False).

        Parameters
        ----------
        gyr : ndarray, shape (N, 3)
            Angular rate in rad/s, body frame.
        acc : ndarray, shape (N, 3)
            Specific force in m/s².
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (N, 4)
            Orientation after each sample, body → ENU ``[w, x, y, z]``.
        """
        m = mag if self.use_mag else None
        if self.name in ("vqf", "vqf-offline"):
            return _vqf(gyr, acc, m, dt, offline=self.name == "vqf-offline")
        if self.name == "fusion":
            return _fusion(gyr, acc, m, dt)
        return _ahrs(gyr, acc, m, dt, self.name.removeprefix("ahrs-"))

    def describe(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "peer": self.name,
            "use_mag": self.use_mag,
            "sample_limit": self.sample_limit,
        }


def peer_estimators(
    names: Sequence[str] | None = None, *, use_mag: bool = True, slow_limit: int | None = None
) -> list[PeerEstimator]:
    """Peer estimators for ``names`` (default: every installed peer).

    Parameters
    ----------
    names : sequence of str, optional
        Peers among :data:`PEER_NAMES`; default :func:`available_peers`.
    use_mag : bool, default True
        9-D; False runs the peers' 6-D variants.
    slow_limit : int, optional
        ``sample_limit`` of the slow (pure-Python ahrs) peers; the others run in full.

    Returns
    -------
    list of PeerEstimator

    Raises
    ------
    ValueError
        If a name is not in :data:`PEER_NAMES`.
    ImportError
        If a named peer's package is not installed.
    """
    chosen = available_peers() if names is None else list(names)
    return [
        PeerEstimator(n, use_mag=use_mag, sample_limit=slow_limit if n in _SLOW_PEERS else None)
        for n in chosen
    ]
