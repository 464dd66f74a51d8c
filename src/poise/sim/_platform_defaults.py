"""Defaults of the platform twin: the balanced preset, the IMU, the MEKF's tuning (private).

Re-exported by :mod:`poise.sim.platform_twin`, where they are documented.
"""

from __future__ import annotations

import math

import numpy as np

from poise.plants.air_bearing import AirBearingParams
from poise.plants.platform_presets import cubesat_platform_params
from poise.sensors.imu import ImuModel
from poise.sensors.presets import consumer_mems_imu

__all__ = [
    "BALANCED_COM_OFFSET",
    "balanced_platform_params",
    "default_platform_imu",
    "platform_mekf_params",
]


#: Centre-of-mass offset of :func:`balanced_platform_params` in m (body frame): lateral
#: (0.5, −0.3) µm, pendulous 20 µm (now also the preset's own default).
BALANCED_COM_OFFSET = (0.5e-6, -0.3e-6, -20e-6)


def balanced_platform_params() -> AirBearingParams:
    """The CubeSat-class preset balanced: :data:`BALANCED_COM_OFFSET`, pinned here.

    The twin's runs keep this offset whatever the preset's default becomes: with a lateral
    offset of 5 µm (the preset's earlier default) the level gravity torque is
    ``M g r ≈ 2.9e-4 N·m``, which fills a wheel's 12.6 mN·m·s in about 43 s whatever the
    controller does (magnetorquers of 0.2 A·m² in a 48 µT field make at most 1e-5 N·m); a
    twin run of a minute needs the platform balanced first, as on the real bench. At a tenth
    of the offset the wheels fill in about 7 minutes.
    """
    return cubesat_platform_params(com_offset=BALANCED_COM_OFFSET)


def default_platform_imu() -> ImuModel:
    """The twin's IMU: :func:`~poise.sensors.presets.consumer_mems_imu` after calibration.

    Noise, bias drift, quantisation and saturation of the MPU-class preset at 100 Hz, without
    its fixed bias/scale/misalignment (``with_errors=False``: what is left after
    ``poise calibrate``), 10 cm above and 4 cm / −3 cm beside the bearing's centre.
    """
    return consumer_mems_imu(with_errors=False, lever_arm=np.array([0.04, -0.03, 0.10]))


def platform_mekf_params(params: AirBearingParams, imu: ImuModel):  # type: ignore[no-untyped-def]  # noqa: ANN201
    """The MEKF's tuning for the platform.

    A :class:`~poise.fusion.mekf.MekfParams` with

    - ``gravity`` the plant's, ``declination`` the lab field's (``atan2(B_E,x, B_E,y)``) and
      ``acc_range`` the accelerometer's full scale;
    - ``gyr_noise`` three times the gyro's white-noise density (at least 1e-4 rad/s/√Hz: the
      default 1e-3 is a handheld sensor's vibration);
    - no rest detection (``rest_time = 1e9 s``): a platform held by its controller moves
      slowly by design — a slew starts at about 1 °/s², and the controller turning the
      platform onto a first heading estimate a degree off moves it at 0.2 °/s — and the
      detector takes such motion for rest, whose zero-rate update then puts the true rate
      into the bias estimate (0.2–0.5 °/s on the preset's 90° slew with the default
      thresholds, a heading drift of degrees over the slew).

    Parameters
    ----------
    params : AirBearingParams
        The plant: its ``gravity`` (m/s²) and ``lab_field`` (T, shape (3,), Earth frame ENU)
        are used.
    imu : ImuModel
        The IMU the MEKF reads: its accelerometer's ``range`` (m/s²) and its gyro's
        ``noise_density`` (rad/s/√Hz, the largest axis) are used.

    Returns
    -------
    MekfParams
        The tuning, for :class:`~poise.fusion.mekf.Mekf` (the default of
        ``PlatformConfig.mekf``).
    """
    from poise.fusion.mekf import MekfParams

    b = params.lab_field
    return MekfParams(
        gravity=params.gravity, declination=math.atan2(b[0], b[1]), acc_range=imu.acc.range,
        gyr_noise=max(1e-4, 3.0 * float(np.max(imu.gyr.noise_density))), rest_time=1e9,
    )  # fmt: skip
