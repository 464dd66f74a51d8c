"""poise.errors: one ParameterError for estimator and plant parameters."""

from __future__ import annotations

import pytest

import poise.errors
import poise.fusion.params
import poise.plants.base
from poise.fusion.mahony import MahonyParams
from poise.plants.inverted_pendulum import InvertedPendulumParams


def test_one_parameter_error_class() -> None:
    cls = poise.errors.ParameterError
    assert poise.fusion.params.ParameterError is cls
    assert poise.plants.base.ParameterError is cls
    assert issubclass(cls, poise.errors.PoiseError) and issubclass(cls, ValueError)


def test_both_sources_raise_it() -> None:
    with pytest.raises(poise.errors.ParameterError, match="no_such"):
        poise.fusion.params.params_from_strings(MahonyParams, ["no_such=1"])
    with pytest.raises(poise.errors.ParameterError):
        InvertedPendulumParams(length=-1.0)
    with pytest.raises(ValueError):  # still a ValueError for callers that catch that
        InvertedPendulumParams(length=-1.0)
