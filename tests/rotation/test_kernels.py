"""The scalar kernels are usable from a user's own numba code and agree with the batch API."""

from __future__ import annotations

import numpy as np
from numba import njit

from poise.rotation import (
    matrix_from_quaternion,
    quat_multiply,
    quat_rotate,
    rotvec_from_quaternion,
)
from poise.rotation.kernels import (
    qexp_rotvec,
    qlog_rotvec,
    qmatrix_into,
    qmul,
    qrot,
    qrot_inv,
    quat_from_matrix_rows,
)
from tests.conftest import random_unit_quaternions


@njit
def _user_kernel(q: np.ndarray, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 13))
    m = np.empty((3, 3))
    for i in range(q.shape[0]):
        w, x, y, z = qmul(q[i, 0], q[i, 1], q[i, 2], q[i, 3], p[i, 0], p[i, 1], p[i, 2], p[i, 3])
        out[i, 0:4] = (w, x, y, z)
        out[i, 4:7] = qrot(q[i, 0], q[i, 1], q[i, 2], q[i, 3], v[i, 0], v[i, 1], v[i, 2])
        rx, ry, rz = qlog_rotvec(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
        out[i, 7:10] = (rx, ry, rz)
        back = qexp_rotvec(rx, ry, rz)
        qmatrix_into(back[0], back[1], back[2], back[3], m)
        out[i, 10:13] = qrot_inv(q[i, 0], q[i, 1], q[i, 2], q[i, 3], m[0, 0], m[1, 0], m[2, 0])
    return out


def test_kernels_inside_user_numba_code(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 300)
    p = random_unit_quaternions(rng, 300)
    v = rng.normal(size=(300, 3))
    out = _user_kernel(q, p, v)
    np.testing.assert_allclose(out[:, 0:4], quat_multiply(q, p), atol=1e-15)
    np.testing.assert_allclose(out[:, 4:7], quat_rotate(q, v), atol=1e-14)
    np.testing.assert_allclose(out[:, 7:10], rotvec_from_quaternion(q), atol=1e-14)
    # q* applied to the first column of R(q) (body x in Earth) gives body x = (1, 0, 0)
    np.testing.assert_allclose(out[:, 10:13], np.tile([1.0, 0, 0], (300, 1)), atol=1e-12)


def test_matrix_rows_kernel(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 100)
    m = matrix_from_quaternion(q)
    got = np.array([quat_from_matrix_rows(*r.ravel()) for r in m])
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, q)), 1.0, atol=1e-12)
