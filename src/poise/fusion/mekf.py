r"""Multiplicative (error-state) Kalman filter with gyro-bias states (``mekf``) and its
offline Rauch–Tung–Striebel smoother (``mekf-smooth``).

Nominal state: the orientation :math:`\hat q` (body → ENU) and the gyroscope bias
:math:`\hat b` (rad/s, body frame). Error state (6): :math:`\delta x = [\delta\theta_E,\ \delta b]`
with the attitude error in the **Earth** frame, :math:`q = \exp(\delta\theta_E) \otimes \hat q`.
In that frame the accelerometer observes :math:`\delta\theta_{E,x}, \delta\theta_{E,y}` (tilt)
and the magnetometer's heading only :math:`\delta\theta_{E,z}`.

Each sample :math:`k`:

1. **Prediction** :math:`\hat q \leftarrow \hat q \otimes \exp((\omega - \hat b)\,\Delta t)`;
   with :math:`A = R(\hat q)\,\Delta t`,
   :math:`F = \begin{bmatrix} I & -A \\ 0 & I \end{bmatrix}`,
   :math:`P \leftarrow F P F^T + \mathrm{diag}(q_\theta I, q_b I)`,
   :math:`q_\theta = (\sigma_g^2 + \kappa^2 |\omega - \hat b|^2)\,\Delta t`,
   :math:`q_b = \sigma_b^2 \Delta t` (``gyr_noise`` σ_g, ``gyr_rate_noise`` κ for the
   rate-proportional scale-factor/misalignment error, ``bias_rw`` σ_b).
2. **Rest detection**: first-order low-passes (``rest_tau``) of gyro and accelerometer; rest
   when the deviations from them stay below ``rest_gyr_th`` / ``rest_acc_th`` and the
   low-passed rate below ``rest_gyr_th``, for ``rest_time`` s.
3. **Accelerometer (tilt)** from the specific force low-passed in an almost inertial frame
   (the idea of Laidig & Seel 2023, VQF): :math:`f_E = R(\hat q) a` is filtered by a
   second-order Butterworth low-pass with time constant ``acc_tau`` (cut-off
   :math:`\sqrt 2 / (2\pi\tau)`), whose states are rotated with every correction applied to
   :math:`\hat q` — they live in the frame the gyro alone would integrate, where gravity is
   constant and a bounded-velocity motion's acceleration averages out. The measurement is the
   rotation vector taking the filtered direction :math:`u` onto up,
   :math:`z = \mathrm{atan2}(s, u_z)/s\,(u_y, -u_x)` (:math:`s = \sqrt{u_x^2 + u_y^2}`),
   :math:`H = [I_2\ 0]`, :math:`r = \sigma_a^2/\Delta t` (``acc_noise`` σ_a: the equivalent white
   density of the filtered direction's error, :math:`\sigma\sqrt{2\tau_c}` for an error of
   standard deviation σ correlated over :math:`\tau_c`). The update is skipped (flag
   ``acc_rejected``) while the filtered norm differs from ``gravity`` by more than
   ``acc_reject``: a sustained acceleration (a vehicle's turn) the low-pass cannot remove.
4. **Magnetometer (heading only)**: with ``mag_calibration`` the raw sample first feeds the
   online hard-iron fit (:mod:`poise.fusion._mag_calib_kernels`); the offset in use (zero, a
   given one, or a fitted one) is subtracted, and a fitted one's uncertainty is added to the
   heading measurement's variance (``mag_cal_corr_time``). Then :math:`m_E = R(\hat q) m`;
   norm and dip (:math:`\mathrm{atan2}(-m_{E,z}, |m_{E,xy}|)`) are low-passed
   (``mag_cur_tau``) and compared with reference values learned while undisturbed (running
   mean, then time constant ``mag_ref_tau``). Disturbed when the norm is off by more than
   ``mag_norm_th`` (relative) or the dip by ``mag_dip_th``: the heading is held (no update,
   flag ``mag_disturbed``). The
   rejection is time-limited: a disturbed field that stays consistent for ``mag_new_time`` s
   while turning faster than ``mag_new_min_gyr``, or any disturbance lasting
   ``mag_max_reject`` s, becomes the new reference. Undisturbed: the measurement is the
   rotation about up taking the field's heading to ``declination``,
   :math:`z = \mathrm{wrap}(\mathrm{atan2}(m_{E,x}, m_{E,y}) - \delta)`, :math:`H = e_3^T`,
   :math:`r = \sigma_m^2/\Delta t\,(|m| / |m_{E,xy}|)^2`; the gain's
   tilt rows are zero (P is updated exactly for that gain), so the magnetometer cannot tilt
   the estimate.
5. **Rest**: three scalar zero-rate pseudo-measurements :math:`\omega_i - \hat b_i = \delta b_i
   + v`, :math:`r = \sigma_{rest}^2/\Delta t`, applied to the bias only.

All updates are sequential scalar updates on a selector :math:`H = e_i^T`. The Joseph form
:math:`P \leftarrow P - K p^T - p K^T + (P_{ii} + r) K K^T` (:math:`p = P e_i`), for the
optimal gain :math:`K = p/(P_{ii} + r)` on the rows it updates and zero on the others, reduces
exactly to :math:`P_{jm} \leftarrow P_{jm} - p_j K_m` and its mirror, which is computed
(symmetric by construction; :func:`poise.fusion._mekf_math._scalar_update`). The accumulated
error is injected once per sample (:math:`\hat q \leftarrow \exp(\delta\theta) \otimes
\hat q`, :math:`\hat b \leftarrow \hat b + \delta b`, clipped to ``bias_clip``).

Initialisation: the first valid accelerometer sample sets the tilt (zero Z-Y-X yaw); the first
valid, undisturbed magnetometer sample then sets the heading in full (together the TRIAD
attitude of :func:`poise.measure.attitude_from_accel_mag`). With ``acc_init_average`` the
first ``acc_tau`` s then average the Earth-frame specific force instead of updating the tilt,
and a start in motion is corrected at their end (:class:`MekfParams`). 6-D mode
(``mag=None``) skips step 4.

Bad input: a gyro sample with a NaN/Inf component (``invalid_gyr``) is propagated with the
last valid sample minus the current bias while that sample is at most ``gyr_hold_max`` s old
(a constant-rate extrapolation over a short dropout), after that not propagated (attitude
held, P still grows by Q); an accelerometer sample that is non-finite, below ``acc_min_norm``
(zero, free fall) or with a component at or above ``acc_range`` (saturation) gets no
correction and does not enter the low-pass (``invalid_acc``); a NaN/zero magnetometer row is a
6-D step (``invalid_mag``). A finite component beyond the physical bounds of
:mod:`poise.fusion.base` (``MAX_GYR_RATE``, ``MAX_SPECIFIC_FORCE``, ``MAX_MAG_FIELD``) makes its
sample invalid exactly as a NaN one. Should the state nevertheless become non-finite (or ``q``
non-unit, e.g. a corrupted saved state), the sample reports the previous orientation with the
flag ``reset`` and the filter starts over (initial P, zero bias, detectors cleared, a finite
magnetometer offset kept), initialising again from the next valid accelerometer sample; the
smoother does not smooth across such a restart.

Time steps: with per-sample periods (``run(..., dt=...)``) every quantity above that depends
on :math:`\Delta t` follows the sample's period (coefficients recomputed only when it
changes, so a fixed period costs nothing) — except the Earth-frame accelerometer low-pass,
which keeps the coefficients of the nominal period (the constructor's ``dt``): the states of
its direct form belong to one set of coefficients, and changing them per sample would inject
transients; its time constant then holds on average, locally within the jitter. A period
longer than ``max_gap`` is a gap (flag ``gap``): the rotation, :math:`F`, the detector
coefficients, the timers and the measurement variances use
:math:`h = \min(\Delta t, \text{max\_gap})`, while the process noise uses the full period
and adds :math:`|\omega - \hat b|^2 (\Delta t - h)^2 / 3` per attitude axis — the rotation
the rate would have produced over the time not integrated, taken as an isotropic error — so
the covariance grows with the gap and the next corrections pull harder. The Earth-frame
accelerometer low-pass restarts (in steady state) on the gap sample: its states live in the
frame the gyro integrates, which was not followed over the gap. The process noise accumulates
over at most 1e9 s (:data:`~poise.fusion._mekf_guard.MAX_NOISE_PERIOD`), and the variances
are capped — attitude at π² rad² per axis (or the larger initial variance), bias at
``max(bias_init, bias_clip)²`` — by scaling their rows and columns of P (which keeps it
positive definite): however long the gap (periods of 1e155 s and more included), P stays
finite and well scaled, and the filter recovers as after any long gap.

The RTS smoother (:class:`MekfSmoother`) runs this filter forward, storing the prior
orientation and the prior/posterior covariances, and combines backwards in the error state
(:mod:`poise.fusion._mekf_rts`).

Uncertainty: P is the filter's state, not the covariance of its error — the low-passed
accelerometer of step 3 is correlated over ``acc_tau`` and lags, and P counts each sample as
an independent measurement. With ``covariance=True`` the covariance of the actual error is
propagated beside it with the filter's gains (:mod:`poise.fusion._mekf_consistent`, where it
is derived) and reported as ``extra["att_cov"]``
(:func:`~poise.fusion.uncertainty.attitude_covariance`).

The thesis has no 3-D Kalman filter; its 1-D filter on ``[θ, bias]`` (5.6–5.9) is the special
case of this one with a single axis, ``F = [[1, -Δt], [0, 1]]`` and ``Q = Δt σ² I``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.fusion import _mag_calib_kernels as MC
from poise.fusion import _mekf_consistent as HC
from poise.fusion import _mekf_kernels as K
from poise.fusion._mekf_offline import transfer_heading_impl, zero_phase_tilt_impl
from poise.fusion._mekf_params import MekfParams
from poise.fusion._mekf_rts import rts_smooth
from poise.fusion.base import DEFAULT_GYR_HOLD_MAX, FLAG_NAMES, AttitudeFilter, FilterResult
from poise.fusion.registry import register
from poise.fusion.uncertainty import attitude_covariance
from poise.rotation.frames import Frame
from poise.rotation.quaternion import quat_rotate_inverse

__all__ = [
    "MekfParams",
    "MekfState",
    "Mekf",
    "MekfSmoother",
    "attitude_covariance",
    "flags_from_bits",
    "smoothed_covariance",
]

Array = NDArray[np.float64]


@dataclass
class MekfState:
    """Mutable state of :class:`Mekf`.

    Attributes
    ----------
    q : ndarray, shape (4,)
        Orientation, body → ENU.
    bias : ndarray, shape (3,)
        Gyro bias estimate in rad/s, body frame.
    P : ndarray, shape (6, 6)
        Error covariance of ``[δθ_E (rad), δb (rad/s)]``.
    aux : ndarray, shape (45,)
        Low-pass, detector and initialisation state, the last valid gyro sample with its
        age, the repeated-sample and dynamics detectors and the heading-innovation χ² state
        (layout in :mod:`poise.fusion._mekf_layout`).
    mag_cal : ndarray, shape (1843,)
        Online hard-iron calibration: the offset in use (first three entries, in the
        magnetometer's units, body frame), its covariance, the previous regime's offset and
        the sphere-fit windows (layout in
        :mod:`poise.fusion._mag_calib_kernels`).
    hcov : ndarray, shape (290,)
        The honest covariance's work array (:mod:`poise.fusion._mekf_consistent`): the joint
        error covariance, valid while runs ask for it (else restarted from ``P``).
    """

    q: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    bias: Array = field(default_factory=lambda: np.zeros(3))
    P: Array = field(default_factory=lambda: np.zeros((6, 6)))
    aux: Array = field(default_factory=lambda: _initial_aux())
    mag_cal: Array = field(default_factory=lambda: _initial_mag_cal())
    hcov: Array = field(default_factory=lambda: np.zeros(HC.N_HC))

    @property
    def initialised(self) -> bool:
        """True once an accelerometer sample has set the tilt."""
        return bool(self.aux[K.A_INIT])

    @property
    def mag_offset(self) -> Array:
        """Hard-iron offset in use, magnetometer units, body frame, shape (3,)."""
        return self.mag_cal[MC.C_OFF : MC.C_OFF + 3].copy()


def _initial_mag_cal() -> Array:
    mc = np.zeros(MC.N_MCAL)
    mc[MC.C_SRC_T] = math.inf  # the starting offset (zero, or a given one) is trusted
    return mc


def _initial_aux() -> Array:
    aux = np.zeros(K.N_AUX)
    aux[K.A_GYR_AGE] = math.inf  # no valid gyro sample yet
    aux[K.A_MRET_T] = math.inf  # no magnetometer rejection yet
    return aux


_BITS = {
    "invalid_gyr": K.F_INVALID_GYR,
    "invalid_acc": K.F_INVALID_ACC,
    "invalid_mag": K.F_INVALID_MAG,
    "acc_rejected": K.F_ACC_REJECTED,
    "mag_disturbed": K.F_MAG_DISTURBED,
    "rest": K.F_REST,
    "gap": K.F_GAP,
    "reset": K.F_RESET,
}
assert tuple(_BITS) == FLAG_NAMES  # noqa: S101 - layout guard


def flags_from_bits(bits: NDArray[np.uint8]) -> dict[str, NDArray[np.bool_]]:
    """Per-sample flag dictionary (keys :data:`~poise.fusion.base.FLAG_NAMES`) from bits.

    Parameters
    ----------
    bits : ndarray of uint8, shape (N,)
        Flag words written by the MEKF kernels.

    Returns
    -------
    dict of str to ndarray of bool, shape (N,)
    """
    return {name: (bits & bit) != 0 for name, bit in _BITS.items()}


@register("mekf")
class Mekf(AttitudeFilter[MekfParams, MekfState]):
    """Multiplicative Kalman filter with gyro bias, heading-only magnetometer, rest detection.

    See the module docstring for the algorithm.

    Parameters
    ----------
    params : MekfParams, optional
        Tuning (defaults: ``MekfParams()``).
    dt : float
        Nominal sample period in s (per-sample periods: ``run(..., dt=...)``).
    frame : Frame, default Frame.ENU
        Earth frame of the reported orientation (the filter runs in ENU).
    max_gap, gyr_hold_max : float, optional
        Gap and gyro-dropout limits in s (:class:`~poise.fusion.base.AttitudeFilter`).
    covariance : bool, default False
        Also compute the honest attitude covariance (the covariance of this filter's actual
        error, :mod:`poise.fusion._mekf_consistent`): :meth:`run` then returns it as
        ``extra["att_cov"]`` (N, 6: xx, yy, zz, xy, xz, yz in rad², ENU), which
        :func:`~poise.fusion.uncertainty.attitude_covariance` reports. It is computed in a
        pass of its own over the batch, from a copy of the state (about 4× the filter's own
        run time: 0.49 s against 0.11 s for 430 000 9-D samples here), so the estimates are
        those of the filter without it bit for bit. The attribute may be changed between
        runs (a run without it leaves the honest covariance to restart from ``P`` at the
        next run with it). :class:`MekfSmoother` reports an approximation of its own
        (:func:`smoothed_covariance`).

    Notes
    -----
    ``extra["p_diag"]`` (N, 6) and ``extra["p_att_offdiag"]`` (N, 3) are the diagonal and
    the attitude off-diagonals of the filter's own P, its state, which counts the correlated
    low-passed accelerometer as independent measurements: at the default ``acc_tau`` = 3 s it
    is smaller than the error's covariance by an order of magnitude (mean NEES ≈ 10–60 on the
    matched synthetic runs of tests/fusion/test_mekf_covariance.py), so use ``att_cov``.
    """

    params_type = MekfParams

    def __init__(
        self,
        params: MekfParams | None = None,
        dt: float = 0.01,
        *,
        frame: Frame = Frame.ENU,
        max_gap: float | None = None,
        gyr_hold_max: float = DEFAULT_GYR_HOLD_MAX,
        covariance: bool = False,
    ) -> None:
        super().__init__(params, dt, frame=frame, max_gap=max_gap, gyr_hold_max=gyr_hold_max)
        #: Compute the honest attitude covariance in :meth:`run` (``extra["att_cov"]``).
        self.covariance = bool(covariance)
        self._prm = self._packed()
        # the forward pass compiled with the protections left out when all are off (the
        # defaults: they then cost nothing), else with them (_mekf_kernels.mekf_batch_impl)
        self._prot = self._prm if K.protections_on(self._prm) else None

    def _packed(self) -> Array:
        """``self.params.packed()``, computed once per params object (the constructor needs
        it twice: 47 µs each, 0.9 ns per sample of a 55 000-sample BROAD trial)."""
        cached = self.__dict__.get("_packed_of")
        if cached is None or cached[0] is not self.params:
            cached = (self.params, self.params.packed())
            self._packed_of = cached
        return cached[1]

    def _initial_state(self) -> MekfState:
        s = MekfState()
        K.initial_covariance_impl(self._packed(), True, s.P)
        return s

    @property
    def quat_enu(self) -> Array:
        return self._state.q.copy()

    @property
    def bias(self) -> Array:
        """Current gyro bias estimate in rad/s, body frame, shape (3,)."""
        return self._state.bias.copy()

    @property
    def mag_offset(self) -> Array:
        """Hard-iron offset in use (magnetometer units, body frame), shape (3,)."""
        return self._state.mag_offset

    def set_mag_offset(self, offset: ArrayLike) -> None:
        """Start the online calibration from a known hard-iron offset.

        Use it for a magnetometer whose raw samples are given uncalibrated but whose offset is
        known (e.g. ``poise calibrate mag``'s); samples already corrected need nothing (the
        online estimate starts at zero). The sphere-fit windows are cleared.

        Parameters
        ----------
        offset : array_like, shape (3,)
            Offset in the magnetometer's units, body frame; subtracted from every sample.
        """
        b = np.asarray(offset, dtype=np.float64)
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            raise ValueError(f"mag offset must be 3 finite numbers; got {offset!r}")
        self._state.mag_cal[:] = _initial_mag_cal()
        self._state.mag_cal[MC.C_OFF : MC.C_OFF + 3] = b
        self._state.mag_cal[MC.C_REF_OK] = 1.0  # trusted: the field seen through it is the field

    def _kernel(
        self, gyr: Array, acc: Array, mag: Array | None, dt: Array, *, pdiag: bool, store: bool
    ) -> tuple[
        Array, Array, NDArray[np.uint8], Array, Array, Array, tuple[Array, Array, Array, Array],
        Array,
    ]:  # fmt: skip
        n = len(gyr)
        use_mag = mag is not None
        m = mag if use_mag else np.zeros((0, 3))
        # the outputs as views of one block (_blocks); the smoother's transitions in another,
        # which is freed after the backward pass
        out_q, out_b, pd, moff, poff = _blocks(
            (n, 4), (n, 3), (n if pdiag else 0, 6),
            (n if use_mag and (pdiag or store) else 0, 3), (n if pdiag else 0, 3),
        )  # fmt: skip
        bits = np.empty(n, dtype=np.uint8)
        ns = n if store else 0
        # the propagation step, the prior orientation and the prior and posterior covariances
        # as their upper triangles (21 of 36 numbers)
        st_h, st_q, st_pp, st_po = _blocks((ns, 1), (ns, 4), (ns, 21), (ns, 21))
        st = (st_h.reshape(ns), st_q, st_pp, st_po)
        s = self._state
        out_hc = np.empty((n if self.covariance else 0, 6))
        if self.covariance:
            # a pass of its own, from a copy of the state: the estimates are then those of the
            # filter without it bit for bit (in one pass, fast-math rounds them differently)
            if s.hcov[HC.VALID] == 0.0:  # fresh, or not followed: restart from P
                HC.hc_start(s.hcov, s.P.reshape(36))
            c = (s.q.copy(), s.bias.copy(), s.P.copy(), s.aux.copy(), s.mag_cal.copy())
            e0, e3 = np.empty((0, 6)), np.empty((0, 3))
            K.forward_impl(
                gyr, acc, m, use_mag, dt, self.dt, self.max_gap, self.gyr_hold_max,
                self._prm, *c, np.empty((n, 4)), np.empty((n, 3)), np.empty(n, dtype=np.uint8),
                e0, e3, e3, np.empty(0), np.empty((0, 4)), np.empty((0, 21)),
                np.empty((0, 21)), self._prot, c[2].reshape(36), np.empty(MC.NW), s.hcov,
                out_hc,
            )  # fmt: skip
        else:
            s.hcov[HC.VALID] = 0.0
        K.forward_impl(
            gyr, acc, m, use_mag, dt, self.dt, self.max_gap, self.gyr_hold_max,
            self._prm, s.q, s.bias, s.P, s.aux, s.mag_cal,
            out_q, out_b, bits, pd, moff, poff, *st, self._prot, s.P.reshape(36),
            np.empty(MC.NW), None, out_hc,
        )  # fmt: skip
        return out_q, out_b, bits, pd, moff, poff, st, out_hc

    def _update_one(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> None:
        self._kernel(
            gyr[None, :], acc[None, :], None if mag is None else mag[None, :],
            np.array([dt]), pdiag=False, store=False,
        )  # fmt: skip

    def _run_batch(self, gyr: Array, acc: Array, mag: Array | None, dt: Array) -> FilterResult:
        q, b, bits, pd, moff, poff, _, hc = self._kernel(gyr, acc, mag, dt, pdiag=True, store=False)
        extra = {"p_diag": pd, "p_att_offdiag": poff}
        if self.covariance:
            extra["att_cov"] = hc
        if mag is not None:
            extra["mag_offset"] = moff
        return FilterResult(q, b, flags_from_bits(bits), extra=extra)


def _blocks(*shapes: tuple[int, int]) -> list[Array]:
    """C-contiguous float64 arrays of the given ``(rows, columns)`` shapes, views of one block
    (each starting at a multiple of 8 bytes: aligned).

    One allocation per run instead of one per output: with glibc's malloc, separate arrays of
    a few MB each are returned to the system when freed (their sum exceeds the trim threshold,
    twice the largest block freed), so every run paid a page fault per 4 KiB it wrote — in a
    process without numba (the native path of :mod:`poise._jit`) 15 800 minor faults per
    pass over the 8 BROAD trials, 510 → 265 ns/sample here — while one block stays in the heap
    and is reused. A caller who keeps only one of the arrays keeps the whole block alive.

    Parameters
    ----------
    *shapes : tuple of (int, int)
        The arrays' shapes.

    Returns
    -------
    list of ndarray
        One per shape, in order.
    """
    block = np.empty(sum(r * c for r, c in shapes))
    out: list[Array] = []
    o = 0
    for r, c in shapes:
        out.append(block[o : o + r * c].reshape(r, c))
        o += r * c
    return out


def smoothed_covariance(cov_f: Array, p_post: Array, pd_s: Array) -> Array:
    r"""The smoother's attitude covariance, approximated from the filter's honest one: the
    filter's honest covariance :math:`\Sigma_f` scaled per axis by the variance reduction
    that smoothing gives under the filter's own model,
    :math:`\Sigma_s = D \Sigma_f D`, :math:`D = \mathrm{diag}(\sqrt{P_{s,ii} / P_{f,ii}})`
    (a congruence: symmetric positive definite as :math:`\Sigma_f`).

    Not exact: the smoother's own gains combine the filter's coloured errors, whose
    reduction differs from that of white ones, and with ``smooth_tilt`` (the default 2) the
    output's tilt is not the RTS pass's but the zero-phase one, markedly better than this says.
    Measured on the matched runs of tests/fusion/test_mekf_covariance.py (30 seeds, after
    20 s), mean NEES (x, y, z): ``smooth_tilt=0`` 0.91, 0.91, 0.90 at ``acc_tau`` = 3 s and
    0.83, 0.90, 0.80 at 0.3 s; ``smooth_tilt=2`` 0.10, 0.10, 0.90 at 3 s (the tilt's σ about
    3× too large: conservative) and 0.81, 0.86, 0.80 at 0.3 s. The second pass's own P would
    be overconfident instead (tilt NEES 1.6, 1.8 at 3 s; 20 seeds).

    Parameters
    ----------
    cov_f : ndarray, shape (N, 6)
        The filter's honest attitude covariance (xx, yy, zz, xy, xz, yz), rad².
    p_post : ndarray, shape (N, 21)
        The filter's own posterior P per sample (upper triangles, row by row).
    pd_s : ndarray, shape (N, 6)
        The smoother's own covariance diagonal.

    Returns
    -------
    ndarray, shape (N, 6)
        As ``cov_f``, for the smoothed estimate.
    """
    pf = p_post[:, [0, 6, 11]]  # the upper triangle's (0, 0), (1, 1), (2, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.sqrt(np.where(pf > 0.0, pd_s[:, :3] / pf, 1.0))
    out = np.empty_like(cov_f)
    out[:, :3] = cov_f[:, :3] * d * d
    out[:, 3] = cov_f[:, 3] * d[:, 0] * d[:, 1]
    out[:, 4] = cov_f[:, 4] * d[:, 0] * d[:, 2]
    out[:, 5] = cov_f[:, 5] * d[:, 1] * d[:, 2]
    return out


@register("mekf-smooth")
class MekfSmoother(Mekf):
    """Offline forward–backward (Rauch–Tung–Striebel) smoother of :class:`Mekf`.

    :meth:`run` runs the forward filter over the batch, storing the prior orientation and the
    prior and posterior error covariances of every sample, then the RTS backward pass
    (:func:`poise.fusion._mekf_rts.rts_backward_impl`) combines them: each output sample uses
    the whole batch. The filter state afterwards is the forward filter's (the last sample's
    RTS and forward estimates agree), so a later batch continues from it; smoothing does
    not reach back across batches. :meth:`update` (one sample, no future) returns the forward
    estimate. With ``smooth_tilt`` (default 2, :class:`MekfParams`) the output's tilt then
    comes from the zero-phase low-pass of the specific force in the gyro-integrated frame
    (:mod:`poise.fusion._mekf_offline`), its heading from the RTS pass, whose orientation is
    ``extra["quat_rts"]``; ``p_diag``, ``p_att_offdiag`` and ``att_cov`` remain the RTS
    pass's. The last sample then differs from the forward estimate (``extra["quat_forward"]``,
    the state's) by what the backward low-pass adds, a few hundredths of a degree. Memory:
    about 400 bytes per sample (the covariances kept as upper triangles; twice that for a
    moment with ``smooth_tilt=2``).
    :attr:`offline` is True. With ``covariance=True``, ``extra["att_cov"]`` is the
    approximation :func:`smoothed_covariance` of the smoothed estimate's error covariance.
    """

    offline = True

    def _run_batch(self, gyr: Array, acc: Array, mag: Array | None, dt: Array) -> FilterResult:
        mode = int(self.params.smooth_tilt)
        s0 = dataclasses.replace(self._state) if mode == 2 else None
        if s0 is not None:  # the state the second pass starts from (copies)
            for f in dataclasses.fields(s0):
                setattr(s0, f.name, getattr(s0, f.name).copy())
        q, b, bits, _, moff, _, (h, q_prior, p_prior, p_post), hc = self._kernel(
            gyr, acc, mag, dt, pdiag=False, store=True
        )
        n = len(q)
        q_s, b_s, pd_s, po_s = rts_smooth(
            h, q, b, q_prior, p_prior, p_post, out=_blocks((n, 4), (n, 3), (n, 6), (n, 3))
        )
        pd_1 = pd_s  # (the first pass's, for the covariance approximation)
        extra = {"p_diag": pd_s, "p_att_offdiag": po_s, "quat_forward": q}
        if mode and n:
            extra["quat_rts"] = q_s
            acc_ok = (bits & K.F_INVALID_ACC) == 0
            # stretches end at restarts, gaps and the ends of gyro dropouts (the frame the
            # low-pass lives in is not followed there)
            bad_g = (bits & K.F_INVALID_GYR) != 0
            brk = (h < 0.0) | ((bits & K.F_GAP) != 0)
            brk[1:] |= bad_g[1:] != bad_g[:-1]
            pr = self.params
            q_out, q3, f_i = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 3))
            zero_phase_tilt_impl(
                q, q_prior, b, b_s, h, acc, acc_ok, brk, q_s, pr.acc_tau, self.dt, pr.gravity,
                pr.acc_reject, q3, f_i, q_out,
            )  # fmt: skip
            q_s = q_out
            if s0 is not None:
                q2 = self._second_pass(s0, gyr, b_s, acc_ok, q3, f_i, dt)
                transfer_heading_impl(q2, extra["quat_rts"], q_s)
        if self.covariance:
            extra["att_cov"] = smoothed_covariance(hc, p_post, pd_1)
        if mag is not None:
            extra["mag_offset"] = moff
        return FilterResult(q_s, b_s, flags_from_bits(bits), extra=extra)

    def _second_pass(
        self, s0: MekfState, gyr: Array, b_s: Array, acc_ok: NDArray[np.bool_], q3: Array,
        f_i: Array, dt: Array,
    ) -> Array:  # fmt: skip
        """``smooth_tilt=2``: the 6-D forward filter and RTS pass again, from the batch's
        starting state ``s0``, on the zero-phase low-passed specific force brought back to the
        body frame (no low-pass of its own: ``acc_tau`` two periods) and the gyro less the first
        pass's smoothed bias, taken as known (``bias_init`` 1e-5 rad/s, ``bias_rw`` 1e-8; no rest
        detection: the filtered force no longer shows motion). Returns its smoothed orientation
        (N, 4), whose tilt is used; the filter's state is not changed."""
        a_zp = quat_rotate_inverse(q3, f_i)
        a_zp[~acc_ok] = np.nan
        p2 = dataclasses.replace(
            self.params, acc_tau=2.0 * self.dt, rest_time=math.inf, bias_init=1e-5, bias_rw=1e-8
        )
        s0.bias[:] = 0.0  # the bias is the first pass's: its covariance that of p2
        s0.P[3:, :] = s0.P[:, 3:] = 0.0
        s0.P[3:, 3:] = np.eye(3) * p2.bias_init**2
        keep = (self._state, self._prm, self._prot, self.covariance)
        self._state, self._prm, self.covariance = s0, p2.packed(), False
        self._prot = self._prm if K.protections_on(self._prm) else None
        try:
            q, b, _, _, _, _, (h, q_prior, p_prior, p_post), _ = self._kernel(
                gyr - b_s, a_zp, None, dt, pdiag=False, store=True
            )
        finally:
            self._state, self._prm, self._prot, self.covariance = keep
        return rts_smooth(h, q, b, q_prior, p_prior, p_post)[0]
