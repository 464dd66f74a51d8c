"""BROAD reader: both file formats on small files made here, and the shared trials if present."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io as sio

from poise.io.broad import BroadFormatError, list_broad_trials, load_broad_trial
from tests.conftest import BROAD_DIR, random_unit_quaternions


def _fields(rng: np.random.Generator, n: int = 50) -> dict[str, np.ndarray]:
    return {
        "imu_gyr": rng.normal(size=(n, 3)),
        "imu_acc": rng.normal(size=(n, 3)),
        "imu_mag": rng.normal(size=(n, 3)),
        "opt_quat": random_unit_quaternions(rng, n),
        "opt_pos": rng.normal(size=(n, 3)),
        "movement": np.arange(n) > 10,
    }


def test_mat_and_hdf5_read_the_same(tmp_path: Path, rng: np.random.Generator) -> None:
    f = _fields(rng)
    sio.savemat(
        tmp_path / "01_a.mat", {**f, "movement": f["movement"][:, None], "sampling_rate": 285.7}
    )
    with h5py.File(tmp_path / "02_b.hdf5", "w") as h:
        for k, v in f.items():
            h[k] = v
        h.attrs["sampling_rate"] = 285.7
    a = load_broad_trial(tmp_path / "01_a.mat")
    b = load_broad_trial(tmp_path / "02_b.hdf5")
    for t in (a, b):
        np.testing.assert_array_equal(t.gyr, f["imu_gyr"])
        np.testing.assert_array_equal(t.quat_ref, f["opt_quat"])
        np.testing.assert_array_equal(t.movement, f["movement"])
        assert t.rate_hz == pytest.approx(285.7)
        assert len(t) == 50
    assert [p.name for p in list_broad_trials(tmp_path)] == ["01_a.mat", "02_b.hdf5"]


def test_bad_files(tmp_path: Path, rng: np.random.Generator) -> None:
    with pytest.raises(FileNotFoundError, match="not found"):
        load_broad_trial(tmp_path / "nope.mat")
    f = _fields(rng)
    del f["imu_mag"]
    sio.savemat(tmp_path / "03_c.mat", {**f, "sampling_rate": 100.0})
    with pytest.raises(BroadFormatError, match="missing field.*imu_mag"):
        load_broad_trial(tmp_path / "03_c.mat")
    (tmp_path / "04_d.mat").write_bytes(b"not a mat file")
    with pytest.raises(BroadFormatError, match="cannot read"):
        load_broad_trial(tmp_path / "04_d.mat")
    g = _fields(rng)
    g["imu_acc"] = g["imu_acc"][:-1]
    sio.savemat(tmp_path / "05_e.mat", {**g, "sampling_rate": 100.0})
    with pytest.raises(BroadFormatError, match="imu_acc has shape"):
        load_broad_trial(tmp_path / "05_e.mat")
    with pytest.raises(FileNotFoundError, match="no BROAD trials"):
        list_broad_trials(tmp_path / "..")


@pytest.mark.broad
@pytest.mark.skipif(not BROAD_DIR.is_dir(), reason="BROAD trials not available")
def test_shared_trials_load() -> None:
    paths = list_broad_trials(BROAD_DIR)
    assert len(paths) >= 1
    t = load_broad_trial(paths[0])
    assert t.rate_hz == pytest.approx(285.714, rel=1e-4)
    ok = np.isfinite(t.quat_ref).all(axis=1)
    np.testing.assert_allclose(np.linalg.norm(t.quat_ref[ok], axis=1), 1.0, atol=1e-6)
