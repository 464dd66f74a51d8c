"""The air-bearing platform against independent references (issue 13, "must show": rigid body).

Each check compares the plant (numba RK4, analytic Jacobians) with something it does not
share code with: scipy's DOP853 on the equations written out here in plain NumPy (in the
mass-matrix form, not the plant's reduced-inertia form), closed forms from the linearised
Euler equations, hand calculations of the drive limits, scipy's lstsq and linprog.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import lstsq
from scipy.optimize import curve_fit

from poise.errors import InputShapeError, NonFiniteInputError, ParameterError
from poise.plants import (
    AirBearingParams,
    AirBearingPlatform,
    WheelArray,
    WheelSpec,
    cubesat_platform,
    cubesat_platform_params,
    cubesat_wheel,
)

J_DIAG = np.array([0.09, 0.11, 0.14])  # I1 < I2 < I3, kg·m²
I_W = 2e-5


def _platform(
    inertia=J_DIAG,
    com=(0.0, 0.0, 0.0),
    wheels: str = "orthogonal",
    spec: WheelSpec | None = None,
    drag: float = 0.0,
    field=(0.0, 20e-6, -44e-6),
) -> AirBearingPlatform:
    spec = spec or WheelSpec(inertia=I_W, torque_limit=4e-3, speed_limit=628.0)
    arr = {
        "orthogonal": WheelArray.orthogonal,
        "pyramid": WheelArray.pyramid,
        "3+1": WheelArray.skew_3p1,
    }[wheels](spec)
    return AirBearingPlatform(
        AirBearingParams(
            inertia=inertia,
            mass=6.0,
            com_offset=np.array(com, dtype=float),
            wheels=arr,
            bearing_drag=drag,
            lab_field=np.array(field, dtype=float),
        )
    )


# ------------------------------------------------------------------ plain NumPy reference


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1 = a[0], a[1:]
    w2, v2 = b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def _qconj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _qexp(v: np.ndarray) -> np.ndarray:
    a = float(np.linalg.norm(v))
    if a == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * v / a])


def _qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vector of a unit quaternion (the short way)."""
    q = q if q[0] >= 0 else -q
    s = float(np.linalg.norm(q[1:]))
    if s == 0.0:
        return np.zeros(3)
    return 2.0 * math.atan2(s, q[0]) * q[1:] / s


def _rot(q: np.ndarray) -> np.ndarray:
    """R(q) with v_E = R v_B, built from quaternion products (not the plant's formula)."""
    cols = [_qmul(_qmul(q, np.concatenate([[0.0], e])), _qconj(q))[1:] for e in np.eye(3)]
    return np.column_stack(cols)


def _reference_rhs(pl: AirBearingPlatform, tau_m, dipole, tau_e):
    """ẋ from the coupled mass-matrix form of the same physics, in plain NumPy.

    [[J, A I_w], [I_w Aᵀ, I_w]] [ω̇; Ω̇] = [τ_body − ω × H; τ_m − f(Ω)],
    τ_body = M r × g_B + m × B_B + τ_e − c_b ω (the wheel reaction is inside the coupling).
    """
    p = pl.params
    w = p.wheels
    a, iw = w.axes, np.diag(w.inertias)
    n = w.n
    mass = np.block([[p.inertia, a @ iw], [iw @ a.T, iw]])
    tau_m, dipole, tau_e = (np.asarray(v, float) for v in (tau_m, dipole, tau_e))

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        q, om, sp = x[:4], x[4:7], x[7:]
        r = _rot(q / np.linalg.norm(q))
        g_b = r.T @ np.array([0.0, 0.0, -p.gravity])
        b_b = r.T @ p.lab_field
        h = p.inertia @ om + a @ (w.inertias * sp)
        tau = np.cross(p.unbalance, g_b) + np.cross(dipole, b_b) + tau_e - p.bearing_drag * om
        fric = w.viscous * sp + w.coulomb * np.tanh(sp / w.coulomb_speed)
        acc = np.linalg.solve(mass, np.concatenate([tau - np.cross(om, h), tau_m - fric]))
        qd = 0.5 * _qmul(q, np.concatenate([[0.0], om]))
        out = np.empty(7 + n)
        out[:4], out[4:] = qd, acc
        return out

    return f


def test_torque_free_tumble_matches_dop853_of_the_mass_matrix_form_over_100_s() -> None:
    pl = _platform(inertia=cubesat_platform_params().inertia, wheels="pyramid")
    x0 = pl.initial_state(
        q=[1, 0.1, 0.2, 0.3], rate=[0.3, -0.2, 0.5], wheel_speed=[100, -50, 20, 300]
    )
    t_eval = np.linspace(0.0, 100.0, 11)
    ref = solve_ivp(
        _reference_rhs(pl, np.zeros(4), np.zeros(3), np.zeros(3)),
        (0.0, 100.0),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        t_eval=t_eval,
    )
    assert ref.success
    x = x0.copy()
    e0, h0 = pl.energy(x0), pl.momentum(x0)
    for i in range(1, t_eval.size):
        x = pl.step(x, 10.0, substeps=10_000)
        y = ref.y[:, i]
        np.testing.assert_allclose(x[:4], y[:4] / np.linalg.norm(y[:4]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(x[4:7], y[4:7], rtol=0, atol=1e-9)
        np.testing.assert_allclose(x[7:], y[7:], rtol=1e-11, atol=1e-9)
        # both conserve energy and Earth-frame momentum
        assert abs(pl.energy(x) - e0) <= 1e-9 * abs(e0)
        np.testing.assert_allclose(pl.momentum(x), h0, rtol=0, atol=1e-9 * np.linalg.norm(h0))
    assert np.linalg.norm(x[4:7] - x0[4:7]) > 0.1  # it did tumble


# ------------------------------------------------------------------ the intermediate axis


def _rigid_spin(axis: int, spin: float, delta: float, t_end: float, dt: float = 0.05):
    """Spin about principal axis ``axis`` of the preset's J_s, perturbed by ``delta`` rad/s.

    The wheels start with zero *absolute* axial rate (Ω = −Aᵀω): frictionless and unpowered,
    they keep it, and the body moves as a rigid body of inertia J_s = J − A I_w Aᵀ.
    """
    pl = _platform(inertia=cubesat_platform_params().inertia)
    moments, vecs = np.linalg.eigh(pl.params.reduced_inertia)
    others = [k for k in range(3) if k != axis]
    om0 = spin * vecs[:, axis] + delta * (vecs[:, others[0]] + vecs[:, others[1]])
    x = pl.initial_state(rate=om0, wheel_speed=-pl.params.wheels.axes.T @ om0)
    n = round(t_end / dt)
    rates = np.empty((n + 1, 3))
    rates[0] = vecs.T @ om0
    e0, h0 = pl.energy(x), pl.momentum(x)
    for i in range(n):
        x = pl.step(x, dt, substeps=5)
        rates[i + 1] = vecs.T @ x[4:7]  # principal-axis components
    assert abs(pl.energy(x) - e0) <= 1e-9 * e0
    np.testing.assert_allclose(pl.momentum(x), h0, atol=1e-9 * np.linalg.norm(h0))
    return np.arange(n + 1) * dt, rates, moments


@pytest.mark.parametrize("axis", [0, 2])
def test_spin_about_the_minor_and_major_axes_stays_close(axis: int) -> None:
    _, rates, _ = _rigid_spin(axis, 0.5, 1e-4, 100.0)
    others = [k for k in range(3) if k != axis]
    assert np.max(np.abs(rates[:, others])) < 5e-4
    assert np.min(rates[:, axis]) > 0.5 - 1e-6


def test_intermediate_axis_perturbation_grows_at_the_closed_form_rate_and_the_body_flips() -> None:
    spin, delta = 0.5, 1e-4
    t, rates, (i1, i2, i3) = _rigid_spin(1, spin, delta, 120.0)
    lam = spin * math.sqrt((i2 - i1) * (i3 - i2) / (i1 * i3))
    # linear regime (|δω| < 2 % of the spin): fit a e^{λt} + b e^{−λt} with λ free
    sel = t <= 45.0
    for k in (0, 2):
        y = rates[sel, k]
        popt, _ = curve_fit(
            lambda tt, a, b, rate: a * np.exp(rate * tt) + b * np.exp(-rate * tt),
            t[sel],
            y,
            p0=(y[0] / 2, y[0] / 2, 0.05),
        )
        assert abs(popt[2]) == pytest.approx(lam, rel=1e-3)  # ± λ: the model is symmetric
    # the Dzhanibekov flip: the spin reverses, then returns
    flip = np.argmax(rates[:, 1] < 0.0)
    assert flip > 0 and np.min(rates[:, 1]) < -0.95 * spin
    # before the flip: t ≈ ln(ω / δ) / λ to within a few e-foldings' worth
    assert 0.5 * math.log(spin / delta) / lam < t[flip] < 2.0 * math.log(spin / delta) / lam


# ------------------------------------------------------------------ the gyrostat


def _gyrostat_rates(spin: float, h: float, k: int):
    """Closed form: spin ``spin`` about principal axis k of J_s with wheel momentum h along it.

    Linearising J_s ω̇ = −ω × (J_s ω + h e_k) about ω = spin e_k gives, for the two other axes
    a, b: I_a δω̇_a = −(spin (I_k − I_b) + h) δω_b, I_b δω̇_b = (spin (I_k − I_a) + h) δω_a, so
    δω̈_a = −P δω_a with P = (spin (I_k − I_a) + h)(spin (I_k − I_b) + h) / (I_a I_b):
    stable (frequency √P) for P > 0, unstable (rate √−P) for P < 0.
    """
    pl = _platform(inertia=cubesat_platform_params().inertia)
    moments, vecs = np.linalg.eigh(pl.params.reduced_inertia)
    a, b = (j for j in range(3) if j != k)
    ik, ia, ib = moments[k], moments[a], moments[b]
    p = (spin * (ik - ia) + h) * (spin * (ik - ib) + h) / (ia * ib)
    return pl, moments, vecs, p


@pytest.mark.parametrize(
    ("side", "factor", "stable"),
    [("upper", 0.5, False), ("upper", 2.0, True), ("lower", 0.5, False), ("lower", 3.0, True)],
)
def test_gyrostat_criterion_on_the_intermediate_axis(
    side: str, factor: float, stable: bool
) -> None:
    """Wheel momentum along the spin can stabilise the intermediate axis.

    With h along the spin ``s e_2`` (I_1 < I_2 < I_3), P < 0 — unstable — exactly when
    −s (I_2 − I_1) < h < s (I_3 − I_2). ``side`` "upper": h = factor · s (I_3 − I_2);
    "lower": h = −factor · s (I_2 − I_1).
    """
    spin, k = 0.5, 1
    _, moments, _, _ = _gyrostat_rates(spin, 0.0, k)
    if side == "upper":
        h = factor * spin * (moments[2] - moments[1])
    else:
        h = -factor * spin * (moments[1] - moments[0])
    pl, moments, vecs, p = _gyrostat_rates(spin, h, k)
    assert (p > 0) == stable
    e = vecs[:, k]
    om0 = spin * e
    # wheel speeds: absolute axial rates that store h e_k (A I_w (Aᵀω + Ω) = h e_k)
    a_mat, iw = pl.params.wheels.axes, pl.params.wheels.inertias
    habs = np.linalg.solve(a_mat, h * e) / iw  # orthogonal array: A invertible
    x0 = pl.initial_state(rate=om0, wheel_speed=habs - a_mat.T @ om0)
    # the analytic linearisation has ±√−P (unstable) or ±i√P (stable) among its eigenvalues
    ev = np.linalg.eigvals(pl.linearize(x0)[0])
    target = math.sqrt(-p) if p < 0 else 1j * math.sqrt(p)
    assert np.min(np.abs(ev - target)) < 1e-9 * abs(target)
    assert np.min(np.abs(ev + target)) < 1e-9 * abs(target)
    # the nonlinear response
    others = [j for j in range(3) if j != k]
    delta = 1e-5
    x = x0.copy()
    x[4:7] += delta * (vecs[:, others[0]] + vecs[:, others[1]])
    x[7:] -= a_mat.T @ (x[4:7] - om0)  # keep the absolute wheel rates (h unchanged)
    dt, n = 0.05, 1600
    perp = np.empty((n + 1, 2))
    perp[0] = vecs[:, others].T @ x[4:7]
    for i in range(n):
        x = pl.step(x, dt, substeps=5)
        perp[i + 1] = vecs[:, others].T @ x[4:7]
    t = np.arange(n + 1) * dt
    if p < 0:
        lam = math.sqrt(-p)
        sel = (t > 2.5 / lam) & (np.abs(perp[:, 0]) < 1e-3) & (np.abs(perp[:, 0]) > 0)
        assert sel.sum() > 50
        slope = np.polyfit(t[sel], np.log(np.abs(perp[sel, 0])), 1)[0]
        assert slope == pytest.approx(lam, rel=0.02)
    else:
        assert np.max(np.abs(perp)) < 50 * delta
        # frequency from the zero crossings of the first transverse rate
        s = np.sign(perp[:, 0])
        idx = np.nonzero(s[1:] != s[:-1])[0]
        tz = t[idx] - perp[idx, 0] * dt / (perp[idx + 1, 0] - perp[idx, 0])
        period = 2.0 * np.mean(np.diff(tz))
        assert 2 * math.pi / period == pytest.approx(math.sqrt(p), rel=0.01)


# ------------------------------------------------------------------ linearisation, numerically


@pytest.mark.parametrize("seed", [0, 1])
def test_delta_theta_rows_against_a_reference_turning_at_omega0(seed: int) -> None:
    """δθ(t) = log(q_ref(t)* ⊗ q(t)) with q_ref(t) = q₀ ⊗ exp(ω₀ t / 2): d/dt at t = 0."""
    rng = np.random.default_rng(seed)
    pl = cubesat_platform("pyramid")
    q0 = rng.normal(size=4)
    q0 /= np.linalg.norm(q0)
    w0 = rng.normal(scale=0.3, size=3)
    sp0 = rng.normal(scale=50, size=4)
    h, eps = 1e-4, 1e-5

    def theta_dot(dth: np.ndarray, dom: np.ndarray) -> np.ndarray:
        x = pl.initial_state(q=_qmul(q0, _qexp(dth)), rate=w0 + dom, wheel_speed=sp0)
        vals = []
        for sgn in (1.0, -1.0):
            if sgn > 0:
                y = pl.step(x, h, substeps=4)
            else:  # backwards in time: the plant steps forwards only; use the reference RHS
                f = _reference_rhs(pl, np.zeros(4), np.zeros(3), np.zeros(3))
                y = solve_ivp(f, (0.0, -h), x, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
            q_ref = _qmul(q0, _qexp(w0 * sgn * h))
            vals.append(_qlog(_qmul(_qconj(q_ref), y[:4] / np.linalg.norm(y[:4]))))
        return (vals[0] - vals[1]) / (2 * h)

    jac = np.zeros((3, 6))
    for j in range(6):
        d = np.zeros(6)
        d[j] = eps
        jac[:, j] = (theta_dot(d[:3], d[3:]) - theta_dot(-d[:3], -d[3:])) / (2 * eps)
    a_mat = pl.linearize(pl.initial_state(q=q0, rate=w0, wheel_speed=sp0))[0]
    skew_w0 = np.array([[0, -w0[2], w0[1]], [w0[2], 0, -w0[0]], [-w0[1], w0[0], 0]])
    np.testing.assert_allclose(jac[:, :3], -skew_w0, atol=1e-5)
    np.testing.assert_allclose(jac[:, 3:], np.eye(3), atol=1e-5)
    np.testing.assert_allclose(a_mat[:3, :6], jac, atol=1e-5)


@pytest.mark.parametrize("r_z", [-2e-5, 2e-5])
def test_pendulum_frequency_at_the_pendulous_equilibrium(r_z: float) -> None:
    """Diagonal J, r = (0, 0, r_z): tilts about x and y swing at √(M g |r_z| / J_s,ii).

    The free, frictionless wheels keep zero absolute spin, so the inertia that swings is
    J_ii − I_w (the wheel on that axis does not turn with the body). Below the centre
    (r_z < 0) the eigenvalues are ±i·ω_n; above it, ±ω_n (the inverted pendulum).
    """
    pl = _platform(com=(0.0, 0.0, r_z))
    mgr = 6.0 * pl.params.gravity * abs(r_z)
    ev = np.linalg.eigvals(pl.linearize(pl.initial_state())[0])
    for i in (0, 1):
        wn = math.sqrt(mgr / (J_DIAG[i] - I_W))
        target = 1j * wn if r_z < 0 else wn
        assert np.min(np.abs(ev - target)) < 1e-9 * wn
        assert np.min(np.abs(ev + target)) < 1e-9 * wn
    if r_z < 0:
        # the nonlinear swing from a 1 mrad tilt about x has that period
        x = pl.initial_state(q=_qexp(np.array([1e-3, 0.0, 0.0])))
        wn = math.sqrt(mgr / (J_DIAG[0] - I_W))
        dt, n = 0.25, 1000
        tilt = np.empty(n + 1)
        tilt[0] = 1e-3
        for i in range(n):
            x = pl.step(x, dt, substeps=5)
            tilt[i + 1] = _qlog(x[:4])[0]
        s = np.sign(tilt)
        idx = np.nonzero(s[1:] != s[:-1])[0]
        tz = (idx - tilt[idx] / (tilt[idx + 1] - tilt[idx])) * dt
        assert 2 * math.pi / (2.0 * np.mean(np.diff(tz))) == pytest.approx(wn, rel=1e-4)


# ------------------------------------------------------------------ energy balance


def test_energy_balance_with_wheel_torque_friction_drag_dipole_and_external_torque() -> None:
    """E(t) − E(0) = ∫ (τ_mᵀΩ − f(Ω)ᵀΩ − c_b |ω|² + ωᵀ(τ_e + m × B_B)) dt."""
    params = cubesat_platform_params("pyramid", com_offset=(3e-5, -2e-5, -4e-5))
    pl = AirBearingPlatform(params)
    w = params.wheels
    x = pl.initial_state(
        q=[1, 0.05, -0.1, 0.2], rate=[0.02, -0.03, 0.05], wheel_speed=[30, -40, 5, 60]
    )
    tau_m = np.array([1e-3, -5e-4, 2e-4, -1e-3])
    dip = np.array([0.1, -0.2, 0.15])
    tau_e = np.array([2e-5, -1e-5, 3e-5])
    dt, n = 2e-3, 5000  # 10 s; Simpson's rule on the power
    power = np.empty(n + 1)
    e0 = pl.energy(x)

    def pw(xx: np.ndarray) -> float:
        om, sp = xx[4:7], xx[7:]
        fric = w.viscous * sp + w.coulomb * np.tanh(sp / w.coulomb_speed)
        b_b = _rot(xx[:4]).T @ params.lab_field
        return float(
            tau_m @ sp
            - fric @ sp
            - params.bearing_drag * om @ om
            + om @ (tau_e + np.cross(dip, b_b))
        )

    power[0] = pw(x)
    for i in range(n):
        x = pl.step(x, dt, tau_m, dip, tau_e, substeps=2)
        power[i + 1] = pw(x)
    work = dt / 3.0 * (power[0] + power[-1] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum())
    de = pl.energy(x) - e0
    scale = dt * np.abs(power).sum()
    assert abs(de) > 1e-3 * abs(e0)  # something happened
    assert abs(de - work) <= 1e-11 * scale  # measured 5e-15


# ------------------------------------------------------------------ drive limits and arrays


def test_wheel_torque_limits_against_hand_calculations() -> None:
    spec = WheelSpec(
        inertia=I_W,
        torque_limit=4e-3,
        speed_limit=628.0,
        torque_constant=6.7e-3,
        current_limit=0.6,
        resistance=4.0,
        voltage=5.0,
    )
    pl = _platform(spec=spec)

    def one(cmd: float, speed: float) -> float:
        return float(pl.wheel_torque([cmd, 0, 0], [speed, 0, 0])[0])

    assert one(1e-2, 0.0) == pytest.approx(4e-3, rel=1e-14)  # torque limit (i = 0.597 A)
    assert one(-1e-2, 0.0) == pytest.approx(-4e-3, rel=1e-14)
    # back-EMF: at 600 rad/s the supply pushes (5 − 6.7e-3·600) / 4 = 0.245 A
    assert one(3e-3, 600.0) == pytest.approx(6.7e-3 * (5 - 6.7e-3 * 600) / 4, rel=1e-12)
    assert one(-3e-3, 600.0) == pytest.approx(-3e-3, rel=1e-12)  # braking is not limited
    assert one(-3e-3, -600.0) == pytest.approx(-6.7e-3 * (5 - 6.7e-3 * 600) / 4, rel=1e-12)
    # speed cut at 628 rad/s: torque that speeds it up is cut, braking stays
    assert one(1e-3, 630.0) == 0.0
    assert one(-1e-3, 630.0) == pytest.approx(-1e-3, rel=1e-12)
    assert one(-1e-3, -630.0) == 0.0
    # current limit below the torque limit: k_t = 5e-3 N·m/A, i_max 0.6 A → 3 mN·m
    spec2 = WheelSpec(
        inertia=I_W, torque_limit=4e-3, speed_limit=628.0, torque_constant=5e-3, current_limit=0.6
    )
    pl2 = _platform(spec=spec2)
    assert pl2.wheel_torque([1e-2, 0, 0], [0, 0, 0])[0] == pytest.approx(3e-3, rel=1e-12)
    # k_t = 0: the torque limit and the speed cut only
    pl3 = _platform()
    np.testing.assert_allclose(
        pl3.wheel_torque([5e-3, -1e-3, 1e-3], [1e3, 1e3, -1e3]), [0, -1e-3, 1e-3]
    )


def test_pyramid_momentum_envelope_is_equal_on_the_body_axes() -> None:
    """Pyramid at elevation β: along z 4 h sin β, along x or y 2√2 h cos β.

    Equal at tan β = 1/√2, the default elevation, where both are 4 h / √3.
    """
    arr = WheelArray.pyramid(cubesat_wheel())
    hw = cubesat_wheel().momentum_limit
    for e in np.eye(3):
        assert arr.momentum_envelope(e) == pytest.approx(4 * hw / math.sqrt(3.0), rel=1e-9)
    beta = 0.3
    arr2 = WheelArray.pyramid(cubesat_wheel(), elevation=beta)
    assert arr2.momentum_envelope([0, 0, 1]) == pytest.approx(4 * hw * math.sin(beta), rel=1e-9)
    assert arr2.momentum_envelope([1, 0, 0]) == pytest.approx(
        2 * math.sqrt(2) * hw * math.cos(beta), rel=1e-9
    )


@pytest.mark.parametrize("geometry", ["pyramid", "3+1", "orthogonal"])
def test_distribute_is_the_minimum_norm_solution(geometry: str) -> None:
    rng = np.random.default_rng(7)
    arr = cubesat_platform_params(geometry).wheels
    for _ in range(5):
        tb = rng.normal(scale=1e-3, size=3)
        tm = arr.distribute(tb)
        np.testing.assert_allclose(-arr.axes @ tm, tb, atol=1e-17)  # body torque −A τ_m
        ref = lstsq(arr.axes, -tb)[0]  # scipy's minimum-norm least squares
        np.testing.assert_allclose(tm, ref, rtol=1e-10, atol=1e-17)
        ns = arr.null_space()
        assert ns.shape == (arr.n, arr.n - 3)
        if arr.n > 3:
            np.testing.assert_allclose(arr.axes @ ns, 0.0, atol=1e-14)
            np.testing.assert_allclose(ns.T @ tm, 0.0, atol=1e-17)  # no null-space part
            alt = tm + 1e-4 * ns[:, 0]
            np.testing.assert_allclose(-arr.axes @ alt, tb, atol=1e-16)
            assert np.linalg.norm(alt) > np.linalg.norm(tm)


def test_torque_envelope_of_the_orthogonal_array_along_the_diagonal() -> None:
    arr = WheelArray.orthogonal(cubesat_wheel())
    assert arr.torque_envelope([1, 1, 1]) == pytest.approx(math.sqrt(3.0) * 4e-3, rel=1e-9)
    assert arr.torque_envelope([1, 0, 0]) == pytest.approx(4e-3, rel=1e-9)
    # 3+1: along the skew wheel the three plus the fourth: √3 τ + τ
    skew = WheelArray.skew_3p1(cubesat_wheel())
    assert skew.torque_envelope([1, 1, 1]) == pytest.approx((math.sqrt(3.0) + 1) * 4e-3, rel=1e-9)


# ------------------------------------------------------------------ parameter checks


def test_bad_parameters_and_inputs_raise_clear_errors() -> None:
    p = cubesat_platform_params()
    arr = p.wheels
    good = {"inertia": p.inertia, "mass": 6.0, "com_offset": [0, 0, 0], "wheels": arr}

    def make(**kw):  # noqa: ANN003, ANN202
        return AirBearingParams(**{**good, **kw})

    with pytest.raises(ParameterError, match="symmetric"):
        make(inertia=p.inertia + np.triu(np.full((3, 3), 0.01), 1))
    with pytest.raises(ParameterError, match="shape"):
        make(inertia=np.eye(2))
    with pytest.raises(ParameterError, match="NaN"):
        make(inertia=[0.1, np.nan, 0.1])
    with pytest.raises(ParameterError, match="NaN"):
        make(com_offset=[0, np.nan, 0])
    with pytest.raises(ParameterError, match="shape"):
        make(com_offset=[0, 0])
    with pytest.raises(ParameterError, match="in T"):
        make(lab_field=[0, 20.0, -44.0])  # µT given as T
    with pytest.raises(ParameterError, match="mass"):
        make(mass=-1.0)
    with pytest.raises(ParameterError, match="mass"):
        make(mass=float("nan"))
    with pytest.raises(ParameterError, match="WheelArray"):
        make(wheels=cubesat_wheel())
    with pytest.raises(ParameterError, match="include the wheels"):
        make(inertia=[1e-5, 1e-5, 1e-5])
    with pytest.raises(ParameterError, match="bearing_drag"):
        make(bearing_drag=-1.0)
    with pytest.raises(ParameterError, match="not a reaction wheel"):
        WheelSpec(inertia=50.0, torque_limit=1.0, speed_limit=1.0)
    with pytest.raises(ParameterError, match="torque_limit"):
        WheelSpec(inertia=1e-5, torque_limit=0.0, speed_limit=1.0)
    with pytest.raises(ParameterError, match="zero vector"):
        WheelArray(np.zeros((3, 3)), cubesat_wheel())
    with pytest.raises(ParameterError, match="elevation"):
        WheelArray.pyramid(cubesat_wheel(), elevation=2.0)
    with pytest.raises(ParameterError, match="fewer than 3"):
        WheelArray(np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), cubesat_wheel()).distribute(
            [0, 0, 1e-3]
        )
    pl = cubesat_platform()
    x = pl.initial_state()
    with pytest.raises(InputShapeError, match="shape"):
        pl.dynamics(x[:-1])
    with pytest.raises(NonFiniteInputError):
        pl.dynamics(np.where(np.arange(x.size) == 5, np.nan, x))
    with pytest.raises(InputShapeError, match="unit norm"):
        pl.dynamics(np.concatenate([[2.0, 0, 0, 0], x[4:]]))
    with pytest.raises(InputShapeError, match="tau_m"):
        pl.dynamics(x, tau_m=[1e-3, 0.0])
    with pytest.raises(NonFiniteInputError, match="dipole"):
        pl.dynamics(x, dipole=[np.inf, 0, 0])
    with pytest.raises(ParameterError, match="dt"):
        pl.step(x, 0.0)
    with pytest.raises(ValueError, match="frame"):
        pl.momentum(x, frame="inertial")
