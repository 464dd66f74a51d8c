"""KEY=VALUE parameters: typed conversion, docstring-based descriptions, grids, errors."""

from __future__ import annotations

import dataclasses
import enum
from typing import Literal

import pytest

from poise.fusion.params import (
    ParameterError,
    convert_value,
    describe_params,
    grid_from_strings,
    param_info,
    params_from_strings,
    params_with,
    parse_assignments,
)
from poise.fusion.registry import available_filters, get_filter


class Mode(enum.Enum):
    FAST = "fast"
    SLOW = "slow"


@dataclasses.dataclass(frozen=True)
class DemoParams:
    """Parameters of a demo filter.

    Attributes
    ----------
    gain : float, default 0.5
        Correction gain in 1/s. A second sentence that is not shown.
    window : int
        Window length in samples (default 8).
    rate_limit : float or None
        Largest rate in rad/s; None: no limit.
    enabled : bool
        Use the correction.
    mode : Mode
        Speed mode.
    axis, other : str
        Two names on one line.
    """

    gain: float = 0.5
    window: int = 8
    rate_limit: float | None = None
    enabled: bool = True
    mode: Mode = Mode.FAST
    axis: Literal["x", "y", "z"] = "z"
    other: str = "none"

    def __post_init__(self) -> None:
        if self.gain < 0:
            raise ValueError(f"gain must be >= 0; got {self.gain}")


def test_parse_assignments() -> None:
    assert parse_assignments(["a=1", " b = x=y "]) == {"a": "1", "b": "x=y"}
    for bad, match in (("a", "KEY=VALUE"), ("=1", "KEY=VALUE")):
        with pytest.raises(ParameterError, match=match):
            parse_assignments([bad])
    with pytest.raises(ParameterError, match="given twice"):
        parse_assignments(["a=1", "a=2"])


def test_typed_values() -> None:
    p = params_from_strings(
        DemoParams,
        ["gain=1e-1", "window=16.0", "rate_limit=none", "enabled=off", "mode=SLOW", "axis=X"],
    )
    assert p == DemoParams(0.1, 16, None, False, Mode.SLOW, "x")
    assert params_from_strings(DemoParams, {"rate_limit": "2.5", "mode": "slow"}).rate_limit == 2.5
    assert convert_value("inf", float) == float("inf")
    assert convert_value("yes", bool) is True


@pytest.mark.parametrize(
    ("item", "match"),
    [
        ("gain=fast", "gain='fast': expected a number"),
        ("window=2.5", "window='2.5': expected an integer"),
        ("enabled=maybe", "expected a boolean"),
        ("mode=medium", "choose one of fast, slow"),
        ("axis=w", "choose one of x, y, z"),
        ("rate_limit=big", "expected .*or none"),
        ("gain=-1", "invalid DemoParams .*gain must be >= 0"),
    ],
)
def test_bad_values_name_the_parameter(item: str, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        params_from_strings(DemoParams, [item])


def test_unknown_key_lists_the_valid_ones() -> None:
    with pytest.raises(ParameterError) as exc:
        params_from_strings(DemoParams, ["gian=1"])
    text = str(exc.value)
    assert "unknown parameter 'gian' for DemoParams" in text
    assert "  gain (float, default 0.5): Correction gain in 1/s." in text
    assert "second sentence" not in text


def test_descriptions_from_the_docstring() -> None:
    info = {p.name: p for p in param_info(DemoParams)}
    assert info["window"].doc == "Window length in samples (default 8)."
    assert info["window"].default == 8 and info["window"].type is int
    assert info["axis"].doc == info["other"].doc == "Two names on one line."
    text = describe_params(DemoParams)
    assert "  window (int, default 8): Window length" in text
    assert len(text.splitlines()) == 7
    with pytest.raises(TypeError, match="dataclass"):
        param_info(int)


@pytest.mark.parametrize("name", available_filters())
def test_every_filter_describes_every_parameter(name: str) -> None:
    cls = get_filter(name).params_type
    infos = param_info(cls)
    assert infos and all(p.doc for p in infos), [p.name for p in infos if not p.doc]
    # the defaults survive a text round trip
    items = [f"{p.name}={p.default!r}" for p in infos if isinstance(p.default, float | int)]
    assert params_from_strings(cls, items) == cls()


def test_params_with_and_grids() -> None:
    base = DemoParams(gain=2.0)
    assert params_with(DemoParams, {"window": 3}, base) == DemoParams(2.0, 3)
    with pytest.raises(ParameterError, match="unknown parameter"):
        params_with(DemoParams, {"nope": 1})
    g = grid_from_strings(DemoParams, ["gain=0.1, 0.2,0.4", "mode=fast,slow", "window=4"])
    assert g == {"gain": [0.1, 0.2, 0.4], "mode": [Mode.FAST, Mode.SLOW], "window": [4]}
    with pytest.raises(ParameterError, match="no values"):
        grid_from_strings(DemoParams, ["gain= , "])
    with pytest.raises(ParameterError, match="expected an integer"):
        grid_from_strings(DemoParams, ["window=1,x"])
