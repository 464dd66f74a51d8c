"""Shared test fixtures: seeded generators and reference rotations."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

BROAD_DIR = Path(
    os.environ.get(
        "POISE_BROAD_DIR", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
    )
)

# the native object code the kernels save (poise._native) goes to a folder of this test
# session, not the user's cache; subprocesses and xdist workers inherit it
if "POISE_NATIVE_CACHE" not in os.environ:
    os.environ["POISE_NATIVE_CACHE"] = tempfile.mkdtemp(prefix="poise-native-tests-")
    atexit.register(shutil.rmtree, os.environ["POISE_NATIVE_CACHE"], ignore_errors=True)


def random_unit_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly distributed unit quaternions (normalised 4-D Gaussians), (n, 4)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)
