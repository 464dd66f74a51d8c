"""Tests for poise.fusion.synthetic: a short suite (6 s per trial), truth, scoring, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from poise.conventions import GRAVITY
from poise.fusion.estimators import FilterEstimator
from poise.fusion.metrics import broad_rmse
from poise.fusion.synthetic import (
    CATEGORIES,
    SyntheticTrial,
    align_heading,
    build_suite,
    default_estimators,
    make_trial,
    run_synthetic,
    score_trial,
)
from poise.io.broad import BroadTrial
from poise.rotation import integrate_quaternion, quat_multiply, quat_rotate_inverse

QUICK = 6.0  # s per trial


@pytest.fixture(scope="module")
def suite() -> list[SyntheticTrial]:
    return build_suite(0, duration_s=QUICK)


@pytest.fixture(scope="module")
def matched() -> list[SyntheticTrial]:
    return build_suite(1, duration_s=QUICK, variant="matched")


def test_every_category_builds_a_broad_trial(suite: list[SyntheticTrial]) -> None:
    assert [t.category for t in suite] == list(CATEGORIES)
    for t in suite:
        assert isinstance(t, BroadTrial) and t.name == f"{t.category}-s0"
        n = len(t)
        assert n >= QUICK * t.rate_hz * 0.6 and 100 <= t.rate_hz <= 286
        for a in (t.gyr, t.acc, t.mag):
            assert a.shape == (n, 3) and np.all(np.isfinite(a))
        np.testing.assert_allclose(np.linalg.norm(t.quat_ref, axis=1), 1.0, atol=1e-9)
        assert t.movement.dtype == bool and 0.5 < t.movement.mean() < 1.0
        assert not t.movement[0]
        assert t.meta["disturbed"].shape == (n,) and t.meta["disturbed"].any()
        sensor = t.meta["sensor"]
        assert sensor["variant"] == "consumer"
        for k in ("gyr", "acc", "mag"):
            dens = np.asarray(sensor[k]["noise_density"])
            np.testing.assert_allclose(sensor[k]["sigma_per_sample"], dens * np.sqrt(t.rate_hz))
            assert np.all(dens > 0)


def test_seeded_reproducibility() -> None:
    a, b = make_trial("tapping", 4, duration_s=QUICK), make_trial("tapping", 4, duration_s=QUICK)
    for f in ("gyr", "acc", "mag", "quat_ref", "movement"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    c = make_trial("tapping", 5, duration_s=QUICK)
    assert len(c) != len(a) or not np.array_equal(c.acc, a.acc)
    p, s = (make_trial(k, 2, duration_s=QUICK) for k in ("pendulum", "pendulum_stale"))
    np.testing.assert_array_equal(p.quat_ref, s.quat_ref)
    for a, hold in ((s.gyr, 4), (s.acc, 8)):  # sample-and-hold: 20 ms and 40 ms at 200 Hz
        changes = np.flatnonzero(np.any(np.diff(a, axis=0) != 0, axis=1))
        assert len(changes) > 10 and np.all(np.diff(changes) % hold == 0)


def test_readings_agree_with_the_truth_at_the_initial_rest(matched: list[SyntheticTrial]) -> None:
    """Frames: at rest acc ≈ Rᵀ(0, 0, g) and mag ≈ Rᵀ B_E (matched noise, no acc/mag bias)."""
    from poise.fusion._synthetic_trials import EARTH_FIELD

    for t in matched:
        k = slice(0, int(0.5 * t.rate_hz))
        q = t.quat_ref[k]
        acc = quat_rotate_inverse(q, np.array([0.0, 0.0, GRAVITY]))
        np.testing.assert_allclose(t.acc[k].mean(0), acc.mean(0), atol=0.03, err_msg=t.name)
        if t.category not in ("room_magnet", "office_field"):  # position-dependent fields
            mag = quat_rotate_inverse(q, EARTH_FIELD)
            np.testing.assert_allclose(t.mag[k].mean(0), mag.mean(0), atol=0.3, err_msg=t.name)
        bias = np.asarray(t.meta["sensor"]["gyr"]["bias"])
        np.testing.assert_allclose(t.gyr[k].mean(0), bias, atol=0.01, err_msg=t.name)


@pytest.mark.parametrize("category", ["rest", "attached_magnet", "pendulum", "tapping"])
def test_gyro_integrates_to_the_truth(category: str) -> None:
    t = make_trial(category, 1, duration_s=QUICK, variant="matched")
    """Sample k is the rate over the step ending at k: q[k] = q[k-1] ⊗ exp(ω[k] T) up to noise."""
    w = t.gyr - np.asarray(t.meta["sensor"]["gyr"]["bias"])
    q = integrate_quaternion(w[1:], t.dt, t.quat_ref[0])
    err = broad_rmse(q, t.quat_ref[1:])
    assert err.total_rmse_deg < 0.3, err


def test_gyro_sample_is_the_interval_rate_exactly() -> None:
    """Noise-free: the exact step of the interval rate reproduces the truth to rounding."""
    from poise.fusion._synthetic_path import Path as MotionPath
    from poise.fusion._synthetic_path import start_pose, wander
    from poise.fusion._synthetic_trials import interval_rate

    rng = np.random.default_rng(3)
    path = MotionPath(100.0, start_pose(rng))
    path.rest(0.5)
    wander(path, rng, 4.0)
    motion, _ = path.build()
    w = interval_rate(motion)
    q = integrate_quaternion(w[1:], 0.01, motion.q[0], method="exact")
    sign = np.sign(np.sum(q * motion.q[1:], axis=1))[:, None]
    np.testing.assert_allclose(q * sign, motion.q[1:], rtol=0, atol=1e-12)
    # the instantaneous rate leads the truth by T/2 in a turn: what the interval rate removes
    lead = broad_rmse(integrate_quaternion(motion.gyr[1:], 0.01, motion.q[0]), motion.q[1:])
    assert lead.total_rmse_deg > 0.05


def test_attached_magnet_offset_is_body_fixed() -> None:
    from poise.fusion._synthetic_trials import EARTH_FIELD

    t = make_trial("attached_magnet", 3, duration_s=20.0, variant="matched")
    hard = np.asarray(t.meta["hard_iron_uT"])
    soft = np.asarray(t.meta["soft_iron"])
    b = quat_rotate_inverse(t.quat_ref, EARTH_FIELD)
    on0, on1 = t.meta["present_s"]
    tt = np.arange(len(t)) * t.dt
    inside, before = (tt > on0) & (tt < on1), tt < on0 - 0.5
    resid = t.mag - b - b @ soft.T * inside[:, None]
    sigma = np.asarray(t.meta["sensor"]["mag"]["sigma_per_sample"])
    np.testing.assert_allclose(resid[inside].mean(0), hard, atol=4 * sigma.max() / 10)
    np.testing.assert_allclose(resid[inside].std(0), sigma, rtol=0.15)
    np.testing.assert_allclose(resid[before].mean(0), 0.0, atol=0.5)
    assert 1.0 < np.linalg.norm(hard) < 5000.0 and 0.01 <= t.meta["distance_m"] <= 0.05


def test_disturbances_are_there(suite: list[SyntheticTrial]) -> None:
    by = {t.category: t for t in suite}
    acc_norm = np.linalg.norm(by["tapping"].acc, axis=1)
    assert acc_norm.max() > 2 * GRAVITY
    assert np.degrees(np.abs(make_trial("fast_rotation", 0).gyr).max()) > 600
    assert 150 <= by["vibration"].meta["frequency_hz"] <= 250
    assert by["room_magnet"].meta["max_disturbance_uT"] > 5.0
    assert by["pendulum"].meta["length_m"] >= 0.3


def test_align_heading_removes_a_constant_yaw(suite: list[SyntheticTrial]) -> None:
    t = suite[6]
    yaw = np.array([np.cos(0.3), 0, 0, np.sin(0.3)])
    q = quat_multiply(np.broadcast_to(yaw, t.quat_ref.shape), t.quat_ref)
    assert broad_rmse(q, t.quat_ref).heading_rmse_deg == pytest.approx(np.degrees(0.6))
    al = align_heading(q, t.quat_ref, t.movement)
    assert broad_rmse(al, t.quat_ref).total_rmse_deg < 1e-6


def test_poise_filters_score_finite_and_small_when_undisturbed(
    suite: list[SyntheticTrial],
) -> None:
    ests = default_estimators(("mekf", "complementary"), peers=(), dims=(9, 6))
    assert [e.label for e in ests] == ["mekf", "complementary", "mekf-6d", "complementary-6d"]
    res = run_synthetic(ests, seeds=[0], duration_s=QUICK)
    assert len(res.bench.scores) == len(ests) * len(CATEGORIES)
    assert all(s.error is None for s in res.bench.scores)
    means = res.category_means()
    for c in CATEGORIES:
        for lab in res.labels:
            assert all(np.isfinite(v) for v in means[c][lab].values()), (c, lab)
    assert means["rest"]["mekf"]["total_rmse_deg"] < 3.0
    assert means["rest"]["mekf-6d"]["inclination_rmse_deg"] < 2.0
    assert means["rest"]["complementary"]["total_rmse_deg"] < 5.0
    text = res.table()
    assert all(c in text for c in CATEGORIES)
    d = res.as_dict()
    assert set(d["category_means"]) == set(CATEGORIES) and d["seeds"] == [0]


def test_vqf_if_installed(suite: list[SyntheticTrial]) -> None:
    pytest.importorskip("vqf")
    ests = default_estimators((), ("vqf",), dims=(9, 6))
    res = run_synthetic(
        [FilterEstimator("mekf"), *ests],
        seeds=[0],
        duration_s=QUICK,
        categories=["rest", "attached_magnet"],
    )
    means, ratios = res.category_means(), res.ratios()
    assert means["rest"]["vqf"]["total_rmse_deg"] < 3.0
    assert ratios["rest"]["vqf"] == 1.0 and np.isfinite(ratios["rest"]["mekf"])
    assert "mekf" in ratios["attached_magnet"]


def test_failing_estimator_is_recorded(suite: list[SyntheticTrial]) -> None:
    class Broken(FilterEstimator):
        def estimate(self, gyr, acc, mag, dt):  # noqa: ANN001, ANN202
            raise RuntimeError("boom")

    s = score_trial(Broken("complementary"), suite[0])
    assert s.error == "RuntimeError: boom" and np.isnan(s.total_rmse_deg)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"category": "spinning"}, "unknown category 'spinning'"),
        ({"category": "rest", "variant": "ideal"}, "unknown noise variant 'ideal'"),
        ({"category": "rest", "seed": -1}, "seed"),
        ({"category": "rest", "duration_s": float("nan")}, "duration_s"),
        ({"category": "rest", "duration_s": 1.0}, "duration_s"),
    ],
)
def test_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_trial(**kwargs)


def test_runner_checks() -> None:
    est = [FilterEstimator("complementary")]
    with pytest.raises(ValueError, match="unique"):
        run_synthetic(est * 2, seeds=[0], duration_s=QUICK)
    with pytest.raises(ValueError, match="unknown category"):
        run_synthetic(est, categories=["nope"], duration_s=QUICK)
    with pytest.raises(ValueError, match="dims"):
        default_estimators(dims=(3,))


def test_cli_bench_synthetic(tmp_path: Path) -> None:
    from poise.cli import main

    js = tmp_path / "s.json"
    args = [
        "bench",
        "synthetic",
        "--duration",
        "5",
        "--seeds",
        "1",
        "--categories",
        "rest,vibration",
        "--filters",
        "complementary",
        "--dims",
        "9",
        "--json",
        str(js),
    ]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert "rest" in r.stdout and "vibration" in r.stdout and "complementary" in r.stdout
    d = json.loads(js.read_text())
    assert d["categories"] == ["rest", "vibration"] and d["duration_s"] == 5.0
    bad = CliRunner().invoke(main, ["bench", "synthetic", "--categories", "nope"])
    assert bad.exit_code != 0 and "unknown category nope" in bad.output


def test_mekf_rides_through_a_board_magnet_and_a_swinging_start() -> None:
    """Regression pins of two issue-8 findings on seeded trials (exact truth).

    A magnet on the board (rejection, no calibration) costs the MEKF little while VQF's
    heading follows the disturbed field; a filter started mid-swing recovers its tilt after the
    initial averaging phase."""
    pytest.importorskip("vqf")
    from poise.fusion.estimators import peer_estimators

    ests = [FilterEstimator("mekf"), *peer_estimators(["vqf"])]
    res = run_synthetic(ests, seeds=[0, 1], duration_s=60.0, categories=["attached_magnet"])
    m = res.category_means()["attached_magnet"]
    assert m["mekf"]["total_rmse_deg"] < 0.5 * m["vqf"]["total_rmse_deg"]
    t = make_trial("pendulum", 3, duration_s=30.0)
    k0 = int(np.argmax(t.movement))
    from poise.fusion.mekf import Mekf
    from poise.fusion.metrics import error_angles

    q = Mekf(dt=t.dt).run(t.gyr[k0:], t.acc[k0:], t.mag[k0:]).quat
    inc = np.degrees(np.abs(error_angles(q, t.quat_ref[k0:])[2]))
    assert np.nanmax(inc[int(5.0 / t.dt) :]) < 5.0
