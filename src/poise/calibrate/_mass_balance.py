r"""Balancing an air-bearing platform: trim-mass moves that put the centre of mass on the centre.

Trim masses ``m_i`` slide along body axes ``a_i`` (lead screws) by ``s_i``, and masses
``μ_j ≥ 0`` may be added at sites ``p_j``. The unbalance becomes

.. math::

    M' r' = M r + \sum_i m_i a_i s_i + \sum_j μ_j p_j ,\qquad M' = M + \sum_j μ_j ,

so the moves solve ``C u = −M r̂`` for ``u = [s, μ]``, ``C = [m_i a_i, p_j]`` — bounded least
squares (:func:`scipy.optimize.lsq_linear`, within each screw's travel and each site's
largest mass) with a tiny ridge that picks the smallest moves when there are more trims than
axes. The true offset left is ``r' = (M r − M r̂ + C u + M r̂)/M'``: the estimate's error
``(M r − M r̂)/M'`` plus what the trims could not reach, so its covariance is
``Cov(M r̂)/M'²``. The inertia after the moves follows from the parallel-axis theorem for
point masses: ``J' = J + Σ m_i (P(p_i + a_i s_i) − P(p_i)) + Σ μ_j P(p_j)`` with
``P(p) = |p|² I − p pᵀ`` (a trim's inertia about its own centre does not change when it
slides; an added mass is taken as a point).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import ParameterError

if TYPE_CHECKING:
    from poise.calibrate.mass_properties import MassPropertiesEstimate
    from poise.plants.air_bearing import AirBearingParams

__all__ = ["SlidingMass", "MassSite", "BalanceResult", "balance_masses"]

Array = NDArray[np.float64]


def _vec3(v: ArrayLike, name: str) -> Array:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be a finite shape-(3,) vector; got {v!r}")
    return a


def point_inertia(p: Array) -> Array:
    """``P(p) = |p|² I − p pᵀ``: the inertia of a unit point mass at ``p`` about the origin."""
    return float(p @ p) * np.eye(3) - np.outer(p, p)


@dataclass(frozen=True)
class SlidingMass:
    """A trim mass on a lead screw.

    Attributes
    ----------
    mass : float
        ``m`` in kg (> 0).
    axis : ndarray, shape (3,)
        Direction of travel, body frame (normalised here).
    position : ndarray, shape (3,)
        Where its centre is now, m from the bearing's centre, body frame (default origin).
    travel : tuple of float
        Allowed move ``(low, high)`` along ``axis`` from ``position``, m (default unbounded).
    """

    mass: float
    axis: Array
    position: Array = dataclasses.field(default_factory=lambda: np.zeros(3))
    travel: tuple[float, float] = (-math.inf, math.inf)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ParameterError(f"SlidingMass.mass must be a positive mass in kg; got {self.mass}")
        a = _vec3(self.axis, "SlidingMass.axis")
        if np.linalg.norm(a) == 0:
            raise ParameterError("SlidingMass.axis must not be zero")
        object.__setattr__(self, "axis", a / np.linalg.norm(a))
        object.__setattr__(self, "position", _vec3(self.position, "SlidingMass.position"))
        lo, hi = (float(v) for v in self.travel)
        if not lo <= 0.0 <= hi:
            raise ParameterError(
                f"SlidingMass.travel must hold 0 (low ≤ 0 ≤ high); got {self.travel}"
            )
        object.__setattr__(self, "travel", (lo, hi))


@dataclass(frozen=True)
class MassSite:
    """A place where mass may be added (a threaded hole for washers).

    Attributes
    ----------
    position : ndarray, shape (3,)
        m from the bearing's centre, body frame.
    max_mass : float
        Largest mass to add there in kg (default unbounded).
    """

    position: Array
    max_mass: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "MassSite.position"))
        if not self.max_mass > 0:
            raise ParameterError(f"MassSite.max_mass must be > 0 kg; got {self.max_mass}")


@dataclass(frozen=True)
class BalanceResult:
    """The balancing moves and what they are predicted to leave (SI units).

    Attributes
    ----------
    moves : ndarray, shape (k,)
        Displacement of each sliding mass along its axis, m.
    added : ndarray, shape (s,)
        Mass to add at each site, kg.
    new_mass : float
        Floating mass after the additions, kg.
    predicted_offset : ndarray, shape (3,)
        Centre-of-mass offset the estimate predicts after the moves, m (zero unless the
        trims' reach or travel falls short).
    offset_std : ndarray, shape (3,)
        Standard deviation of the true offset left, per axis, m (the estimate's uncertainty).
    offset_bound : float
        Radius that holds the true offset left with probability ``level`` (the largest
        semi-axis of the χ²₃ ellipsoid), m.
    new_inertia : ndarray, shape (3, 3)
        Inertia after the moves (parallel-axis), kg·m².
    level : float
        Probability of :attr:`offset_bound`.
    sliding : tuple of SlidingMass
    sites : tuple of MassSite
    """

    moves: Array
    added: Array
    new_mass: float
    predicted_offset: Array
    offset_std: Array
    offset_bound: float
    new_inertia: Array
    level: float
    sliding: tuple[SlidingMass, ...]
    sites: tuple[MassSite, ...]

    def unbalance_change(self) -> Array:
        """``Σ m_i a_i s_i + Σ μ_j p_j`` in kg·m, shape (3,)."""
        d = np.zeros(3)
        for s, m in zip(self.sliding, self.moves, strict=True):
            d += s.mass * s.axis * m
        for site, mu in zip(self.sites, self.added, strict=True):
            d += mu * site.position
        return d

    def inertia_change(self) -> Array:
        """The parallel-axis change of the inertia in kg·m², shape (3, 3)."""
        dj = np.zeros((3, 3))
        for s, m in zip(self.sliding, self.moves, strict=True):
            dj += s.mass * (point_inertia(s.position + s.axis * m) - point_inertia(s.position))
        for site, mu in zip(self.sites, self.added, strict=True):
            dj += mu * point_inertia(site.position)
        return dj

    def apply_to(self, params: AirBearingParams) -> AirBearingParams:
        """The platform ``params`` (the truth, in simulation) after the moves.

        The added masses join the floating mass, the unbalance changes by
        :meth:`unbalance_change` and the inertia by :meth:`inertia_change`; everything else
        (wheels, lab field, drag, gravity) is kept.

        Parameters
        ----------
        params : AirBearingParams
            The platform before the moves: ``mass`` in kg, ``com_offset`` in m and
            ``inertia`` in kg·m² about the bearing's centre, body frame (e.g. the truth the
            excitation was simulated on).

        Returns
        -------
        AirBearingParams
            A copy with ``mass`` ``M' = M + Σ μ_j`` (kg), ``com_offset``
            ``r' = (M r + Σ m_i a_i s_i + Σ μ_j p_j)/M'`` (m, shape (3,)) and ``inertia``
            ``J + ΔJ`` (kg·m², shape (3, 3)).
        """
        new_mass = params.mass + float(np.sum(self.added))
        r = (params.unbalance + self.unbalance_change()) / new_mass
        return dataclasses.replace(
            params, inertia=params.inertia + self.inertia_change(), mass=new_mass, com_offset=r
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (SI units)."""
        return {
            "moves_m": self.moves.tolist(),
            "added_kg": self.added.tolist(),
            "new_mass_kg": self.new_mass,
            "predicted_offset_m": self.predicted_offset.tolist(),
            "offset_std_m": self.offset_std.tolist(),
            "offset_bound_m": self.offset_bound,
            "level": self.level,
            "new_inertia_kg_m2": self.new_inertia.tolist(),
        }


def balance_masses(
    estimate: MassPropertiesEstimate,
    sliding: Sequence[SlidingMass] = (),
    sites: Sequence[MassSite] = (),
    level: float = 0.95,
) -> BalanceResult:
    """The trim moves that bring the centre of mass onto the bearing's centre.

    Parameters
    ----------
    estimate : MassPropertiesEstimate
        From :func:`~poise.calibrate.mass_properties.identify_mass_properties`.
    sliding : sequence of SlidingMass
        Trim masses on lead screws (e.g. three, on x, y and z).
    sites : sequence of MassSite
        Places where mass may be added.
    level : float
        Probability of the predicted residual-offset bound (default 0.95).

    Returns
    -------
    BalanceResult

    Raises
    ------
    ParameterError
        No trims, or a level outside (0, 1).
    """
    from scipy.optimize import lsq_linear
    from scipy.stats import chi2

    sliding, sites = tuple(sliding), tuple(sites)
    if not sliding and not sites:
        raise ParameterError("balance_masses needs at least one SlidingMass or MassSite")
    if not 0.0 < level < 1.0:
        raise ParameterError(f"level must be in (0, 1); got {level}")
    cols = [s.mass * s.axis for s in sliding] + [site.position for site in sites]
    c = np.column_stack(cols)
    lo = np.array([s.travel[0] for s in sliding] + [0.0] * len(sites))
    hi = np.array([s.travel[1] for s in sliding] + [site.max_mass for site in sites])
    target = -np.asarray(estimate.unbalance, dtype=float)
    scale = np.linalg.norm(c, axis=0)
    if np.any(scale == 0):
        raise ParameterError("a MassSite at the bearing's centre cannot change the unbalance")
    ridge = 1e-6 * float(np.max(scale))
    a = np.vstack([c / scale, ridge * np.eye(len(cols))])
    b = np.r_[target, np.zeros(len(cols))]
    res = lsq_linear(a, b, bounds=(lo * scale, hi * scale), lsmr_tol="auto", tol=1e-14)
    u = res.x / scale
    k = len(sliding)
    moves, added = u[:k], u[k:]
    new_mass = estimate.mass + float(np.sum(added))
    predicted = (estimate.unbalance + c @ u) / new_mass
    cov = estimate.covariance[6:9, 6:9] / new_mass**2
    offset_std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    bound = float(np.sqrt(chi2.ppf(level, 3) * max(np.linalg.eigvalsh(cov)[-1], 0.0)))
    out = BalanceResult(
        moves=moves,
        added=added,
        new_mass=new_mass,
        predicted_offset=predicted,
        offset_std=offset_std,
        offset_bound=bound,
        new_inertia=np.zeros((3, 3)),
        level=level,
        sliding=sliding,
        sites=sites,
    )
    return dataclasses.replace(out, new_inertia=estimate.inertia + out.inertia_change())
