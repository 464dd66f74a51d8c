"""Tests for poise.rotation.euler: conventions, scipy agreement for all 24 conventions, gimbal
lock, scalar kernels, bad input.

References: closed-form elementary matrices, the corrected thesis formulas (2.2) and (2.14),
and scipy's ``Rotation`` (intrinsic = uppercase sequence, extrinsic = lowercase; scalar-last).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from poise.errors import (
    DegenerateInputError,
    GimbalLockWarning,
    InputShapeError,
    NonFiniteInputError,
    NotUnitQuaternionError,
)
from poise.rotation import (
    EULER_SEQUENCES,
    euler_from_matrix,
    euler_from_quaternion,
    euler_zyx_from_quat,
    matrix_from_euler,
    quat_distance,
    quat_from_euler_zyx,
    quat_rotate,
    quaternion_from_euler,
    quaternion_from_rpy,
    rotation_matrix_x,
    rotation_matrix_y,
    rotation_matrix_z,
    rpy_from_quaternion,
)
from poise.rotation._euler_kernels import _atan2

PI = np.pi
N = 10_000
ANGLE_TOL = 1e-9  # rad, angles vs scipy / round trips
ROT_TOL = 1e-9  # rad, rotation distance
CLOSED_TOL = 1e-12  # closed forms
CONVENTIONS = [(s, ex) for s in EULER_SEQUENCES for ex in (False, True)]
IDS = [f"{'ext' if ex else 'int'}-{s}" for s, ex in CONVENTIONS]
ELEMENTARY = (rotation_matrix_x, rotation_matrix_y, rotation_matrix_z)


def _random_quats(n: int, seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


Q = _random_quats(N, 20240101)


def _scipy_seq(seq: str, extrinsic: bool) -> str:
    return seq.lower() if extrinsic else seq.upper()


def _xyzw(q: np.ndarray) -> np.ndarray:
    return q[..., [1, 2, 3, 0]]


def _wxyz(q: np.ndarray) -> np.ndarray:
    return q[..., [3, 0, 1, 2]]


def _wrap(d: np.ndarray) -> np.ndarray:
    """Angle difference wrapped to [-π, π) (π and -π are the same first/third angle)."""
    return (d + PI) % (2 * PI) - PI


def _middle_distance(mid: np.ndarray, proper: bool) -> np.ndarray:
    """Distance (rad) of the middle angle to its nearest singular value."""
    if proper:
        return np.minimum(np.abs(mid), np.abs(mid - PI))
    return PI / 2 - np.abs(mid)


def _check_ranges(angles: np.ndarray, proper: bool) -> None:
    for col in (0, 2):
        assert np.all(angles[:, col] > -PI) and np.all(angles[:, col] <= PI)
    if proper:
        assert np.all(angles[:, 1] >= 0.0) and np.all(angles[:, 1] <= PI)
    else:
        assert np.all(angles[:, 1] >= -PI / 2) and np.all(angles[:, 1] <= PI / 2)


# --------------------------------------------------------------------------------------------
# conventions
# --------------------------------------------------------------------------------------------
def test_convention_yaw_quarter_turn_maps_body_x_to_earth_y() -> None:
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    q = quaternion_from_euler([PI / 2, 0.0, 0.0], "ZYX")
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=CLOSED_TOL)
    np.testing.assert_allclose(quat_rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=CLOSED_TOL)
    np.testing.assert_allclose(matrix_from_euler([PI / 2, 0.0, 0.0]), rz, atol=CLOSED_TOL)
    np.testing.assert_allclose(rotation_matrix_z(PI / 2), rz, atol=CLOSED_TOL)
    # the other two axes, right-handed: x turns y into z, y turns z into x
    np.testing.assert_allclose(rotation_matrix_x(PI / 2) @ [0, 1, 0], [0, 0, 1], atol=CLOSED_TOL)
    np.testing.assert_allclose(rotation_matrix_y(PI / 2) @ [0, 0, 1], [1, 0, 0], atol=CLOSED_TOL)
    np.testing.assert_allclose(euler_from_quaternion(q), [PI / 2, 0.0, 0.0], atol=CLOSED_TOL)


def test_elementary_matrices_match_scipy_and_vectorise() -> None:
    a = np.random.default_rng(1).uniform(-7.0, 7.0, 50)
    for axis, f in zip("xyz", ELEMENTARY, strict=True):
        m = f(a)
        assert m.shape == (50, 3, 3)
        np.testing.assert_allclose(
            m, Rotation.from_euler(axis, a[:, None]).as_matrix(), atol=CLOSED_TOL
        )
        np.testing.assert_allclose(f(a[3]), m[3], atol=0.0)
        assert f(0.3).shape == (3, 3)


@pytest.mark.parametrize(("seq", "extrinsic"), CONVENTIONS, ids=IDS)
def test_sequence_definition_is_product_of_elementary_matrices(seq: str, extrinsic: bool) -> None:
    ang = np.random.default_rng(2).uniform(-4.0, 4.0, (20, 3))
    mats = [ELEMENTARY["XYZ".index(ch)](ang[:, i]) for i, ch in enumerate(seq)]
    # intrinsic: R = R_0 R_1 R_2 ; extrinsic (fixed axes, in order): R = R_2 R_1 R_0
    ref = mats[2] @ mats[1] @ mats[0] if extrinsic else mats[0] @ mats[1] @ mats[2]
    np.testing.assert_allclose(matrix_from_euler(ang, seq, extrinsic=extrinsic), ref, atol=1e-13)


def test_intrinsic_zyx_equals_extrinsic_xyz_reversed_and_case_is_ignored() -> None:
    ang = np.random.default_rng(3).uniform(-3.0, 3.0, (100, 3))
    q = quaternion_from_euler(ang, "ZYX")
    np.testing.assert_allclose(quaternion_from_euler(ang[:, ::-1], "XYZ", extrinsic=True), q)
    np.testing.assert_array_equal(quaternion_from_euler(ang, "zyx"), q)
    np.testing.assert_array_equal(euler_from_quaternion(Q, "zYx"), euler_from_quaternion(Q))


def test_thesis_2_2_corrected_closed_form() -> None:
    psi, th, phi = np.random.default_rng(4).uniform(-3.0, 3.0, (3, 200))
    c, s = np.cos, np.sin
    ref = np.empty((200, 3, 3))
    ref[:, 0] = np.stack([c(th) * c(psi), s(phi) * s(th) * c(psi) - c(phi) * s(psi),
                          c(phi) * s(th) * c(psi) + s(phi) * s(psi)], axis=1)  # fmt: skip
    ref[:, 1] = np.stack([c(th) * s(psi), s(phi) * s(th) * s(psi) + c(phi) * c(psi),
                          c(phi) * s(th) * s(psi) - s(phi) * c(psi)], axis=1)  # fmt: skip
    ref[:, 2] = np.stack([-s(th), s(phi) * c(th), c(phi) * c(th)], axis=1)
    m = matrix_from_euler(np.stack([psi, th, phi], axis=1))
    np.testing.assert_allclose(m, ref, atol=CLOSED_TOL)
    # the thesis's printed (0, 1) entry s(φ)c(ψ) − c(θ)s(ψ) is not it
    assert np.abs(m[:, 0, 1] - (s(phi) * c(psi) - c(th) * s(psi))).max() > 0.5


def test_thesis_2_14_corrected_closed_form() -> None:
    w, x, y, z = Q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x**2 + y**2))
    pitch = np.arcsin(np.clip(2 * (w * y - x * z), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y**2 + z**2))
    ok = np.abs(pitch) < 1.5  # asin is ill-conditioned near ±π/2
    got = euler_from_quaternion(Q)
    np.testing.assert_allclose(_wrap(got[ok] - np.stack([yaw, pitch, roll], 1)[ok]), 0, atol=1e-12)


# --------------------------------------------------------------------------------------------
# agreement with scipy, all twelve sequences, intrinsic and extrinsic
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("seq", "extrinsic"), CONVENTIONS, ids=IDS)
def test_euler_from_quaternion_and_matrix_match_scipy(seq: str, extrinsic: bool) -> None:
    proper = seq[0] == seq[2]
    sp = Rotation.from_quat(_xyzw(Q))
    ref = sp.as_euler(_scipy_seq(seq, extrinsic))
    got, lock = euler_from_quaternion(Q, seq, extrinsic=extrinsic, return_flags=True)
    assert got.shape == (N, 3) and lock.shape == (N,) and not lock.any()
    _check_ranges(got, proper)
    away = _middle_distance(ref[:, 1], proper) > 1e-5
    assert away.mean() > 0.99
    np.testing.assert_allclose(_wrap(got[away] - ref[away]), 0.0, atol=ANGLE_TOL)
    # the angles reproduce the rotation, everywhere (independently, through scipy)
    back = _wxyz(Rotation.from_euler(_scipy_seq(seq, extrinsic), got).as_quat())
    assert quat_distance(back, Q).max() < ROT_TOL
    # from matrices
    got_m = euler_from_matrix(sp.as_matrix(), seq, extrinsic=extrinsic)
    np.testing.assert_allclose(_wrap(got_m[away] - ref[away]), 0.0, atol=ANGLE_TOL)


@pytest.mark.parametrize(("seq", "extrinsic"), CONVENTIONS, ids=IDS)
def test_quaternion_and_matrix_from_euler_match_scipy(seq: str, extrinsic: bool) -> None:
    ang = np.random.default_rng(5).uniform(-2 * PI, 2 * PI, (N, 3))  # any range is accepted
    sp = Rotation.from_euler(_scipy_seq(seq, extrinsic), ang)
    q = quaternion_from_euler(ang, seq, extrinsic=extrinsic)
    assert q.shape == (N, 4) and np.all(q[:, 0] >= 0.0)
    ref = _wxyz(sp.as_quat(canonical=True))
    assert quat_distance(q, ref).max() < ROT_TOL
    np.testing.assert_allclose(q * np.sign(q[:, :1] * ref[:, :1] + 1e-300), ref, atol=1e-12)
    np.testing.assert_allclose(matrix_from_euler(ang, seq, extrinsic=extrinsic), sp.as_matrix(),
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(("seq", "extrinsic"), CONVENTIONS, ids=IDS)
def test_round_trips(seq: str, extrinsic: bool) -> None:
    proper = seq[0] == seq[2]
    rng = np.random.default_rng(6)
    ang = rng.uniform(-PI, PI, (N, 3))
    ang[:, 1] = rng.uniform(1e-4, PI - 1e-4, N) if proper else rng.uniform(-1.57, 1.57, N)
    # angles in the canonical ranges, away from lock: Euler → quat/matrix → Euler is identity
    q = quaternion_from_euler(ang, seq, extrinsic=extrinsic)
    e_q = euler_from_quaternion(q, seq, extrinsic=extrinsic)
    np.testing.assert_allclose(_wrap(e_q - ang), 0.0, atol=ANGLE_TOL)
    m = matrix_from_euler(ang, seq, extrinsic=extrinsic)
    np.testing.assert_allclose(_wrap(euler_from_matrix(m, seq, extrinsic=extrinsic) - ang), 0.0,
                               atol=ANGLE_TOL)  # fmt: skip
    # quat → Euler → quat is the same rotation
    e = euler_from_quaternion(Q, seq, extrinsic=extrinsic)
    assert quat_distance(quaternion_from_euler(e, seq, extrinsic=extrinsic), Q).max() < ROT_TOL


# --------------------------------------------------------------------------------------------
# gimbal lock
# --------------------------------------------------------------------------------------------
_OFFSETS = np.array([0.0, 1e-12, -1e-12, 1e-10, -1e-10, 5e-8, -5e-8, 1e-5, -1e-5])


def _near_lock(seq: str, extrinsic: bool, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions whose middle angle sits at ``singular + offset`` for each offset, both ends."""
    proper = seq[0] == seq[2]
    rng = np.random.default_rng(seed)
    sing = np.array([0.0, PI] if proper else [-PI / 2, PI / 2])
    offs = np.tile(_OFFSETS, 2 * 3)
    ang = rng.uniform(-PI, PI, (offs.size, 3))
    ang[:, 1] = np.repeat(sing, offs.size // 2) + offs
    return quaternion_from_euler(ang, seq, extrinsic=extrinsic), np.abs(offs)


@pytest.mark.parametrize(("seq", "extrinsic"), CONVENTIONS, ids=IDS)
def test_gimbal_lock_flags_reconstruction_and_scipy(seq: str, extrinsic: bool) -> None:
    q, dist = _near_lock(seq, extrinsic, seed=7)
    expected = dist < 1e-7
    with pytest.warns(GimbalLockWarning, match=rf"in {expected.sum()} of {q.shape[0]} sample"):
        e_warn = euler_from_quaternion(q, seq, extrinsic=extrinsic)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e, lock = euler_from_quaternion(q, seq, extrinsic=extrinsic, return_flags=True)
        e_m, lock_m = euler_from_matrix(
            matrix_from_euler(e, seq, extrinsic=extrinsic), seq, extrinsic=extrinsic,
            return_flags=True,
        )  # fmt: skip
    np.testing.assert_array_equal(e_warn, e)
    np.testing.assert_array_equal(lock, expected)
    np.testing.assert_array_equal(lock_m, expected)
    assert np.isfinite(e).all()
    _check_ranges(e, seq[0] == seq[2])
    np.testing.assert_array_equal(e[lock, 2], 0.0)
    err = quat_distance(quaternion_from_euler(e, seq, extrinsic=extrinsic), q)
    # exact where the lock is (numerically) exact; within 2·distance-to-lock otherwise
    assert err[dist <= 1e-10].max() < ROT_TOL
    assert np.all(err <= 2.0 * dist + 1e-12)
    # scipy makes the same choice (third angle 0, first carries the rotation)
    ref = Rotation.from_quat(_xyzw(q)).as_euler(_scipy_seq(seq, extrinsic), suppress_warnings=True)
    np.testing.assert_allclose(_wrap(e - ref), 0.0, atol=ANGLE_TOL)


def test_exact_lock_values_and_warning_names_first_index() -> None:
    h = np.sqrt(0.5)
    q = np.array([[1.0, 0, 0, 0], [h, 0, h, 0], [h, 0, -h, 0], [np.cos(0.35), 0, 0, np.sin(0.35)]])
    with pytest.warns(GimbalLockWarning, match=r"in 2 of 4 sample\(s\), first at index 1"):
        e = euler_from_quaternion(q, "ZYX")
    np.testing.assert_allclose(e, [[0, 0, 0], [0, PI / 2, 0], [0, -PI / 2, 0], [0.7, 0, 0]],
                               atol=CLOSED_TOL)  # fmt: skip
    with pytest.warns(GimbalLockWarning, match=r"0 or π"):
        e = euler_from_quaternion(q[[3, 0]], "ZXZ")
    np.testing.assert_allclose(e, [[0.7, 0, 0], [0, 0, 0]], atol=CLOSED_TOL)
    with pytest.warns(GimbalLockWarning, match=r"in 1 of 1 sample\(s\), first at index 0"):
        single = euler_from_quaternion(q[1])
    assert single.shape == (3,)


def test_gimbal_tol_keyword() -> None:
    q = quaternion_from_euler([[0.3, PI / 2 - 5e-8, 0.2], [0.3, PI / 2 - 1e-3, 0.2]])
    _, lock = euler_from_quaternion(q, return_flags=True)
    np.testing.assert_array_equal(lock, [True, False])
    _, lock = euler_from_quaternion(q, return_flags=True, gimbal_tol=1e-9)
    np.testing.assert_array_equal(lock, [False, False])
    _, lock = euler_from_quaternion(q, return_flags=True, gimbal_tol=2e-3)
    np.testing.assert_array_equal(lock, [True, True])
    single = euler_from_quaternion(q[0], return_flags=True)
    assert single[0].shape == (3,) and bool(single[1]) is True


def test_no_nan_for_slightly_non_unit_quaternions_at_lock() -> None:
    h = np.sqrt(0.5)
    for scale in (1.0 - 9e-7, 1.0 + 9e-7):
        q = scale * np.array([[h, 0, h, 0], [h, 0, -h, 0], [0.5, 0.5, 0.5, 0.5]])
        e, _ = euler_from_quaternion(q, "ZYX", return_flags=True)
        assert np.isfinite(e).all() and np.all(np.abs(e[:, 1]) <= PI / 2)
        e, _ = euler_from_quaternion(q, "XYX", return_flags=True)
        assert np.isfinite(e).all()


# --------------------------------------------------------------------------------------------
# scalar kernels, rpy convenience, atan2 kernel
# --------------------------------------------------------------------------------------------
@njit
def _scalar_loop(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = np.empty((q.shape[0], 3))
    back = np.empty_like(q)
    for i in range(q.shape[0]):
        e[i, 0], e[i, 1], e[i, 2] = euler_zyx_from_quat(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
        back[i, 0], back[i, 1], back[i, 2], back[i, 3] = quat_from_euler_zyx(
            e[i, 0], e[i, 1], e[i, 2]
        )
    return e, back


def test_scalar_zyx_kernels_equal_batch_functions() -> None:
    q = np.concatenate([Q[:2000], _near_lock("ZYX", False, seed=8)[0]])
    e, back = _scalar_loop(q)
    np.testing.assert_array_equal(e, euler_from_quaternion(q, return_flags=True)[0])
    np.testing.assert_allclose(back, quaternion_from_euler(e), atol=1e-15)
    assert np.all(back[:, 0] >= 0.0)


def test_rpy_is_reversed_zyx() -> None:
    e = euler_from_quaternion(Q)
    np.testing.assert_array_equal(rpy_from_quaternion(Q), e[:, ::-1])
    np.testing.assert_array_equal(quaternion_from_rpy(e[:, ::-1]), quaternion_from_euler(e))
    roll_only = quaternion_from_rpy([0.1, 0.0, 0.0])
    np.testing.assert_allclose(roll_only, [np.cos(0.05), np.sin(0.05), 0, 0], atol=CLOSED_TOL)
    rpy, lock = rpy_from_quaternion([np.sqrt(0.5), 0, np.sqrt(0.5), 0], return_flags=True)
    np.testing.assert_allclose(rpy, [0.0, PI / 2, 0.0], atol=CLOSED_TOL)
    assert bool(lock) is True
    with pytest.warns(GimbalLockWarning):
        rpy_from_quaternion([np.sqrt(0.5), 0, np.sqrt(0.5), 0])


@njit
def _atan2_loop(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(y)
    for i in range(y.size):
        out[i] = _atan2(y[i], x[i])
    return out


def test_fast_atan2_matches_numpy_to_rounding() -> None:
    rng = np.random.default_rng(9)
    y = rng.normal(size=100_000) * 10.0 ** rng.uniform(-12, 3, 100_000)
    x = rng.normal(size=100_000) * 10.0 ** rng.uniform(-12, 3, 100_000)
    special = [(0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 0.0),
               (1.0, 1.0), (-1.0, -1.0), (1e-300, -1.0), (-1e-20, -1.0), (3.0, 4.0)]  # fmt: skip
    y = np.concatenate([y, [s[0] for s in special]])
    x = np.concatenate([x, [s[1] for s in special]])
    got = _atan2_loop(y, x)
    ref = np.arctan2(y, x)
    assert np.all(got > -PI) and np.all(got <= PI)
    np.testing.assert_allclose(_wrap(got - ref), 0.0, atol=5e-16, rtol=0)
    assert got[100_000 + 2] == PI  # atan2(-0, -1): the range is (-π, π]


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seq", ["XXY", "XYY", "ABC", "XY", "XYZX", "", "X Y"])
def test_invalid_sequence_raises(seq: str) -> None:
    with pytest.raises(ValueError, match="seq"):
        quaternion_from_euler([0.1, 0.2, 0.3], seq)
    with pytest.raises(ValueError, match="seq"):
        euler_from_quaternion([1.0, 0, 0, 0], seq)


def test_other_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="seq must be"):
        matrix_from_euler([0.1, 0.2, 0.3], 123)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="extrinsic"):
        quaternion_from_euler([0.1, 0.2, 0.3], "ZYX", extrinsic="yes")  # type: ignore[arg-type]
    for tol in (-1.0, np.nan, 0.5):
        with pytest.raises(ValueError, match="gimbal_tol"):
            euler_from_quaternion([1.0, 0, 0, 0], gimbal_tol=tol)


def test_wrong_shapes_raise() -> None:
    with pytest.raises(InputShapeError, match=r"angles must have shape \(3,\) or \(N, 3\)"):
        quaternion_from_euler([0.1, 0.2, 0.3, 0.4])
    with pytest.raises(InputShapeError, match="angles"):
        matrix_from_euler(np.zeros((5, 2)))
    with pytest.raises(InputShapeError, match="q must have shape"):
        euler_from_quaternion(np.zeros((5, 3)))
    with pytest.raises(InputShapeError, match="q must have shape"):
        rpy_from_quaternion(np.zeros((2, 2, 4)))
    with pytest.raises(InputShapeError, match="rpy"):
        quaternion_from_rpy(np.zeros(4))
    with pytest.raises(InputShapeError, match="m must have shape"):
        euler_from_matrix(np.eye(4))
    with pytest.raises(InputShapeError, match="angle must be a scalar or have shape"):
        rotation_matrix_x(np.zeros((2, 2)))


def test_non_finite_and_non_unit_raise() -> None:
    bad = np.array([[0.1, 0.2, 0.3], [np.nan, 0.0, 0.0]])
    with pytest.raises(NonFiniteInputError, match="angles holds NaN or Inf .* index 1"):
        quaternion_from_euler(bad)
    with pytest.raises(NonFiniteInputError, match="angles"):
        matrix_from_euler([np.inf, 0.0, 0.0], "ZXZ")
    with pytest.raises(NonFiniteInputError, match="q holds NaN"):
        euler_from_quaternion([np.nan, 0.0, 0.0, 1.0])
    m = np.tile(np.eye(3), (3, 1, 1))
    m[2, 0, 0] = np.inf
    with pytest.raises(NonFiniteInputError, match="m holds NaN .* index 2"):
        euler_from_matrix(m)
    with pytest.raises(NonFiniteInputError, match="angle"):
        rotation_matrix_y([0.0, np.nan])
    q = Q[:10].copy()
    q[4] *= 1.01
    with pytest.raises(NotUnitQuaternionError, match="q must hold unit quaternions.*index 4"):
        euler_from_quaternion(q, "YZY", extrinsic=True)
    with pytest.raises(NotUnitQuaternionError):
        rpy_from_quaternion(q)
    m = matrix_from_euler(np.random.default_rng(10).uniform(-3, 3, (4, 3)))
    m[3] *= 1.01
    with pytest.raises(DegenerateInputError, match="not a rotation matrix at index 3"):
        euler_from_matrix(m)
    assert np.isfinite(euler_from_matrix(m, check=False)).all()
