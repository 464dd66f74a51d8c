"""Tuning of the multiplicative Kalman filter (:mod:`poise.fusion.mekf`, which re-exports
:class:`MekfParams`): every parameter with its unit, default and where the default comes from.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np
from numpy.typing import NDArray

from poise.conventions import GRAVITY
from poise.fusion import _mag_calib_kernels as MC
from poise.fusion import _mekf_layout as K

__all__ = ["MekfParams"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MekfParams:
    r"""Tuning of :class:`Mekf` and :class:`MekfSmoother` (SI units).

    The defaults come from sensor physics and the published VQF defaults, not from a search
    on benchmark data; the noise densities of the measurements include their unmodelled,
    time-correlated errors as :math:`\sigma\sqrt{2\tau_c}` (module docstring).

    Attributes
    ----------
    gyr_noise : float
        Gyro white noise density σ_g in rad/s/√Hz (default 0.001 ≈ 0.06 °/s/√Hz, a few times a
        MEMS datasheet value to cover quantisation and vibration).
    gyr_rate_noise : float
        Rate-proportional gyro error density κ in 1/√Hz (scale factor, misalignment,
        g-sensitivity; default 0.01: a 0.3 % error over a 10 s correction horizon).
    bias_rw : float
        Bias random walk σ_b in rad/s²/√Hz (default 1e-4: 0.06 °/s in 100 s).
    bias_init : float
        Initial bias standard deviation in rad/s (default 0.01 ≈ 0.6 °/s).
    bias_clip : float
        Bias estimate limit per axis in rad/s (default 0.087 ≈ 5 °/s).
    tilt_init, heading_init : float
        Initial tilt and heading standard deviations in rad (defaults 0.1 and 0.2).
    acc_tau : float
        Time constant in s of the inertial-frame accelerometer low-pass (default 3, as VQF).
    acc_noise : float
        Equivalent white noise density of the low-passed gravity direction in rad/√Hz
        (default 0.015 ≈ 0.5° correlated over 3 s).
    acc_reject : float
        ``|‖f_lp‖ − g|`` in m/s² above which the tilt update is skipped: a sustained acceleration
        the low-pass did not average out (default 0.5; a vertical one, or ≈ 3 m/s² horizontally).
    acc_min_norm : float
        ‖a‖ in m/s² below which a sample is invalid (zero or free fall; default 1.0).
    acc_range : float
        Saturation: a component with magnitude ≥ this (m/s²) makes the sample invalid
        (default inf: no check; set it to the sensor's full scale).
    gravity : float
        Local gravity in m/s² (default :data:`poise.conventions.GRAVITY`).
    mag_noise : float
        Equivalent white noise density of the field's heading in rad/√Hz, including field
        inhomogeneity and calibration residue (default 0.181 ≈ 4° correlated over 3 s; it
        sets how slowly the heading follows the magnetometer). Chosen with
        ``mag_calibration`` (2026-12-18; 0.128 before): LOTO on BROAD (9-D, grid
        ``mag_calibration`` ∈ {off, on} × ``mag_noise`` ∈ {0.128, 0.181}) picks on and
        0.181 in every fold, held-out total RMSE 2.051° for ``mekf`` (VQF 3.433°; the old
        defaults 2.339°, worst trial 1.05× VQF) and 2.147° for ``mekf-smooth`` (VQF offline
        2.859°; old 2.324°); the synthetic suite (16 seeds, geometric mean of the total-RMSE
        ratio to VQF, old → on → on and 0.181) 0.745 → 0.712 → 0.708 (``mekf``) and
        0.559 → 0.531 → 0.515 (``mekf-smooth``). With 0.256 LOTO does better still (2.073°
        in sample without the calibration) but the synthetic ``mekf`` worse (0.751).
    declination : float
        Heading of the field's horizontal part, rad east of the frame's north (default 0:
        the output refers to magnetic north).
    mag_norm_th : float
        Relative field-norm deviation that marks a disturbance (default 0.1).
    mag_dip_th : float
        Dip-angle deviation in rad that marks a disturbance (default 0.175 ≈ 10°).
    mag_cur_tau, mag_ref_tau : float
        Time constants in s of the current and the reference field statistics (defaults
        0.05 and 20).
    mag_new_time : float
        Time in s a disturbed but consistent field must persist (while turning) to become the
        new reference (default 20).
    mag_new_min_gyr : float
        Rate in rad/s above which that time counts (default 0.35 ≈ 20 °/s).
    mag_max_reject : float
        Longest magnetic disturbance rejection in s; then the field becomes the new
        reference (default 60).
    rest_gyr_th, rest_acc_th : float
        Rest thresholds on the gyro (rad/s) and accelerometer (m/s²) deviations (defaults
        0.035 ≈ 2 °/s and 0.5).
    rest_time : float
        Time in s the rest conditions must hold (default 1.5).
    rest_tau : float
        Time constant in s of the rest low-pass filters (default 0.5).
    rest_noise : float
        Noise density in rad/s/√Hz of the zero-rate pseudo-measurement (default 0.002).
    acc_init_average : bool
        Average the accelerometer over the first ``acc_tau`` s after initialisation (default
        True). In that phase the tilt is, every sample, the tilt of the mean Earth-frame
        specific force since the start (no Kalman update: the samples of a swing are not
        independent measurements); at its end, if the phase moved the tilt by more than 3σ of
        its covariance (and at least 2°), the first sample was taken in motion, and the
        attitude covariance, the low-pass, the heading and the field statistics start over
        from the mean. A filter started on a swinging pendulum (synthetic, 12 trials) then
        has 9.9° mean total RMSE instead of 26.6° (VQF 9.0°), and its bias estimate stays
        within 1.1 °/s of the truth instead of drifting with the error; BROAD's shared trials
        (all start still) change by less than 0.03°.
    mag_calibration : bool
        Estimate a hard-iron offset online (a field offset fixed to the board) and remove it
        before the heading update (:mod:`poise.fusion._mag_calib_kernels`): its uncertainty
        added to the heading measurement's (``mag_cal_corr_time``), the offset before a magnet
        came brought back when it goes, and a field the offset in use does not explain not
        used (``mag_cal_reject_th``, ``mag_cal_reject_hold``). Default True (since
        2026-12-18; the figures that follow were measured against it off, with
        ``mag_noise`` 0.128; the choice together with ``mag_noise``: see there). Synthetic suite
        (20 seeds, total RMSE, off → on, ``poise bench synthetic``): ``attached_magnet``
        ``mekf`` 1.476° → 0.973° (0.66×), ``mekf-smooth`` 1.149° → 0.724° (0.63×);
        ``room_magnet`` 1.242° → 1.202° and 0.768° → 0.750°; ``office_field`` 1.097° →
        1.099° and 0.748° → 0.752°; the other six categories bit for bit unchanged. BROAD
        LOTO (9-D, calibration on, ``mag_cal_reject_th`` ∈ {0.05, inf}: 0.05 picked in every
        fold): ``mekf`` held-out 2.169° against the defaults' 2.339° (trial 32, a magnet on
        the board, 1.74° → 0.84°; 01 1.38° → 1.09°; 28 2.32° → 2.38°), ``mekf-smooth``
        2.331° against 2.398° (32 1.40° → 1.59°). It wins on both sides, and costs 13–18 %
        of the 9-D samples/s (the kernel's protections specialisation and the fits): False
        gives the faster filter. An offset set with :meth:`Mekf.set_mag_offset` is removed
        either way (trusted: no added variance).
    mag_cal_window, mag_cal_fast_window : float
        Lengths in s of the slow and the fast sphere-fit windows (defaults 30 and 4, at most
        60: the slow one for a low-noise offset, the fast one to follow a magnet that appears
        or goes within a few seconds of turning).
    mag_cal_fit_th : float
        Largest relative rms residual of the sphere fit, ``rms(|m − b| − r) / r``, for a fit
        to be used (default 0.05: a consumer magnetometer's noise of about 1 % of the Earth
        field plus a few % of indoor inhomogeneity; an Earth-fixed magnet does not fit).
    mag_cal_min_spread : float
        Smallest rms spread of the window's samples along their least-spread direction,
        relative to r, for a fit to be used (default 0.1: turns of tens of degrees about at
        least two axes — hand motion of ±50° roll and ±40° pitch gives 0.1–0.25, a full
        tumble 0.58).
    mag_cal_min_gain : float
        How much better, as a relative rms of the field norm, a fit must explain the samples
        than the offset in use to replace it (default 0.05: an offset of ≈ 10 % of the field,
        a magnet at ≈ 2 cm, turned through ±40°). Smaller offsets are left to the
        disturbance rejection: indoor inhomogeneity fits offsets of a few % on a calibrated
        sensor (0.03 adopts a 2 µT offset on BROAD's tapping trial and costs 0.3° there; no
        shared trial without a magnet adopts one at 0.05).
    bias_step_k : float
        Bound on how fast the bias estimate may move, in standard deviations (default inf:
        off; 5 is the value to use, see below). Per sample and axis the bias correction is
        clipped to
        :math:`k \max(\sigma_b\sqrt{\Delta t},\ \sqrt{P^-_{b,ii} - P^+_{b,ii}})`: the
        standard deviation of the Kalman correction under the filter's own model (its variance
        is the covariance reduction :math:`K S K^T`), which in steady state is the bias random
        walk's step :math:`\sigma_b\sqrt{\Delta t}`. A correction beyond it is an innovation
        larger than k σ: motion the model does not have (centripetal acceleration, stale
        samples), not the bias. k = 5 from the Gaussian tail: a model-consistent correction
        exceeds it with probability 5.7e-7 per sample and axis, about once an hour on three
        axes at 285 Hz. Off by default because it has not won anything: at k = 5 it never
        binds on the shared BROAD trials (LOTO held-out identical, 2.339° 9-D) nor on the
        synthetic suite (5 seeds, every category identical).
    acc_dyn_th : float
        Motion-acceleration level in m/s² above which the accelerometer update leaves the bias
        alone (default inf: off). The level is the rms of :math:`\|R(\hat q)\,a - g e_z\|`
        (the non-gravitational specific force: centripetal and tangential acceleration on a
        swing, hand motion) low-passed over ``acc_tau``; above the threshold the tilt update is
        a Schmidt update — the attitude and its cross-covariance are corrected, the bias and
        its covariance not. On a pendulum started mid-swing without the initial averaging the
        gate at 2 m/s² keeps the bias within 0.7–0.9 °/s of the truth where it drifts
        1.4–1.9 °/s off (4 of 6 seeds; one gets worse, 2.55 → 2.78). Off by default: LOTO on
        BROAD over {inf, 1, 2} gives 2.336° held-out against 2.339° (9-D ``mekf``) but 2.401°
        against 2.398° for ``mekf-smooth``, and the synthetic suite's geometric mean of the
        ratio to VQF goes 0.761 → 0.762 (tapping 1.011 → 1.015°).
    stale_max : float
        Repeated samples (a logger that holds a sample for several periods): an accelerometer
        sample bit-identical to the previous one is not a new measurement and gets no tilt
        update, for at most ``stale_max`` s (then a constant reading counts as a measurement
        again); a repeated gyro sample is integrated (the held rate is the best estimate) with
        the attitude process noise raised by :math:`|\Delta\omega|^2\,\Delta t^2 / 3` per
        axis, Δω the change between the last two distinct gyro samples. Default 0: off; 0.1 s
        (2.5× the 40 ms hold of the loggers seen) is the value to use. It lowers the synthetic
        ``pendulum_stale`` category from 1.465° to 1.431° (5 seeds; every other category
        identical), but it never fires on the shared BROAD trials (no repeated samples: LOTO
        identical), so it has not won held-out and stays off by the project's rule.
    mag_chi2 : float
        χ² test of the heading innovation (default inf: off). The innovation
        :math:`\nu = z_h - \delta\theta_z`, low-passed over ``mag_innov_tau`` (k = h/τ), is
        compared with its predicted variance :math:`S = P_{\theta_z} + r\,k/(2 - k)`
        (the low-passed white measurement noise plus the heading uncertainty); the heading
        update is skipped (flag ``mag_disturbed``) while :math:`\bar\nu^2 / S` exceeds this
        threshold, for at most ``mag_max_reject`` s. 10.83 is the 0.999 quantile of χ² with
        one degree of freedom. Off by default: with the model's heading noise (``mag_noise``,
        a density that includes the field's correlated inhomogeneity) the predicted σ of the
        low-passed innovation is 10–13°, so at 10.83 the test fires only on heading errors
        above ≈ 35–45° that the norm and dip tests have not caught; on the synthetic suite
        (5 seeds) nothing changes, and LOTO on BROAD gives 2.340° held-out against 2.339°.
    mag_innov_tau : float
        Time constant in s of that low-pass (default 1).
    mag_return_time : float
        Gradual return to the magnetometer after a rejection (norm, dip or χ²): for this long
        (s) the heading measurement variance is scaled by ``mag_return_time / t``, t the time
        since the rejection ended (default 0: off). LOTO on BROAD over {0, 1, 3} s: 2.341°
        held-out against 2.339° (9-D ``mekf``), 2.396° against 2.398° (``mekf-smooth``); the
        synthetic suite: 3 s lowers the geometric mean of the ratio to VQF from 0.761 to 0.759
        (room_magnet 1.513 → 1.498°, attached_magnet 2.068 → 2.038°), 1 s raises it to 0.762.
        Not a win on both, so off.
    mag_cal_corr_time : float
        Time in s over which the heading error that a fitted offset's error causes stays
        correlated (with ``mag_calibration``; default 50). The variance
        :math:`g^T \Sigma_b g` of that error (rad², :math:`\Sigma_b` the fit's covariance)
        enters the heading update as white noise of the same low-frequency density,
        :math:`2\tau/\Delta t` times it: a constant error is not averaged away by many
        samples. Synthetic ``attached_magnet`` (10 seeds, ``mag_cal_reject_th`` inf), total
        RMSE: 0 s 1.74° (the fit taken as exact; without calibration 1.66°), 5 s 1.51°, 20 s
        1.45°, 50 and 100 s 1.435°; LOTO on BROAD over {20, 50, 100} picks 50 in 7 of 8
        folds (``mekf``).
    mag_cal_chi2 : float
        Adopt a fit also when it differs from the offset in use significantly: Mahalanobis²
        of the difference under the two covariances ≥ this (default inf: off; the fit must
        explain the field better by ``mag_cal_min_gain``). 16.27 (χ²₃, 0.999) leaves
        ``attached_magnet`` unchanged and raises ``office_field`` from 1.295° to 1.329°.
    mag_cal_reject_th : float
        With ``mag_calibration``: at each block's end (0.5 s of turning) the offset in use is
        tested on the last 1 s of turning against the expected field norm, as the relative
        rms :math:`\mathrm{rms}(|m - b|^2 - r^2)/(2 r^2)`; above this threshold the heading
        update is skipped (flag ``mag_disturbed``) until a block passes or a new fit is
        adopted (default 0.05, the same bound ``mag_cal_fit_th`` puts on a fit: noise and
        the indoor field's inhomogeneity stay below it). It catches a magnet a few µT strong
        that the norm test (``mag_norm_th``, 10 %) misses while it turns the heading by
        degrees. Synthetic (10 seeds, ``mekf`` with calibration, total RMSE) at 0.03 / 0.04 /
        0.045 / 0.05 / 0.06 / inf: ``attached_magnet`` 0.94 / 1.06 / 1.10 / 1.18 / 1.26 /
        1.44°, ``office_field`` 1.41 / 1.37 / 1.32 / 1.30 / 1.30 / 1.30°; LOTO on BROAD picks
        0.05 over inf in every fold (held-out 2.169° against 2.242°).
    mag_cal_reject_hold : float
        How long in s that rejection holds once the sensor stops turning (the test needs
        turning samples; default 3). Then the norm and dip tests alone judge the field: a
        sensor put down after passing an Earth-fixed magnet sees the plain Earth field, and
        the smoother above all needs those rests. Synthetic ``room_magnet`` (20 seeds, total
        RMSE, calibration on) at 1 / 2 / 3 / 5 / inf s: ``mekf`` 1.217 / 1.209 / 1.202 / 1.193
        / 1.165° (off: 1.242°), ``mekf-smooth`` 0.737 / 0.741 / 0.750 / 0.775 / 0.848° (off:
        0.768°); ``attached_magnet`` 1.002 / 0.973 / 0.973 / 0.973 / 0.973° and 0.752 / 0.725
        / 0.724 / 0.724 / 0.724°; BROAD unchanged (LOTO over {3, inf}: identical).
    smooth_tilt : int
        :class:`MekfSmoother` only (:mod:`poise.fusion._mekf_offline`): 0 — the RTS estimate;
        1 — the tilt of the zero-phase (forward–backward) low-pass of the specific force in the
        gyro-integrated frame, the heading of the RTS pass; 2 (default) — as 1, but the tilt
        from a second 6-D forward filter and RTS pass that take that zero-phase filtered force
        as their accelerometer and the gyro less the first pass's smoothed bias. The RTS pass
        alone takes the causally low-passed (lagging) tilt as white and cannot remove its lag;
        1 removes it but trusts the 3 s low-pass fully (as VQF's offline variant); 2 lets the
        Kalman gain average it further where the gyro is better. Figures (nothing chosen on
        BROAD; 0 / 1 / 2): LOTO held-out, 6-D inclination 0.763 / 0.573 / 0.572° (VQF offline
        0.572°), 9-D total 2.115 / 2.012 / 2.012° (VQF offline 2.859°); synthetic suite (5
        seeds) mean inclination 0.382 / 0.316 / 0.288°, geometric mean of the total-RMSE ratio
        to VQF 0.82 / 0.80 / 0.72 (6-D) and 0.56 / 0.55 / 0.55 (9-D); 2 is below 0 in every
        category, 6-D and 9-D, total and inclination; 1 is above 0 in ``room_magnet``. Run
        time: 2 about 2× the RTS smoother's.
    """

    gyr_noise: float = 0.001
    gyr_rate_noise: float = 0.01
    bias_rw: float = 1e-4
    bias_init: float = 0.01
    bias_clip: float = 0.087
    tilt_init: float = 0.1
    heading_init: float = 0.2
    acc_tau: float = 3.0
    acc_noise: float = 0.015
    acc_reject: float = 0.5
    acc_min_norm: float = 1.0
    acc_range: float = math.inf
    gravity: float = GRAVITY
    mag_noise: float = 0.181
    declination: float = 0.0
    mag_norm_th: float = 0.1
    mag_dip_th: float = 0.175
    mag_cur_tau: float = 0.05
    mag_ref_tau: float = 20.0
    mag_new_time: float = 20.0
    mag_new_min_gyr: float = 0.35
    mag_max_reject: float = 60.0
    rest_gyr_th: float = 0.035
    rest_acc_th: float = 0.5
    rest_time: float = 1.5
    rest_tau: float = 0.5
    rest_noise: float = 0.002
    mag_calibration: bool = True
    mag_cal_window: float = 30.0
    mag_cal_fast_window: float = 4.0
    mag_cal_fit_th: float = 0.05
    mag_cal_min_spread: float = 0.1
    mag_cal_min_gain: float = 0.05
    acc_init_average: bool = True
    bias_step_k: float = math.inf
    acc_dyn_th: float = math.inf
    stale_max: float = 0.0
    mag_chi2: float = math.inf
    mag_innov_tau: float = 1.0
    mag_return_time: float = 0.0
    mag_cal_corr_time: float = 50.0
    mag_cal_chi2: float = math.inf
    mag_cal_reject_th: float = 0.05
    mag_cal_reject_hold: float = 3.0
    smooth_tilt: int = 2

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or math.isnan(v):
                raise ValueError(f"MekfParams.{f.name} must be a number; got {v!r}")
            if f.name == "declination":
                if not math.isfinite(v):
                    raise ValueError(f"MekfParams.declination must be finite; got {v!r}")
            elif f.name in ("mag_cal_window", "mag_cal_fast_window") and not (
                MC.BLOCK <= v <= MC.BLOCK * MC.N_BLOCKS
            ):
                raise ValueError(
                    f"MekfParams.{f.name} must be between {MC.BLOCK} and "
                    f"{MC.BLOCK * MC.N_BLOCKS} s; got {v!r}"
                )
            elif f.name == "smooth_tilt":
                if v not in (0, 1, 2):
                    raise ValueError(f"MekfParams.smooth_tilt must be 0, 1 or 2; got {v!r}")
            elif f.name in ("mag_calibration", "acc_init_average"):
                if not isinstance(v, bool) and v not in (0, 1):
                    raise ValueError(f"MekfParams.{f.name} must be a bool; got {v!r}")
            elif f.name in ("gyr_rate_noise", "stale_max", "mag_return_time", "mag_cal_corr_time"):
                if v < 0:
                    raise ValueError(f"MekfParams.{f.name} must be ≥ 0; got {v!r}")
            elif not v > 0:
                raise ValueError(f"MekfParams.{f.name} must be > 0; got {v!r}")

    def packed(self) -> Array:
        """The parameters as the kernel's float64 vector (order of the fields)."""
        return np.array(astuple(self), dtype=np.float64)


# layout guard: the packed vector's order is the kernel's index constants (not an input check)
assert [getattr(K, f.name.upper()) for f in fields(MekfParams)] == list(range(K.N_PRM))  # noqa: S101
