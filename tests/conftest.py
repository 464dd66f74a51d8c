"""Shared test fixtures: seeded generators and reference rotations."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

BROAD_DIR = Path(
    os.environ.get(
        "POISE_BROAD_DIR", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
    )
)


def random_unit_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly distributed unit quaternions (normalised 4-D Gaussians), (n, 4)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)
