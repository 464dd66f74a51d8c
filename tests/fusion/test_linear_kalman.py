"""Tests of the general linear Kalman filter and the RTS smoother: filterpy's KalmanFilter and
rts_smoother sample by sample, and the batch (joint Gaussian) posterior in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.fusion.linear_kalman import (
    LinearKalmanFilter,
    LinearKalmanParams,
    rts_smooth,
)

filterpy_kalman = pytest.importorskip("filterpy.kalman")

TOL = 1e-9


def random_spd(rng, n, scale=1.0):
    a = rng.normal(size=(n, n))
    return scale * (a @ a.T / n + 0.2 * np.eye(n))


def constant_acceleration_model(rng, dt=0.05):
    """3 states (position, velocity, acceleration), 2 measurements, 1 input."""
    A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 0.98]])
    B = np.array([[0.0], [0.1 * dt], [dt]])
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.3]])
    Q = random_spd(rng, 3, 1e-3)
    R = random_spd(rng, 2, 0.05)
    return LinearKalmanParams(A=A, H=H, Q=Q, R=R, B=B, x0=[0.5, -0.2, 0.0], P0=np.eye(3) * 2)


def simulate(rng, prm, n=300):
    x = np.zeros(prm.n)
    u = rng.normal(size=(n, prm.m))
    zs = np.empty((n, prm.p))
    Lq, Lr = np.linalg.cholesky(prm.Q), np.linalg.cholesky(prm.R)
    for k in range(n):
        x = prm.A @ x + prm.B @ u[k] + Lq @ rng.normal(size=prm.n)
        zs[k] = prm.H @ x + Lr @ rng.normal(size=prm.p)
    return zs, u


def filterpy_run(prm, zs, u):
    """filterpy's KalmanFilter (Joseph-form update) with components left out by hand."""
    kf = filterpy_kalman.KalmanFilter(dim_x=prm.n, dim_z=prm.p, dim_u=prm.m)
    kf.F, kf.H, kf.Q, kf.R = prm.A.copy(), prm.H.copy(), prm.Q.copy(), prm.R.copy()
    kf.B = None if prm.B is None else prm.B.copy()
    kf.x, kf.P = prm.x0.copy().reshape(-1, 1), prm.P0.copy()
    xs, Ps, xp, Pp = [], [], [], []
    for k in range(len(zs)):
        kf.predict(u=None if u is None else u[k].reshape(-1, 1))
        xp.append(kf.x.ravel().copy())
        Pp.append(kf.P.copy())
        ok = np.isfinite(zs[k])
        if ok.all():
            kf.update(zs[k].reshape(-1, 1))
        elif ok.any():
            kf.update(zs[k][ok].reshape(-1, 1), R=prm.R[np.ix_(ok, ok)], H=prm.H[ok])
        else:
            kf.update(None)
        xs.append(kf.x.ravel().copy())
        Ps.append(kf.P.copy())
    return np.array(xs), np.array(Ps), np.array(xp), np.array(Pp)


@pytest.mark.parametrize("missing", [False, True])
def test_filter_matches_filterpy_sample_by_sample(rng, missing):
    prm = constant_acceleration_model(rng)
    zs, u = simulate(rng, prm)
    if missing:
        zs[rng.choice(len(zs), 30, replace=False), 0] = np.nan  # one component missing
        zs[rng.choice(len(zs), 30, replace=False)] = np.nan  # whole measurement missing
        zs[5, 1] = np.inf
    res = LinearKalmanFilter(prm).run(zs, u)
    xs, Ps, xp, Pp = filterpy_run(prm, zs, u)
    np.testing.assert_allclose(res.x, xs, rtol=0, atol=TOL)
    np.testing.assert_allclose(res.P, Ps, rtol=0, atol=TOL)
    np.testing.assert_allclose(res.x_prior, xp, rtol=0, atol=TOL)
    np.testing.assert_allclose(res.P_prior, Pp, rtol=0, atol=TOL)
    bad = ~np.isfinite(zs)
    np.testing.assert_array_equal(res.flags["missing"], bad.any(axis=1))
    np.testing.assert_array_equal(res.flags["skipped"], bad.all(axis=1))
    np.testing.assert_array_equal(np.isnan(res.innovation), bad)
    if missing:  # a skipped update is a pure prediction
        k = int(np.flatnonzero(bad.all(axis=1))[0])
        np.testing.assert_array_equal(res.x[k], res.x_prior[k])
        np.testing.assert_array_equal(res.P[k], res.P_prior[k])


def test_smoother_matches_filterpy_rts(rng):
    prm = constant_acceleration_model(rng)
    prm = LinearKalmanParams(A=prm.A, H=prm.H, Q=prm.Q, R=prm.R, x0=prm.x0, P0=prm.P0)  # no B
    zs, _ = simulate(rng, LinearKalmanParams(prm.A, prm.H, prm.Q, prm.R, B=np.zeros((3, 1))))
    zs[40:60] = np.nan  # a gap: the smoother bridges it
    f = LinearKalmanFilter(prm)
    res = f.run(zs)
    sm = f.smooth(res)
    n = len(zs)
    xs, Ps, _, _ = filterpy_kalman.rts_smoother(
        res.x, res.P, np.repeat(prm.A[None], n, 0), np.repeat(prm.Q[None], n, 0)
    )
    np.testing.assert_allclose(sm.x, xs, rtol=0, atol=TOL)
    np.testing.assert_allclose(sm.P, Ps, rtol=0, atol=TOL)
    np.testing.assert_array_equal(sm.x[-1], res.x[-1])
    # smoothing never increases the variance
    assert (
        np.diagonal(sm.P, axis1=1, axis2=2) <= np.diagonal(res.P, axis1=1, axis2=2) + 1e-15
    ).all()


def batch_posterior(prm, zs, u, A_steps=None):
    """The joint Gaussian posterior of x_0..x_{N-1} given all z, by one dense solve.

    Prior: x_{-1} ~ N(x0, P0); x_k = A_k x_{k-1} + B u_k + w_k; z_k = H x_k + v_k. The
    smoothed means are the posterior mean, the smoothed covariances its diagonal blocks.
    """
    n, N = prm.n, len(zs)
    dim = n * (N + 1)  # x_{-1} included
    info = np.zeros((dim, dim))
    eta = np.zeros(dim)
    P0i = np.linalg.inv(prm.P0)
    info[:n, :n] += P0i
    eta[:n] += P0i @ prm.x0
    Qi = np.linalg.inv(prm.Q)
    for k in range(N):
        a = prm.A if A_steps is None else A_steps[k]
        bu = np.zeros(n) if u is None else prm.B @ u[k]
        # residual x_k - a x_{k-1} - bu with weight Qi: rows (k+1), (k)
        G = np.zeros((n, dim))
        G[:, (k + 1) * n : (k + 2) * n] = np.eye(n)
        G[:, k * n : (k + 1) * n] = -a
        info += G.T @ Qi @ G
        eta += G.T @ Qi @ bu
        ok = np.isfinite(zs[k])
        if ok.any():
            h = prm.H[ok]
            Ri = np.linalg.inv(prm.R[np.ix_(ok, ok)])
            sl = slice((k + 1) * n, (k + 2) * n)
            info[sl, sl] += h.T @ Ri @ h
            eta[sl] += h.T @ Ri @ zs[k][ok]
    cov = np.linalg.inv(info)
    mean = cov @ eta
    xs = mean[n:].reshape(N, n)
    Ps = np.array([cov[(k + 1) * n : (k + 2) * n, (k + 1) * n : (k + 2) * n] for k in range(N)])
    return xs, Ps


def test_smoother_equals_the_batch_posterior_with_inputs_and_varying_A(rng):
    prm = constant_acceleration_model(rng)
    zs, u = simulate(rng, prm, n=60)
    zs[10:14] = np.nan
    zs[30, 1] = np.nan
    A_steps = prm.A[None] + 0.02 * rng.normal(size=(60, 3, 3))
    res = LinearKalmanFilter(prm).run(zs, u, A=A_steps)
    sm = rts_smooth(res)
    xs, Ps = batch_posterior(prm, zs, u, A_steps)
    np.testing.assert_allclose(sm.x, xs, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sm.P, Ps, rtol=0, atol=1e-9)
    # the last filtered sample is the posterior's last marginal
    np.testing.assert_allclose(res.x[-1], xs[-1], atol=1e-8)


def test_time_varying_stacks_equal_step_by_step_updates(rng):
    prm = constant_acceleration_model(rng)
    zs, u = simulate(rng, prm, n=40)
    Hs = prm.H[None] * (1 + 0.1 * rng.normal(size=(40, 1, 1)))
    Rs = prm.R[None] * rng.uniform(0.5, 2.0, size=(40, 1, 1))
    batch = LinearKalmanFilter(prm).run(zs, u, H=Hs, R=Rs)
    f = LinearKalmanFilter(prm)
    for k in range(40):
        x = f.update(zs[k], u[k], H=Hs[k], R=Rs[k])
        np.testing.assert_allclose(x, batch.x[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.P, batch.P[-1], rtol=0, atol=1e-12)


def test_predict_then_correct_equals_update(rng):
    prm = constant_acceleration_model(rng)
    zs, u = simulate(rng, prm, n=5)
    a, b = LinearKalmanFilter(prm), LinearKalmanFilter(prm)
    for k in range(5):
        a.update(zs[k], u[k])
        b.predict(u[k])
        b.correct(zs[k])
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.P, a.P, rtol=0, atol=1e-12)
    with pytest.raises(TypeError, match=r"unexpected matrices \['H'\]; it takes A, B, Q"):
        a.predict(u[0], H=prm.H)


def test_two_halves_with_state_handed_over_equal_one_run(rng):
    prm = constant_acceleration_model(rng)
    zs, u = simulate(rng, prm, n=200)
    full = LinearKalmanFilter(prm).run(zs, u)
    f1 = LinearKalmanFilter(prm)
    r1 = f1.run(zs[:77], u[:77])
    f2 = LinearKalmanFilter(prm)
    f2.set_state(f1.get_state())
    r2 = f2.run(zs[77:], u[77:])
    np.testing.assert_allclose(np.vstack([r1.x, r2.x]), full.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f2.P, full.P[-1], rtol=0, atol=1e-12)
    f2.reset()
    np.testing.assert_array_equal(f2.x, prm.x0)


def test_joseph_form_keeps_covariance_symmetric_positive_definite():
    # a nearly exact measurement of an ill-conditioned state (P0 spans 12 decades)
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    H = np.array([[1.0, 1e-4]])
    prm = LinearKalmanParams(
        A=A, H=H, Q=np.diag([1e-12, 1e-12]), R=[[1e-14]], P0=np.diag([1e6, 1e-6])
    )
    res = LinearKalmanFilter(prm).run(np.zeros((500, 1)))
    scale = np.abs(res.P).max(axis=(1, 2), keepdims=True)
    np.testing.assert_allclose(res.P / scale, np.swapaxes(res.P, 1, 2) / scale, rtol=0, atol=1e-13)
    assert (np.linalg.eigvalsh(res.P) > 0).all()


def test_scalar_random_walk_converges_to_the_riccati_fixed_point():
    # x_k = x_{k-1} + w, z = x + v: steady prior variance p solves p = p r / (p + r) + q
    q, r = 0.01, 0.5
    prm = LinearKalmanParams(A=[[1.0]], H=[[1.0]], Q=[[q]], R=[[r]], P0=[[10.0]])
    res = LinearKalmanFilter(prm).run(np.zeros(400))
    p_prior = (q + np.sqrt(q * q + 4 * q * r)) / 2
    assert res.P_prior[-1, 0, 0] == pytest.approx(p_prior, rel=1e-12)
    assert res.P[-1, 0, 0] == pytest.approx(p_prior * r / (p_prior + r), rel=1e-12)


def test_errors(rng):
    with pytest.raises(InputShapeError, match="square"):
        LinearKalmanParams(A=np.ones((2, 3)), H=np.ones((1, 2)), Q=np.eye(2), R=np.eye(1))
    with pytest.raises(InputShapeError, match="H must"):
        LinearKalmanParams(A=np.eye(2), H=np.ones((1, 3)), Q=np.eye(2), R=np.eye(1))
    with pytest.raises(NonFiniteInputError, match="Q"):
        LinearKalmanParams(A=np.eye(2), H=np.ones((1, 2)), Q=np.full((2, 2), np.nan), R=[[1.0]])
    prm = LinearKalmanParams(
        A=np.eye(2), H=np.ones((1, 2)), Q=np.eye(2), R=[[-1.0]], P0=0 * np.eye(2)
    )
    prm = LinearKalmanParams(prm.A, prm.H, np.zeros((2, 2)), prm.R, P0=prm.P0)
    f = LinearKalmanFilter(prm)
    with pytest.raises(DegenerateInputError, match="not positive definite at sample 0"):
        f.run(np.ones((3, 1)))
    np.testing.assert_array_equal(f.x, prm.x0)  # state left unchanged
    ok = LinearKalmanParams(A=np.eye(2), H=np.ones((1, 2)), Q=np.eye(2), R=[[1.0]])
    with pytest.raises(InputShapeError, match="z must"):
        LinearKalmanFilter(ok).run(np.ones((3, 2)))
    with pytest.raises(InputShapeError, match="no input matrix"):
        LinearKalmanFilter(ok).run(np.ones((3, 1)), np.ones((3, 1)))
    with pytest.raises(NonFiniteInputError, match="u holds"):
        prm_b = LinearKalmanParams(np.eye(2), np.ones((1, 2)), np.eye(2), [[1.0]], B=np.ones(2))
        LinearKalmanFilter(prm_b).run(np.ones(3), np.array([1.0, np.nan, 0.0]))
    with pytest.raises(InputShapeError, match="one per step"):
        LinearKalmanFilter(ok).run(np.ones((3, 1)), A=np.ones((4, 2, 2)))
    known = LinearKalmanParams(  # Q = 0 and P0 = 0: the predicted covariance is singular
        np.eye(2), np.array([[1.0, 0.0]]), np.zeros((2, 2)), [[1.0]], P0=np.zeros((2, 2))
    )
    with pytest.raises(DegenerateInputError, match="use Q > 0"):
        rts_smooth(LinearKalmanFilter(known).run(np.ones((5, 1))))
