"""Plant protocol, parameter table, checks."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import InputShapeError, NonFiniteInputError
from poise.plants import (
    InvertedPendulum,
    MassSpringDamper,
    Plant,
    as_input,
    as_state,
    get_preset,
    parameter_table,
)


@pytest.mark.parametrize(
    "plant", [MassSpringDamper(), InvertedPendulum(), get_preset("cubli").plant()]
)
def test_plants_implement_protocol(plant: object) -> None:
    assert isinstance(plant, Plant)
    n = plant.n_states
    assert len(plant.state_names) == len(plant.state_units) == n
    A, B = plant.linearize()
    assert A.shape == (n, n) and B.shape == (n, 1)
    assert plant.output_matrix().shape[1] == n
    x_eq, u_eq = plant.equilibrium()
    np.testing.assert_allclose(plant.dynamics(x_eq, u_eq), np.zeros(n), atol=1e-15)


def test_parameter_table_has_units() -> None:
    rows = {r["name"]: r for r in parameter_table(get_preset("cubli").params)}
    assert rows["body_inertia"]["unit"] == "kg·m²" and rows["body_inertia"]["value"] == 3.34e-3
    assert rows["wheel_viscous"]["unit"] == "N·m·s/rad"
    with pytest.raises(TypeError):
        parameter_table(3.0)


def test_state_and_input_checks() -> None:
    assert as_input(np.array([2.0])) == 2.0
    with pytest.raises(InputShapeError, match="x must have shape"):
        as_state(np.zeros((2, 2)), 2)
    with pytest.raises(NonFiniteInputError, match="u must be finite"):
        as_input(float("inf"))
    with pytest.raises(InputShapeError, match="numeric"):
        as_state("abc", 2)
