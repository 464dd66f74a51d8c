"""run_bench: scores against direct computation, means, failures, peers' frames."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from poise.fusion.bench import (
    Estimator,
    FilterEstimator,
    PeerEstimator,
    available_peers,
    peer_estimators,
    run_bench,
)
from poise.fusion.mahony import MahonyParams
from poise.fusion.metrics import broad_rmse
from poise.fusion.registry import get_filter
from poise.io.broad import load_broad_trial
from tests.fusion.synthetic_broad import write_trial_dir


@pytest.fixture(scope="module")
def trials(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_trial_dir(tmp_path_factory.mktemp("broad"), 2, duration=8.0)


class _Broken(Estimator):
    label = "broken"

    def estimate(self, gyr, acc, mag, dt):  # noqa: ANN001, ANN201
        raise RuntimeError("no estimate")


def test_scores_match_a_direct_run(trials: list[Path]) -> None:
    seen = []
    est = [FilterEstimator("mahony", MahonyParams(kp=1.0)), FilterEstimator("madgwick")]
    res = run_bench(trials, est, on_score=seen.append)
    assert len(seen) == 4 and res.trials == ["01_synthetic_a", "02_synthetic_b"]
    for s in res.scores:
        tr = load_broad_trial(next(p for p in trials if p.stem == s.trial))
        name = s.estimator
        params = MahonyParams(kp=1.0) if name == "mahony" else None
        q = get_filter(name)(params, tr.dt).run(tr.gyr, tr.acc, tr.mag).quat
        ref = broad_rmse(q, tr.quat_ref, tr.movement)
        assert s.total_rmse_deg == pytest.approx(ref.total_rmse_deg, rel=1e-12)
        assert s.heading_rmse_deg == pytest.approx(ref.heading_rmse_deg, rel=1e-12)
        assert s.samples == len(tr) and s.samples_per_s > 0 and s.error is None
    means = res.means()
    for lab in ("mahony", "madgwick"):
        rows = [s.inclination_rmse_deg for s in res.scores if s.estimator == lab]
        assert means[lab]["inclination_rmse_deg"] == pytest.approx(np.mean(rows))
    text = res.table(per_trial=("total", "heading", "inclination"))
    assert "Heading RMSE (degrees) per trial" in text and "01_synthetic_a" in text


def test_six_d_and_sample_limit(trials: list[Path]) -> None:
    est = FilterEstimator("mahony", use_mag=False)
    est.sample_limit = 500
    res = run_bench(trials[:1], [est])
    s = res.scores[0]
    assert s.estimator == "mahony-6d" and s.samples == 500
    tr = load_broad_trial(trials[0])
    q = get_filter("mahony")(None, tr.dt).run(tr.gyr[:500], tr.acc[:500]).quat
    want = broad_rmse(q, tr.quat_ref[:500], tr.movement[:500]).total_rmse_deg
    assert s.total_rmse_deg == pytest.approx(want, rel=1e-12)


def test_failures_are_reported_not_fatal(trials: list[Path], tmp_path: Path) -> None:
    res = run_bench(trials, [FilterEstimator("mahony"), _Broken()])
    bad = [s for s in res.scores if s.estimator == "broken"]
    assert all(s.error == "RuntimeError: no estimate" and math.isnan(s.total_rmse_deg) for s in bad)
    assert res.means()["broken"]["failed_trials"] == 2
    assert "fail" in res.table() and "(2 failed)" in res.table()
    d = json.loads(res.write_json(tmp_path / "r.json").read_text())  # NaN → null
    assert d["mean"]["broken"]["total_rmse_deg"] is None
    with pytest.raises(ValueError, match="unique"):
        run_bench(trials, [FilterEstimator("mahony"), FilterEstimator("mahony")])
    with pytest.raises(ValueError, match="no estimators"):
        run_bench(trials, [])
    with pytest.raises(ValueError, match="unknown metric"):
        res.table(per_trial=("yaw",))


@pytest.mark.skipif(not available_peers(), reason="no peer package installed")
@pytest.mark.parametrize("use_mag", [True, False])
def test_peer_frames_are_converted(trials: list[Path], use_mag: bool) -> None:
    est = peer_estimators(use_mag=use_mag, slow_limit=700)
    res = run_bench(trials[:1], est)
    for s in res.scores:
        assert s.error is None, s
        # every peer, converted to body → ENU, follows the truth (a frame slip is ≥ 90° off)
        limit = 6.0 if use_mag else 4.0
        err = s.total_rmse_deg if use_mag else s.inclination_rmse_deg
        assert err < limit, s


def test_peer_errors() -> None:
    with pytest.raises(ValueError, match="unknown peer"):
        PeerEstimator("kalman")
