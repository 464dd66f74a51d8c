"""Tests for poise.sensors.disturbances against closed forms and independent references."""

from __future__ import annotations

import numpy as np
import pytest

from poise.conventions import GRAVITY
from poise.rotation import quat_rotate
from poise.sensors import specific_force_at
from poise.sensors.disturbances import (
    aliased_frequency,
    body_magnet_offset,
    dipole_field,
    distorted_body_field,
    earth_dipole_field,
    gradient_field,
    pendulum_motion,
    presence_window,
    random_gradient,
    sample_and_hold,
    tap_pulse,
    tap_signal,
    vibration_signal,
)

MU0 = 4e-7 * np.pi  # T·m/A


def _potential_field(m: np.ndarray, r: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """B = −μ0 ∇ψ with ψ = m·r / (4π r³), by central differences, in µT (independent ref)."""

    def psi(x: np.ndarray) -> float:
        return float(m @ x / (4 * np.pi * np.linalg.norm(x) ** 3))

    grad = np.array([(psi(r + h * e) - psi(r - h * e)) / (2 * h) for e in np.eye(3)])
    return -MU0 * grad * 1e6


def test_dipole_on_axis_and_equator() -> None:
    m, r = 0.01, 0.02  # A·m², m
    k = MU0 / (4 * np.pi) / r**3 * 1e6  # µT per A·m²
    np.testing.assert_allclose(dipole_field([0, 0, m], [0, 0, r]), [0, 0, 2 * k * m], rtol=1e-12)
    np.testing.assert_allclose(dipole_field([0, 0, m], [r, 0, 0]), [0, 0, -k * m], rtol=1e-12)
    assert 2 * k * m == pytest.approx(250.0)  # 10 mA·m² at 2 cm: hundreds of µT


def test_dipole_against_closed_form_and_potential() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        m, r = rng.normal(size=3), rng.normal(size=3) * 0.1
        d = np.linalg.norm(r)
        rh = r / d
        closed = MU0 / (4 * np.pi * d**3) * (3 * (m @ rh) * rh - m) * 1e6
        np.testing.assert_allclose(dipole_field(m, r), closed, rtol=1e-12)
        np.testing.assert_allclose(dipole_field(m, r), _potential_field(m, r), rtol=1e-5)
    batch = rng.normal(size=(5, 3))
    np.testing.assert_allclose(
        dipole_field([1.0, 2, 3], batch), [dipole_field([1.0, 2, 3], b) for b in batch]
    )


def test_earth_dipole_decays_as_inverse_cube() -> None:
    m, where = np.array([0.3, -1.0, 0.5]), np.array([0.2, 0.1, 0.0])
    u = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    dist = np.array([0.05, 0.1, 0.2, 0.5])
    b = earth_dipole_field(m, where, where + dist[:, None] * u)
    np.testing.assert_allclose(b * (dist**3)[:, None], np.tile(b[0] * 0.05**3, (4, 1)))


def test_body_fixed_offset_is_constant_in_the_body_frame() -> None:
    rng = np.random.default_rng(0)
    hard = body_magnet_offset([0.0, 0.005, 0.0], [1.0, 0.0, 0.0], 0.02)
    np.testing.assert_allclose(hard, dipole_field([0, 0.005, 0], [0.02, 0, 0]))
    earth = np.array([0.0, 20.0, -45.0])
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    b_body = quat_rotate(np.array([q[:, 0], -q[:, 1], -q[:, 2], -q[:, 3]]).T, earth)
    out = distorted_body_field(b_body, hard, np.zeros((3, 3)))
    np.testing.assert_allclose(out - b_body, np.tile(hard, (50, 1)), atol=1e-12)
    s = np.diag([0.05, -0.02, 0.01])
    w = np.linspace(0, 1, 50)
    out = distorted_body_field(b_body, hard, s, w)
    np.testing.assert_allclose(out, b_body + w[:, None] * (b_body @ s.T + hard), atol=1e-12)


def test_presence_window_ramps() -> None:
    t = np.linspace(0, 10, 1001)
    w = presence_window(t, [(3.0, 6.0)], ramp_s=0.5)
    assert w[t < 2.5].max() == 0 and w[t > 6.5].max() == 0
    assert np.all(w[(t >= 3.0) & (t <= 6.0)] == 1.0)
    assert np.all(np.diff(w[(t > 2.5) & (t < 3.0)]) > 0)


def test_gradient_field_is_curl_and_divergence_free() -> None:
    rng = np.random.default_rng(1)
    g = random_gradient(rng, 4.0)
    assert np.abs(np.linalg.eigvalsh(g)).max() == pytest.approx(4.0)
    np.testing.assert_allclose(g, g.T)
    assert np.trace(g) == pytest.approx(0.0, abs=1e-12)
    b0 = np.array([0.0, 20.0, -45.0])
    p = rng.uniform(-0.5, 0.5, (10, 3))
    np.testing.assert_allclose(gradient_field(p, b0, g), b0 + p @ g.T)
    np.testing.assert_allclose(random_gradient(np.random.default_rng(1), 4.0), g)
    with pytest.raises(ValueError, match="symmetric and traceless"):
        gradient_field(p, b0, np.diag([1.0, 1.0, 1.0]))


def test_tap_peak_duration_and_zero_net_velocity() -> None:
    t = np.arange(0, 0.05, 1e-6)
    p = tap_pulse(t - 0.01, 0.004)
    assert p.max() == pytest.approx(1.0, abs=1e-6)
    assert t[np.argmax(p)] == pytest.approx(0.012, abs=2e-6)
    main = t[p > 0]
    assert main[0] == pytest.approx(0.01, abs=2e-6) and main[-1] == pytest.approx(0.014, abs=2e-6)
    assert np.abs(p[(t < 0.01) | (t >= 0.022)]).max() < 1e-6
    assert np.trapezoid(p, t) == pytest.approx(0.0, abs=1e-8)
    s = tap_signal(t, [0.01], [5 * GRAVITY], [0.004], [[0, 0, -2.0]])
    assert s[:, 2].min() == pytest.approx(-5 * GRAVITY, rel=1e-6)
    np.testing.assert_allclose(s[:, :2], 0.0)


def test_vibration_aliases_at_the_sample_rate() -> None:
    fs, f = 100.0, 173.0
    assert aliased_frequency(f, fs) == pytest.approx(27.0)
    assert aliased_frequency(200.0, fs) == pytest.approx(0.0)
    assert aliased_frequency(240.0, 285.7) == pytest.approx(45.7)
    t = np.arange(4000) / fs
    x = vibration_signal(t, f, [3.0, 3.0, 0.5])
    spec = np.abs(np.fft.rfft(x[:, 0]))
    freqs = np.fft.rfftfreq(len(t), 1 / fs)
    assert freqs[np.argmax(spec)] == pytest.approx(27.0, abs=fs / len(t))
    np.testing.assert_allclose(np.hypot(x[:, 0], x[:, 1]), 3.0)  # a rotating force
    on = (t > 10).astype(float)
    assert np.all(vibration_signal(t, f, [1.0, 1, 1], on=on)[t <= 10] == 0)


def test_sample_and_hold() -> None:
    x = np.arange(10.0)[:, None] * [1.0, 2.0]
    y = sample_and_hold(x, 4, 1)
    np.testing.assert_array_equal(y[:, 0], [0, 1, 1, 1, 1, 5, 5, 5, 5, 9])
    np.testing.assert_array_equal(sample_and_hold(x, 1), x)


@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_pendulum_specific_force_closed_form(damping: float) -> None:
    length, amp = 0.6, np.deg2rad(60.0)
    q_mount = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    m, lever, th = pendulum_motion(
        length, amp, 6.0, 400.0, damping=damping, q_mount=q_mount, azimuth=0.7
    )
    assert th[0] == pytest.approx(amp) and np.linalg.norm(lever) == pytest.approx(length)
    w = np.linalg.norm(m.gyr, axis=1)
    f = specific_force_at(m, lever)
    rod = -lever / length  # towards the pivot, sensor axes
    axis = m.gyr[10] / np.linalg.norm(m.gyr[10])
    axis *= np.sign(m.gyr[10] @ axis * (th[11] - th[9]))  # the axis about which θ turns
    tang = np.cross(axis, rod)
    dth = m.gyr @ axis
    ddth = m.gyr_dot @ axis
    np.testing.assert_allclose(w, np.abs(dth), atol=1e-12)
    np.testing.assert_allclose(f @ rod, GRAVITY * np.cos(th) + length * dth**2, atol=1e-9)
    along = f @ tang
    np.testing.assert_allclose(
        np.abs(along), np.abs(length * ddth + GRAVITY * np.sin(th)), atol=1e-9
    )
    np.testing.assert_allclose(np.abs(along), damping * length * np.abs(dth), atol=1e-8)
    np.testing.assert_allclose(f @ axis, 0.0, atol=1e-9)
    # θ̇ is the derivative of θ, and the free swing keeps its energy
    np.testing.assert_allclose(np.gradient(th, m.t)[5:-5], dth[5:-5], atol=2e-3)
    if damping == 0:
        energy = 0.5 * length * dth**2 - GRAVITY * np.cos(th)
        np.testing.assert_allclose(energy, -GRAVITY * np.cos(amp), atol=1e-9)
    # at θ = 0 the swing axis is horizontal and the rod vertical
    up = quat_rotate(m.q[0], rod)
    assert np.degrees(np.arccos(up[2])) == pytest.approx(60.0)


def test_pendulum_is_reproducible_and_checked() -> None:
    a = pendulum_motion(0.5, 1.0, 2.0, 100.0, damping=0.1)[0]
    b = pendulum_motion(0.5, 1.0, 2.0, 100.0, damping=0.1)[0]
    np.testing.assert_array_equal(a.q, b.q)
    with pytest.raises(ValueError, match="length"):
        pendulum_motion(-0.5, 1.0, 2.0, 100.0)
    with pytest.raises(ValueError, match="amplitude"):
        pendulum_motion(0.5, 4.0, 2.0, 100.0)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: dipole_field([0, 0, 1], [0, 0, 0]), "non-zero"),
        (lambda: dipole_field([0, 0, np.nan], [0, 0, 1]), "moment must be finite"),
        (lambda: dipole_field([0, 0, 1], [0, np.nan, 1]), "offset must be finite"),
        (lambda: body_magnet_offset([0, 0, 1e-3], [1, 0, 0], -0.01), "distance"),
        (lambda: body_magnet_offset([0, 0, 1e-3], [1, 0, 0], np.nan), "distance"),
        (lambda: earth_dipole_field([0, 0, 1], [0, 0, 0], [[0, 0, 0.0]]), "non-zero"),
        (lambda: tap_pulse([0.0], -1e-3), "width"),
        (lambda: tap_signal([0.0], [0.0], [-1.0], [1e-3], [[0, 0, 1]]), "peaks"),
        (lambda: vibration_signal([0.0], -5.0, [1, 1, 1]), "frequency_hz"),
        (lambda: aliased_frequency(100.0, 0.0), "rate_hz"),
        (lambda: presence_window([0.0], [(2.0, 1.0)]), "start < stop"),
        (lambda: distorted_body_field([[1.0, 0, 0]], [0, 0, 0], np.eye(3), 2.0), "presence"),
        (lambda: sample_and_hold(np.zeros((5, 3)), 0), "hold"),
        (lambda: random_gradient(np.random.default_rng(0), -1.0), "magnitude"),
    ],
)
def test_bad_input_raises_value_error(call, match: str) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=match):
        call()
