"""Monte Carlo studies: seeded draws, chunking/Dask independence, statistics, worst-case re-run."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from scipy.stats import binomtest, norm

from poise.plants.base import ParameterError
from poise.sim import study_stats as S
from poise.sim.compiled import trajectory_metrics
from poise.sim.studies import (
    MISMATCH_FACTORS,
    Arm,
    Mismatch,
    StudySpec,
    draw_factors,
    estimator_study,
    pid_vs_lqr,
    pid_vs_lqr_spec,
    run_params,
    run_study,
)
from poise.sim.twin import DigitalTwin, recovery

SHORT = {"duration": 1.5}


def test_draws_are_within_bounds_and_depend_only_on_seed_and_index() -> None:
    mm = Mismatch(0.2)
    f, seeds = draw_factors(mm, 7, np.arange(400))
    assert f.shape == (400, len(MISMATCH_FACTORS)) and seeds.shape == (400,)
    assert np.all(f >= 0.8) and np.all(f <= 1.2)
    assert f.min() < 0.81 and f.max() > 1.19  # the whole range is used
    f2, s2 = draw_factors(mm, 7, [399, 3])
    np.testing.assert_array_equal(f2, f[[399, 3]])
    np.testing.assert_array_equal(s2, seeds[[399, 3]])
    f3, s3 = draw_factors(Mismatch(0.1), 7, np.arange(400))  # common random numbers
    np.testing.assert_allclose(f3 - 1, 0.5 * (f - 1), atol=1e-15)
    np.testing.assert_array_equal(s3, seeds)
    fn, _ = draw_factors(Mismatch(0.2, "normal"), 7, np.arange(400))
    assert np.all(np.abs(fn - 1) <= 0.2 + 1e-12)
    fo, _ = draw_factors(Mismatch(0.2, factors=("imu_d1",)), 7, np.arange(10))
    j = MISMATCH_FACTORS.index("imu_d1")
    assert np.all(np.delete(fo, j, axis=1) == 1.0) and not np.all(fo[:, j] == 1.0)


def test_run_params_scale_the_true_plant() -> None:
    tw = DigitalTwin()
    f = np.ones(len(MISMATCH_FACTORS))
    f[MISMATCH_FACTORS.index("body_mass")] = 1.2
    f[MISMATCH_FACTORS.index("motor_constant")] = 0.8
    f[MISMATCH_FACTORS.index("imu_d2")] = 1.1
    rp = run_params(tw, f)
    p = tw.preset.params
    assert rp.plant.body_mass == pytest.approx(1.2 * p.body_mass)
    assert rp.plant.body_inertia == pytest.approx(1.2 * p.body_inertia)
    assert rp.plant.motor.torque_constant == pytest.approx(0.8 * p.motor.torque_constant)
    assert rp.plant.motor.k_e == pytest.approx(0.8 * p.motor.k_e)
    assert rp.imu_arms == pytest.approx((tw.sensor_spec.d1, 1.1 * tw.sensor_spec.d2))
    f[MISMATCH_FACTORS.index("body_inertia")] = 0.1  # clipped at the parallel-axis bound
    rp = run_params(tw, f)
    assert rp.plant.body_inertia == pytest.approx(rp.plant.body_mass * p.body_com_distance**2)


def test_bad_specs_are_refused_with_a_clear_message() -> None:
    with pytest.raises(ParameterError, match="fraction"):
        Mismatch(1.5)
    with pytest.raises(ParameterError, match="unknown mismatch factor"):
        Mismatch(0.2, factors=("mass",))
    with pytest.raises(ParameterError, match="distribution"):
        Mismatch(0.2, "cauchy")
    with pytest.raises(ParameterError, match="n_draws"):
        pid_vs_lqr_spec(0)
    with pytest.raises(ParameterError, match="controller"):
        StudySpec("x", (Arm("a", "pd"),), (recovery(3.0),), 4)
    with pytest.raises(ParameterError, match="unique"):
        StudySpec("x", (Arm("a"), Arm("a")), (recovery(3.0),), 4)
    with pytest.raises(ParameterError, match="chunk"):
        run_study(pid_vs_lqr_spec(4), chunk=0)


def test_results_do_not_depend_on_chunking_and_the_worst_case_reruns() -> None:
    spec = pid_vs_lqr_spec(24, seed=3, tilt_deg=5.0, **SHORT)
    a = run_study(spec, chunk=24)
    calls: list[tuple[int, int]] = []
    b = run_study(spec, chunk=5, progress=lambda d, t: calls.append((d, t)))
    np.testing.assert_array_equal(a.metrics, b.metrics)
    assert calls[-1] == (96, 96) and len(calls) == 2 * 2 * 5
    # a sub-study on fewer draws gives the same first draws
    c = run_study(pid_vs_lqr_spec(10, seed=3, tilt_deg=5.0, **SHORT), chunk=3)
    np.testing.assert_array_equal(c.metrics, a.metrics[:, :, :10])
    for arm in ("PID", "LQR"):
        w = a.worst_draw(arm, 0)
        tr = a.rerun(arm, 0, w)
        np.testing.assert_allclose(
            trajectory_metrics(tr), a.metrics[a.arm_labels.index(arm), 0, w], rtol=1e-12,
            atol=1e-12, equal_nan=True,
        )  # fmt: skip


def test_dask_gives_the_same_numbers_as_in_process() -> None:
    distributed = pytest.importorskip("distributed")
    spec = pid_vs_lqr_spec(12, seed=1, **SHORT)
    here = run_study(spec, chunk=12)
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                 dashboard_address=None, silence_logs=logging.ERROR) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        there = run_study(spec, client=client, chunk=4)
    np.testing.assert_array_equal(here.metrics, there.metrics)


def test_table_json_and_verdict() -> None:
    res = pid_vs_lqr(16, mismatch=0.2, seed=0, **SHORT)
    t = res.table()
    assert "PID" in t and "LQR" in t and "95 % CI" in t and "verdict:" in t
    d = res.as_dict()
    assert d["n_draws"] == 16 and len(d["groups"]) == 4 and len(d["comparisons"]) == 2
    g = res.group("LQR", 0)
    assert g["successes"] == int(res.success[1, 0].sum())
    assert g["ci95"] == list(S.wilson_interval(g["successes"], 16))
    assert "McNemar" in res.verdict and res.verdict.startswith("Over 16 paired draws")
    with pytest.raises(ParameterError, match="no arm"):
        res.group("PD", 0)


def test_estimator_study_runs_every_estimator_on_the_same_draws() -> None:
    res = estimator_study(6, estimators=("kalman", "truth"), **SHORT)
    assert res.arm_labels == ["kalman", "truth"]
    assert res.metrics.shape == (2, 2, 6, 11)


# --- statistics -------------------------------------------------------------------------------


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (9990, 10_000), (1, 1)])
def test_wilson_interval_matches_the_closed_form_and_scipy(k: int, n: int) -> None:
    lo, hi = S.wilson_interval(k, n)
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high, abs=1e-12)
    p, z = k / n, norm.ppf(0.975)
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    assert 0.5 * (lo + hi) == pytest.approx(centre, abs=1e-12) or k in (0, n)
    assert S.wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ParameterError, match="0 <= k <= n"):
        S.wilson_interval(11, 10)


def test_two_proportion_and_mcnemar() -> None:
    z, p = S.two_proportion_test(90, 100, 80, 100)
    pooled = 170 / 200
    z_ref = 0.1 / math.sqrt(pooled * (1 - pooled) * 0.02)
    assert z == pytest.approx(z_ref) and p == pytest.approx(2 * norm.sf(z_ref))
    a = np.array([1, 1, 1, 0, 1, 0, 1, 1], bool)
    b = np.array([1, 0, 0, 0, 1, 0, 1, 0], bool)
    m = S.mcnemar_test(a, b)
    assert (m["only_a"], m["only_b"], m["both"], m["neither"]) == (3, 0, 3, 2)
    assert m["p_value"] == pytest.approx(binomtest(0, 3, 0.5).pvalue)
    assert S.mcnemar_test(a, a)["p_value"] == 1.0


def test_paired_difference_and_describe() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 0.1, 200)
    y = x + 0.05 + rng.normal(0, 0.01, 200)
    x[0] = np.nan
    d = S.paired_difference(x, y)
    assert d["n"] == 199 and d["mean"] == pytest.approx(-0.05, abs=0.005)
    assert d["ci95"][0] < d["mean"] < d["ci95"][1] < 0 and d["p_value"] < 1e-10
    s = S.describe(np.array([1.0, 2.0, 3.0, np.nan]))
    assert s["n"] == 3 and s["mean"] == 2.0 and s["p50"] == 2.0 and s["max"] == 3.0
    assert math.isnan(S.describe([])["mean"])
