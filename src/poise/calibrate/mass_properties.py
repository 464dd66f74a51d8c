r"""Mass properties of an air-bearing platform: inertia tensor and unbalance from a motion.

The platform (:mod:`poise.plants.air_bearing`) obeys, about the bearing's centre and in the
body frame, ``Ḣ + ω × H = (M r) × g_B − c_b ω`` with ``H = J ω + h``, ``h = A I_w Ω`` the
wheels' momentum (their speeds ``Ω`` relative to the body, from the encoders; the wheels' axial
inertia ``I_w`` from the datasheet), ``g_B = Rᵀ(q) (0, 0, −g)``. It is linear in the ten
unknowns ``θ = [J_xx, J_yy, J_zz, J_xy, J_xz, J_yz, (Mr)_x, (Mr)_y, (Mr)_z, c_b]``: the
inertia tensor ``J`` (kg·m², the wheels held rigid, their axial inertia included), the
*unbalance* ``M r`` (kg·m; the floating mass ``M`` is weighed, so the centre-of-mass offset
``r`` follows) and the air film's drag ``c_b`` (N·m·s/rad). The wheel friction acts between
wheel and body and drops out; so do the motor torques.

Two formulations (:func:`identify_mass_properties`, ``method``):

``"momentum"`` (default; needs the attitude ``q``, e.g. from the MEKF on the IMU)
    The Earth-frame momentum balance ``Ḣ_E = (R Mr) × g_E − c_b R ω``, ``H_E = R(q) H``,
    weighted by smooth windows ``φ`` and integrated by parts, so that no measured signal is
    differentiated (the modulating-function method; rows in
    :mod:`poise.calibrate._mass_properties_regression`). A constant heading error of the
    attitude drops out (a rotation about the vertical leaves ``g_E`` alone).
``"differential"`` (needs only ``g_B``, e.g. from the accelerometer)
    The body-frame equation with ``ω̇`` and ``ḣ`` from a Savitzky–Golay differentiator.
    Differentiated gyro noise is an error in the regressors, which biases ``J`` low
    (errors-in-variables attenuation: −1 % to −4 % on the consumer-MEMS preset with 1 s to
    0.5 s windows, ``benchmarks/mass_properties_recovery.py``); the momentum method is the one
    to use.

Uncertainty: ordinary least squares on column-scaled regressors; the covariance is the
Newey–West sandwich ``(XᵀX)⁻¹ S (XᵀX)⁻¹`` on the per-window scores ``X_kᵀ e_k`` with Bartlett
weights over ``lag`` neighbouring windows (the windows overlap, and the attitude and gyro-bias
errors are slow, so neighbouring residuals are correlated), with a small-sample factor
``K/(K − p)``. Intervals are ``θ̂ ± t_{0.975, ν} σ̂`` with ``ν`` the number of independent
windows less the number of unknowns; the principal moments' standard deviations are by the
delta method, ``∂λ_i/∂J = v_i v_iᵀ``. Systematic errors are not in the interval: a gyro scale
error ``s`` scales ``J`` by about ``1/s`` (calibrate the gyro first, ``poise calibrate
gyro``), and a wrong ``I_w`` scales it by the same factor.

Balancing (:func:`balance_masses`) is in :mod:`poise.calibrate._mass_balance`; the excitation
(:func:`design_excitation`, :func:`simulate_excitation`) in
:mod:`poise.calibrate._mass_properties_excitation`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.calibrate._mass_balance import BalanceResult, MassSite, SlidingMass, balance_masses
from poise.calibrate._mass_properties_excitation import (
    ExcitationRun,
    design_excitation,
    equilibrium_attitude,
    estimate_attitude,
    simulate_excitation,
)
from poise.calibrate._mass_properties_regression import (
    PARAM_NAMES,
    differential_rows,
    momentum_rows,
    solve,
)
from poise.conventions import GRAVITY
from poise.errors import InputShapeError, NonFiniteInputError, ParameterError
from poise.plants.wheel_array import WheelArray
from poise.rotation.dcm import matrix_from_quaternion

__all__ = [
    "MassPropertiesEstimate",
    "PoorExcitationWarning",
    "identify_mass_properties",
    "identify_from_run",
    "balance_masses",
    "SlidingMass",
    "MassSite",
    "BalanceResult",
    "ExcitationRun",
    "design_excitation",
    "simulate_excitation",
    "estimate_attitude",
    "equilibrium_attitude",
]

Array = NDArray[np.float64]

_IJ = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


class PoorExcitationWarning(UserWarning):
    """The motion does not make every mass property observable (an ill-conditioned fit)."""


def inertia_from_vector(j: Array) -> Array:
    """The symmetric tensor from ``[J_xx, J_yy, J_zz, J_xy, J_xz, J_yz]``, shape (3, 3)."""
    m = np.empty((3, 3))
    for v, (a, b) in zip(j, _IJ, strict=True):
        m[a, b] = m[b, a] = v
    return m


@dataclass(frozen=True)
class MassPropertiesEstimate:
    """Identified inertia tensor and unbalance, with their covariance (SI units).

    Attributes
    ----------
    inertia : ndarray, shape (3, 3)
        ``J`` in kg·m² about the bearing's centre, body frame (wheels held rigid).
    unbalance : ndarray, shape (3,)
        ``M r`` in kg·m, body frame.
    mass : float
        ``M`` in kg (given, not estimated).
    drag : float
        Air-film drag ``c_b`` in N·m·s/rad (0 when not fitted).
    theta : ndarray, shape (10,)
        All unknowns in the order of :attr:`names`.
    covariance : ndarray, shape (10, 10)
        Their covariance (see the module notes).
    dof : int
        Degrees of freedom of the t quantile.
    condition : float
        Condition number of the column-scaled regressor (1 is ideal; above
        ``cond_warn`` the fit warns).
    residual_rms : float
        RMS residual of the regression rows (N·m·s for the momentum method, N·m otherwise).
    n_windows : int
        Number of windows (momentum) or kept samples (differential).
    method : str
        ``"momentum"`` or ``"differential"``.
    """

    inertia: Array
    unbalance: Array
    mass: float
    drag: float
    theta: Array
    covariance: Array
    dof: int
    condition: float
    residual_rms: float
    n_windows: int
    method: str

    names = PARAM_NAMES

    @property
    def std(self) -> Array:
        """Standard deviations of :attr:`theta`, shape (10,)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def quantile(self, level: float = 0.95) -> float:
        """The two-sided Student-t quantile for a ``level`` interval.

        Parameters
        ----------
        level : float, default 0.95
            Coverage probability of the interval, in (0, 1).

        Returns
        -------
        float
            ``t_{(1 + level)/2, ν}`` with ``ν`` = :attr:`dof` (dimensionless): the number of
            standard deviations either side of the estimate.
        """
        from scipy.stats import t as student_t

        return float(student_t.ppf(0.5 + level / 2.0, self.dof))

    def interval(self, level: float = 0.95) -> tuple[Array, Array]:
        """Lower and upper bounds of :attr:`theta` at ``level``, each shape (10,).

        ``θ̂ ± t σ̂`` with ``t`` from :meth:`quantile` and ``σ̂`` = :attr:`std`.

        Parameters
        ----------
        level : float, default 0.95
            Coverage probability of the interval, in (0, 1).

        Returns
        -------
        lower, upper : ndarray, shape (10,)
            Bounds of each unknown in the order of :attr:`names`, in its unit (kg·m² for the
            inertia entries, kg·m for the unbalance, N·m·s/rad for the drag).
        """
        half = self.quantile(level) * self.std
        return self.theta - half, self.theta + half

    @property
    def com_offset(self) -> Array:
        """``r = (M r)/M`` in m, shape (3,)."""
        return self.unbalance / self.mass

    @property
    def com_offset_std(self) -> Array:
        """Standard deviation of :attr:`com_offset` in m, shape (3,)."""
        return self.std[6:9] / self.mass

    @property
    def inertia_std(self) -> Array:
        """Standard deviations of the tensor's entries in kg·m², shape (3, 3)."""
        return inertia_from_vector(self.std[:6])

    @property
    def principal_moments(self) -> Array:
        """Principal moments in kg·m², ascending, shape (3,)."""
        return np.linalg.eigvalsh(self.inertia)

    @property
    def principal_axes(self) -> Array:
        """Principal axes as columns (body frame, right-handed), shape (3, 3)."""
        _, v = np.linalg.eigh(self.inertia)
        if np.linalg.det(v) < 0:
            v[:, 2] *= -1.0
        return v

    @property
    def principal_moments_std(self) -> Array:
        """Delta-method standard deviations of :attr:`principal_moments`, shape (3,)."""
        v = self.principal_axes
        grad = np.empty((3, 6))
        for i in range(3):
            for c, (a, b) in enumerate(_IJ):
                grad[i, c] = v[a, i] * v[b, i] * (1.0 if a == b else 2.0)
        cov = grad @ self.covariance[:6, :6] @ grad.T
        return np.sqrt(np.clip(np.diag(cov), 0.0, None))

    def to_dict(self, level: float = 0.95) -> dict[str, Any]:
        """A JSON-ready summary (SI units, ``level`` intervals).

        Parameters
        ----------
        level : float, default 0.95
            Coverage probability of the confidence intervals it lists (``com_offset_ci_m``
            and each parameter's ``ci``), in (0, 1).

        Returns
        -------
        dict
            Plain floats and lists: the method, mass (kg), inertia and its standard deviations
            (kg·m²), principal moments (kg·m²) and axes, unbalance (kg·m), centre-of-mass
            offset and its interval (m), drag (N·m·s/rad), each unknown's value, standard
            deviation and interval under ``parameters``, and ``level``, ``dof``,
            ``condition``, ``residual_rms`` and ``n_windows``.
        """
        lo, hi = self.interval(level)
        k = self.quantile(level)
        return {
            "method": self.method,
            "mass_kg": self.mass,
            "inertia_kg_m2": self.inertia.tolist(),
            "inertia_std_kg_m2": self.inertia_std.tolist(),
            "principal_moments_kg_m2": self.principal_moments.tolist(),
            "principal_moments_std_kg_m2": self.principal_moments_std.tolist(),
            "principal_axes": self.principal_axes.tolist(),
            "unbalance_kg_m": self.unbalance.tolist(),
            "com_offset_m": self.com_offset.tolist(),
            "com_offset_ci_m": [
                (self.com_offset - k * self.com_offset_std).tolist(),
                (self.com_offset + k * self.com_offset_std).tolist(),
            ],
            "drag_N_m_s": self.drag,
            "parameters": {
                n: {"value": float(v), "std": float(s), "ci": [float(a), float(b)]}
                for n, v, s, a, b in zip(self.names, self.theta, self.std, lo, hi, strict=True)
            },
            "level": level,
            "dof": self.dof,
            "condition": self.condition,
            "residual_rms": self.residual_rms,
            "n_windows": self.n_windows,
        }


def _array(v: ArrayLike, name: str, shape: tuple[int | None, ...], unit: str) -> Array:
    a = np.asarray(v, dtype=np.float64)
    bad = a.ndim != len(shape)
    if bad or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
        raise InputShapeError(f"{name} must have shape {shape} ({unit}); got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return a


def identify_mass_properties(
    t: ArrayLike,
    gyr: ArrayLike,
    wheel_speed: ArrayLike,
    wheel_torque: ArrayLike | None,
    q: ArrayLike | None,
    wheels: WheelArray,
    *,
    mass: float,
    gravity_body: ArrayLike | None = None,
    method: str = "auto",
    gravity: float = GRAVITY,
    window_s: float = 4.0,
    lag: int = 4,
    sg_window_s: float = 1.0,
    encoder_centred: bool = False,
    fit_drag: bool = True,
    cond_warn: float = 1.0e3,
) -> MassPropertiesEstimate:
    """Least-squares inertia tensor and unbalance from a recorded or simulated motion.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s, strictly increasing (uniform for ``"differential"``).
    gyr : array_like, shape (N, 3)
        Body rate in rad/s, body frame, bias removed (e.g. the mean of a rest) and calibrated.
    wheel_speed : array_like, shape (N, n)
        Wheel speeds relative to the body in rad/s. By default taken as encoder speeds: the
        count difference over the period *before* each sample (so they are re-centred on the
        samples by averaging neighbours); ``encoder_centred=True`` for instantaneous speeds.
    wheel_torque : array_like, shape (N, n), or None
        Motor torque commands in N·m. Not needed (the momentum balance uses the encoders, and
        the motor torque and the wheels' friction are internal); checked for shape only.
    q : array_like, shape (N, 4), or None
        Attitude body → Earth (ENU), ``[w, x, y, z]``, e.g. from the MEKF; needed by the
        momentum method.
    wheels : WheelArray
        Wheel axes and axial inertias.
    mass : float
        Floating mass ``M`` in kg (weighed).
    gravity_body : array_like, shape (N, 3), optional
        Gravity in the body frame in m/s² (pointing down; the accelerometer at rest reads its
        negative). Used by the differential method when ``q`` is not given.
    method : {"auto", "momentum", "differential"}
        ``"auto"``: momentum when ``q`` is given, else differential.
    gravity : float
        ``g`` in m/s².
    window_s : float
        Momentum windows' length in s (hop half of it), default 4 s.
    lag : int
        Newey–West lag in windows (default 4).
    sg_window_s : float
        Savitzky–Golay window of the differential method in s (default 1 s).
    encoder_centred : bool
        ``wheel_speed`` is instantaneous at ``t`` (default False: encoder differences).
    fit_drag : bool
        Estimate the air film's drag ``c_b`` (default True).
    cond_warn : float
        Warn (:class:`PoorExcitationWarning`) above this condition number of the scaled
        regressor, or when a principal moment's standard deviation exceeds 2 % of it.

    Returns
    -------
    MassPropertiesEstimate

    Raises
    ------
    ParameterError
        Too short a record, a non-positive mass, or a motion that leaves a parameter unknown.
    """
    ta = _array(t, "t", (None,), "s")
    n = len(ta)
    if n < 10 or np.any(np.diff(ta) <= 0):
        raise InputShapeError("t must be strictly increasing with at least 10 samples")
    w = _array(gyr, "gyr", (n, 3), "rad/s")
    if not isinstance(wheels, WheelArray):
        raise ParameterError(f"wheels must be a WheelArray; got {type(wheels).__name__}")
    spd = _array(wheel_speed, "wheel_speed", (n, wheels.n), "rad/s")
    if wheel_torque is not None:
        _array(wheel_torque, "wheel_torque", (n, wheels.n), "N·m")
    if not (math.isfinite(mass) and mass > 0):
        raise ParameterError(f"mass must be a positive mass in kg; got {mass!r}")
    if not encoder_centred:
        spd = spd.copy()
        spd[:-1] = 0.5 * (spd[:-1] + spd[1:])
    h = (spd * wheels.inertias) @ wheels.axes.T
    if method == "auto":
        method = "momentum" if q is not None else "differential"
    dt = float(np.median(np.diff(ta)))
    if method == "momentum":
        if q is None:
            raise ParameterError("the momentum method needs the attitude q (N, 4)")
        qa = _array(q, "q", (n, 4), "unit quaternion")
        length = int(round(window_s / dt)) + 1
        if length < 8 or length > n:
            raise ParameterError(
                f"window_s {window_s} s gives {length} samples per window for a record of {n}"
            )
        hop = max(length // 2, 1)
        x, y = momentum_rows(ta, w, h, matrix_from_quaternion(qa), gravity, length, hop)
        overlap = length / hop
    elif method == "differential":
        if gravity_body is not None:
            gb = _array(gravity_body, "gravity_body", (n, 3), "m/s²")
        elif q is not None:
            rot = matrix_from_quaternion(_array(q, "q", (n, 4), "unit quaternion"))
            gb = np.einsum("nji,j->ni", rot, np.array([0.0, 0.0, -gravity]))
        else:
            raise ParameterError("the differential method needs q or gravity_body")
        if np.ptp(np.diff(ta)) > 1e-6 * dt:
            raise ParameterError("the differential method needs uniformly sampled t")
        sg = int(round(sg_window_s / dt)) | 1
        if sg < 5 or sg > n:
            raise ParameterError(f"sg_window_s {sg_window_s} s gives a window of {sg} samples")
        stride = max(sg // 4, 1)
        x, y = differential_rows(ta, w, h, gb, sg, stride)
        overlap = sg / stride
    else:
        raise ParameterError(f"method must be 'auto', 'momentum' or 'differential'; got {method!r}")
    if len(x) < 12:
        raise ParameterError(f"only {len(x)} regression groups: record a longer motion")
    sol = solve(x, y, lag=int(lag), group_overlap=overlap, fit_drag=fit_drag)
    if not math.isfinite(sol.condition) or sol.condition > 1e10:
        raise ParameterError(
            "the motion leaves some mass properties unobservable (singular regression): "
            "excite all three axes and tilt the platform"
        )
    est = MassPropertiesEstimate(
        inertia=inertia_from_vector(sol.theta[:6]),
        unbalance=sol.theta[6:9].copy(),
        mass=float(mass),
        drag=float(sol.theta[9]),
        theta=sol.theta,
        covariance=sol.cov,
        dof=sol.dof,
        condition=sol.condition,
        residual_rms=sol.residual_rms,
        n_windows=sol.n_groups,
        method=method,
    )
    rel = est.principal_moments_std / np.abs(est.principal_moments)
    if sol.condition > cond_warn or np.any(rel > 0.02):
        warnings.warn(
            f"poor excitation: condition number {sol.condition:.3g}, principal moments known to "
            f"{np.array2string(100 * rel, precision=2)} % (1σ); excite all three axes, tilt "
            "the platform, or record longer",
            PoorExcitationWarning,
            stacklevel=2,
        )
    return est


def identify_from_run(run: ExcitationRun, **kwargs: Any) -> MassPropertiesEstimate:
    """:func:`identify_mass_properties` on a simulated run, as a lab would see it.

    The gyro less the rest bias, the encoder speeds, the MEKF attitude, the weighed mass
    and the plant's gravity, with the momentum method by default.

    Parameters
    ----------
    run : ExcitationRun
        From :func:`simulate_excitation`: its ``t`` (s), :attr:`~ExcitationRun.gyr` (rad/s,
        rest bias removed), encoder ``wheel_speed`` (rad/s), ``wheel_torque_command`` (N·m)
        and ``q_est`` are passed on, with the wheels, ``mass`` (kg) and ``gravity`` (m/s²)
        of ``run.params``.
    **kwargs
        Forwarded unchanged to :func:`identify_mass_properties` as its keyword arguments
        (``method``, ``window_s``, ``lag``, ``sg_window_s``, ``encoder_centred``,
        ``fit_drag``, ``cond_warn``, ``gravity_body``); not ``mass`` or ``gravity``, which
        come from the run.

    Returns
    -------
    MassPropertiesEstimate
    """
    p = run.params
    return identify_mass_properties(
        run.t,
        run.gyr,
        run.wheel_speed,
        run.wheel_torque_command,
        run.q_est,
        p.wheels,
        mass=p.mass,
        gravity=p.gravity,
        **kwargs,
    )
