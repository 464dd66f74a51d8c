"""BROAD's error definitions on constructed errors with known heading and tilt parts."""

from __future__ import annotations

import numpy as np
import pytest

from poise.fusion.metrics import broad_rmse, error_angles
from poise.rotation import quat_multiply, quaternion_from_axis_angle
from tests.conftest import random_unit_quaternions


def test_pure_heading_and_pure_tilt_errors(rng: np.random.Generator) -> None:
    q_ref = random_unit_quaternions(rng, 200)
    yaw_err = quaternion_from_axis_angle([0, 0, 1], 0.1)  # about Earth up
    tilt_err = quaternion_from_axis_angle([1, 1, 0], 0.05)  # about a horizontal axis
    tot, head, inc = error_angles(quat_multiply(yaw_err, q_ref), q_ref)
    np.testing.assert_allclose(tot, 0.1, atol=1e-12)
    np.testing.assert_allclose(head, 0.1, atol=1e-12)
    np.testing.assert_allclose(inc, 0.0, atol=1e-7)
    tot, head, inc = error_angles(quat_multiply(tilt_err, q_ref), q_ref)
    np.testing.assert_allclose(inc, 0.05, atol=1e-12)
    np.testing.assert_allclose(head, 0.0, atol=1e-12)
    # errors in the body frame are not pure heading errors
    tot, head, inc = error_angles(quat_multiply(q_ref, yaw_err), q_ref)
    np.testing.assert_allclose(tot, 0.1, atol=1e-12)
    assert inc.max() > 0.01


def test_rmse_mask_and_nan(rng: np.random.Generator) -> None:
    q_ref = random_unit_quaternions(rng, 10)
    q_est = quat_multiply(quaternion_from_axis_angle([0, 0, 1], np.radians(2.0)), q_ref)
    q_ref[3] = np.nan  # an optical dropout is ignored
    mask = np.ones(10, bool)
    mask[0] = False
    e = broad_rmse(q_est, q_ref, mask)
    assert e.total_rmse_deg == pytest.approx(2.0, abs=1e-9)
    assert e.heading_rmse_deg == pytest.approx(2.0, abs=1e-9)
    assert e.inclination_rmse_deg == pytest.approx(0.0, abs=1e-5)
    with pytest.raises(ValueError, match="bool"):
        broad_rmse(q_est, q_ref, np.ones(10))
    with pytest.raises(ValueError, match="shape"):
        broad_rmse(q_est[:5], q_ref)
