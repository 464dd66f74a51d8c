r"""Error model of one sensor triad (gyroscope, accelerometer or magnetometer).

A triad reads

.. math::
    y_k = \mathrm{sat}\Big(\mathrm{quant}\big(T\,x_k + b + b_{\mathrm{drift},k}
          + n_k\big)\Big), \qquad T = \mathrm{diag}(s)\,M,

with :math:`x_k` the true quantity (rad/s, m/s², µT) in the triad's axes, :math:`s` the
per-axis scale factors, :math:`M` the 3×3 misalignment (rows = sensitive directions of the
three axes, unit diagonal for small misalignments), :math:`b` the constant bias,
:math:`b_{\mathrm{drift}}` a slowly varying bias (first-order Gauss–Markov "bias instability"
plus a random walk "rate random walk") and :math:`n_k` white noise.

The thesis's model :math:`X_{meas} = \Delta_{scal}(X_{real} + \Delta_{steady})` (5.1) is the
special case :math:`M = I`, :math:`s = \Delta_{scal}`, :math:`b = \Delta_{scal}\Delta_{steady}`
(:meth:`TriadErrorModel.from_thesis`).

White noise is given as a density :math:`N` (unit/√Hz). Sampled at :math:`f_s` the per-sample
standard deviation is :math:`\sigma = N\sqrt{f_s}`, so that the overlapping Allan deviation of
the samples is :math:`N/\sqrt{\tau}` — :math:`N` *is* the angle (velocity) random walk
coefficient of IEEE Std 952. (Datasheets quoting a one-sided density over a bandwidth
:math:`f_s/2` differ from this by √2; poise's presets state which figure they use.)
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from poise._validate import as_batch
from poise.errors import InputShapeError

__all__ = ["TriadErrorModel", "apply_triad_errors", "misalignment_matrix"]

Array = NDArray[np.float64]


def _vec3(x: ArrayLike, name: str) -> Array:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape == ():
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputShapeError(f"{name} must be a finite scalar or shape (3,); got {arr.shape}")
    return arr


def misalignment_matrix(angles: ArrayLike) -> Array:
    r"""Lower-triangular misalignment matrix from three small non-orthogonality angles.

    The x axis defines the frame, y lies in the x–y plane:

    .. math::
        M = \begin{pmatrix}1&0&0\\ \alpha_{yx}&1&0\\ \alpha_{zx}&\alpha_{zy}&1\end{pmatrix}

    (first order in the angles; rows are the sensitive directions). This is the part of a
    misalignment an accelerometer or gyro calibration can observe without an external
    reference; a rigid rotation of all three axes is an alignment (see
    :mod:`poise.calibrate.alignment`).

    Parameters
    ----------
    angles : array_like, shape (3,)
        ``[α_yx, α_zx, α_zy]`` in rad.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    a = _vec3(angles, "angles")
    return np.array([[1.0, 0.0, 0.0], [a[0], 1.0, 0.0], [a[1], a[2], 1.0]])


@dataclass(frozen=True)
class TriadErrorModel:
    """Deterministic and stochastic errors of one triad, in the triad's SI unit.

    Attributes
    ----------
    bias : ndarray, shape (3,)
        Constant bias ``b`` (unit of the quantity; default 0).
    scale : ndarray, shape (3,)
        Scale factors ``s`` (dimensionless; default 1).
    misalignment : ndarray, shape (3, 3)
        ``M`` (rows = sensitive directions; default identity). See :func:`misalignment_matrix`.
    noise_density : ndarray, shape (3,)
        White-noise density ``N`` (unit/√Hz; default 0). Per-sample σ = N √f_s.
    bias_instability : ndarray, shape (3,)
        Standard deviation of a first-order Gauss–Markov bias (unit; default 0).
    bias_correlation_time : float
        Its correlation time in s (default 100 s).
    bias_random_walk : ndarray, shape (3,)
        Random-walk coefficient ``K`` of the bias (unit·√Hz, i.e. unit/√s; default 0):
        Allan deviation ``K √(τ/3)``.
    quantization : float
        LSB size (unit; 0 = none).
    range : float
        Full-scale range: readings are clipped to ``±range`` (unit; ``inf`` = none).
    sharpness_noise : tuple of float
        ``(slope, intercept)``: extra white noise whose per-sample variance is
        ``intercept + slope·|ω̇|²`` (unit², with ``ω̇`` in rad/s²) — the motion-dependent
        accelerometer noise of thesis (5.3). Default ``(0, 0)`` (none).
    """

    bias: Array = field(default_factory=lambda: np.zeros(3))
    scale: Array = field(default_factory=lambda: np.ones(3))
    misalignment: Array = field(default_factory=lambda: np.eye(3))
    noise_density: Array = field(default_factory=lambda: np.zeros(3))
    bias_instability: Array = field(default_factory=lambda: np.zeros(3))
    bias_correlation_time: float = 100.0
    bias_random_walk: Array = field(default_factory=lambda: np.zeros(3))
    quantization: float = 0.0
    range: float = float("inf")
    sharpness_noise: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("bias", "scale", "noise_density", "bias_instability", "bias_random_walk"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        m = np.asarray(self.misalignment, dtype=np.float64)
        if m.shape != (3, 3) or not np.all(np.isfinite(m)):
            raise InputShapeError(f"misalignment must be a finite (3, 3) matrix; got {m.shape}")
        object.__setattr__(self, "misalignment", m)
        for name in ("noise_density", "bias_instability", "bias_random_walk"):
            if np.any(getattr(self, name) < 0):
                raise ValueError(f"{name} must be non-negative")
        if not self.bias_correlation_time > 0:
            raise ValueError("bias_correlation_time must be positive (s)")
        if self.quantization < 0 or not self.range > 0:
            raise ValueError("quantization must be ≥ 0 and range > 0")
        slope, intercept = self.sharpness_noise
        if slope < 0 or intercept < 0:
            raise ValueError("sharpness_noise (slope, intercept) must be non-negative")

    @classmethod
    def from_thesis(cls, scale: ArrayLike, steady: ArrayLike, **kwargs: object) -> TriadErrorModel:
        """The thesis's model (5.1): ``X_meas = Δscal (X_real + Δsteady)``.

        Parameters
        ----------
        scale : float or array_like, shape (3,)
            ``Δscal`` per axis.
        steady : float or array_like, shape (3,)
            ``Δsteady`` per axis (unit of the quantity, *before* scaling).
        **kwargs
            Further fields (noise, quantisation, …) of :class:`TriadErrorModel`.
        """
        s = _vec3(scale, "scale")
        return cls(bias=s * _vec3(steady, "steady"), scale=s, **kwargs)  # type: ignore[arg-type]

    @property
    def matrix(self) -> Array:
        """``T = diag(scale) @ misalignment``, shape (3, 3): the deterministic gain."""
        return self.scale[:, None] * self.misalignment

    @property
    def steady(self) -> Array:
        """The thesis's ``Δsteady = bias / scale`` (5.1), shape (3,)."""
        return self.bias / self.scale

    def with_(self, **changes: object) -> TriadErrorModel:
        """A copy with some fields changed (validated like a new model).

        Parameters
        ----------
        **changes
            New values by field name: ``bias``, ``scale``, ``misalignment``,
            ``noise_density``, ``bias_instability``, ``bias_correlation_time``,
            ``bias_random_walk``, ``quantization``, ``range``, ``sharpness_noise`` (units and
            shapes as in the class docstring).

        Returns
        -------
        TriadErrorModel

        Raises
        ------
        TypeError
            A key that is not a field of :class:`TriadErrorModel`.
        InputShapeError, ValueError
            A new value that fails the checks of the constructor.
        """
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise TypeError(
                f"TriadErrorModel has no field(s) {', '.join(map(repr, unknown))}; fields are "
                f"{', '.join(f.name for f in fields(self))}"
            )
        return replace(self, **changes)  # type: ignore[arg-type]

    def white_sigma(self, rate_hz: float) -> Array:
        """Per-sample white-noise standard deviation ``N √f_s``.

        Parameters
        ----------
        rate_hz : float
            Sample rate f_s in Hz.

        Returns
        -------
        ndarray, shape (3,)
            σ per axis, unit of the quantity (e.g. rad/s).
        """
        return self.noise_density * np.sqrt(rate_hz)


def _drift(model: TriadErrorModel, n: int, dt: float, rng: np.random.Generator) -> Array:
    out = np.zeros((n, 3))
    if np.any(model.bias_instability > 0):
        phi = np.exp(-dt / model.bias_correlation_time)
        drive = rng.normal(size=(n, 3)) * model.bias_instability * np.sqrt(1.0 - phi * phi)
        gm0 = rng.normal(size=3) * model.bias_instability
        gm = lfilter([1.0], [1.0, -phi], drive, axis=0, zi=(phi * gm0)[None, :])[0]
        out += gm
    if np.any(model.bias_random_walk > 0):
        steps = rng.normal(size=(n, 3)) * model.bias_random_walk * np.sqrt(dt)
        steps[0] = 0.0
        out += np.cumsum(steps, axis=0)
    return out


def apply_triad_errors(
    truth: ArrayLike,
    model: TriadErrorModel,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    angular_acceleration: ArrayLike | None = None,
) -> Array:
    """Turn the true quantity into the triad's readings.

    Parameters
    ----------
    truth : array_like, shape (N, 3)
        True quantity in the triad's axes (rad/s, m/s² or µT), sampled at ``rate_hz``.
    model : TriadErrorModel
    rate_hz : float
        Sample rate in Hz (sets the per-sample noise σ = N √f_s and the drift steps).
    rng : numpy.random.Generator
        Source of the noise (seed it for reproducibility).
    angular_acceleration : array_like, shape (N, 3), optional
        Body angular acceleration in rad/s², needed when ``model.sharpness_noise`` is set.

    Returns
    -------
    ndarray, shape (N, 3)
        Readings, quantised and clipped to ``±model.range``.
    """
    x, _ = as_batch(truth, "truth", (3,))
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive; got {rate_hz}")
    n = len(x)
    y = x @ model.matrix.T + model.bias
    y += _drift(model, n, 1.0 / rate_hz, rng)
    y += rng.normal(size=(n, 3)) * model.white_sigma(rate_hz)
    slope, intercept = model.sharpness_noise
    if slope > 0 or intercept > 0:
        if angular_acceleration is None:
            if slope > 0:
                raise ValueError(
                    "model.sharpness_noise has a slope: pass angular_acceleration (N, 3) rad/s²"
                )
            w2 = np.zeros(n)
        else:
            wd, _ = as_batch(angular_acceleration, "angular_acceleration", (3,))
            if len(wd) != n:
                raise InputShapeError("angular_acceleration must have as many rows as truth")
            w2 = np.einsum("ij,ij->i", wd, wd)
        y += rng.normal(size=(n, 3)) * np.sqrt(intercept + slope * w2)[:, None]
    if model.quantization > 0:
        y = np.round(y / model.quantization) * model.quantization
    if np.isfinite(model.range):
        np.clip(y, -model.range, model.range, out=y)
    return y
