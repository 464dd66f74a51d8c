"""The plant interface shared by every model, with parameter checks and linearisation helpers.

A plant is a nonlinear, time-invariant, single-input system ``ẋ = f(x, u)`` with a measured
output ``y = C x``. Every plant in :mod:`poise.plants` implements :class:`Plant`:

- ``n_states``, ``state_names``, ``state_units``, ``input_name``, ``input_unit``;
- ``dynamics(x, u) -> ẋ`` (checked; SI units);
- ``linearize(x0, u0) -> (A, B)`` analytic Jacobians at an operating point;
- ``output_matrix() -> C``;
- ``equilibrium() -> (x_eq, u_eq)``, the operating point controllers regulate to.

Parameters are frozen dataclasses whose fields carry their unit in ``metadata["unit"]``
(see :func:`parameter_table`) and are checked on construction (:class:`ParameterError`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, NonFiniteInputError, ParameterError

__all__ = [
    "ParameterError",
    "Plant",
    "unit_field",
    "parameter_table",
    "check_positive",
    "check_nonnegative",
    "as_state",
    "as_input",
    "finite_difference_jacobians",
    "to_nonlinear_iosystem",
]


def unit_field(unit: str, default: Any = dataclasses.MISSING, doc: str = "") -> Any:
    """A dataclass field that records its unit (and a short description) in its metadata.

    Parameters
    ----------
    unit : str
        SI unit of the field, e.g. ``"kg·m²"``; ``"1"`` for dimensionless.
    default : optional
        Default value.
    doc : str
        One-line description, used by :func:`parameter_table`.
    """
    meta = {"unit": unit, "doc": doc}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def parameter_table(params: Any) -> list[dict[str, Any]]:
    """Rows ``{"name", "value", "unit", "doc"}`` for every field of a parameter dataclass.

    Parameters
    ----------
    params : dataclass instance
        Plant parameters whose fields were declared with :func:`unit_field` (other fields
        get empty ``unit`` and ``doc``).

    Returns
    -------
    list of dict
        One row per field, in declaration order.

    Raises
    ------
    TypeError
        ``params`` is not a dataclass.
    """
    if not dataclasses.is_dataclass(params):
        raise TypeError(f"expected a parameter dataclass; got {type(params).__name__}")
    rows = []
    for f in dataclasses.fields(params):
        rows.append(
            {
                "name": f.name,
                "value": getattr(params, f.name),
                "unit": f.metadata.get("unit", ""),
                "doc": f.metadata.get("doc", ""),
            }
        )
    return rows


def _unit_of(owner: Any, name: str) -> str:
    for f in dataclasses.fields(owner):
        if f.name == name:
            return str(f.metadata.get("unit", ""))
    return ""


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_positive(owner: Any, *names: str) -> None:
    """Raise :class:`ParameterError` unless each named field of ``owner`` is finite and > 0.

    Parameters
    ----------
    owner : dataclass instance
        The parameter set (its class name and field units appear in the message).
    *names : str
        Names of the fields to check; ``bool`` and non-real values fail.

    Raises
    ------
    ParameterError
        The first field that is not a finite positive real number.
    """
    for name in names:
        value = getattr(owner, name)
        if not (_is_real(value) and math.isfinite(value) and value > 0):
            raise ParameterError(
                f"{type(owner).__name__}.{name} must be a finite positive number "
                f"(unit {_unit_of(owner, name)}); got {value!r}"
            )


def check_nonnegative(owner: Any, *names: str) -> None:
    """Raise :class:`ParameterError` unless each named field of ``owner`` is finite and ≥ 0.

    Parameters
    ----------
    owner : dataclass instance
        The parameter set (its class name and field units appear in the message).
    *names : str
        Names of the fields to check; ``bool`` and non-real values fail.

    Raises
    ------
    ParameterError
        The first field that is not a finite non-negative real number.
    """
    for name in names:
        value = getattr(owner, name)
        if not (_is_real(value) and math.isfinite(value) and value >= 0):
            raise ParameterError(
                f"{type(owner).__name__}.{name} must be a finite non-negative number "
                f"(unit {_unit_of(owner, name)}); got {value!r}"
            )


def as_state(x: ArrayLike, n: int, name: str = "x") -> NDArray[np.float64]:
    """Return ``x`` as a finite float64 vector of shape ``(n,)`` or raise a clear error.

    Parameters
    ----------
    x : array_like, shape (n,)
        A state vector (SI units of the plant's states).
    n : int
        Expected number of states.
    name : str, default "x"
        Name used in the error messages.

    Returns
    -------
    ndarray, shape (n,)
        Contiguous float64 copy or view of ``x``.

    Raises
    ------
    InputShapeError
        ``x`` is not numeric or not of shape ``(n,)``.
    NonFiniteInputError
        ``x`` holds NaN or Inf.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a numeric array; got {type(x).__name__}") from exc
    if arr.shape != (n,):
        raise InputShapeError(f"{name} must have shape ({n},); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf: {arr}")
    return np.ascontiguousarray(arr)


def as_input(u: ArrayLike, name: str = "u") -> float:
    """Return a scalar input (a float, or an array of shape ``()`` or ``(1,)``) as a float.

    Parameters
    ----------
    u : float or array_like, shape () or (1,)
        The plant input (SI unit of the plant's input, e.g. N·m or V).
    name : str, default "u"
        Name used in the error messages.

    Returns
    -------
    float

    Raises
    ------
    InputShapeError
        ``u`` is not numeric or holds more than one value.
    NonFiniteInputError
        ``u`` is NaN or Inf.
    """
    try:
        arr = np.asarray(u, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a number; got {type(u).__name__}") from exc
    if arr.size != 1 or arr.ndim > 1:
        raise InputShapeError(f"{name} must be a scalar (single-input plant); got {arr.shape}")
    value = float(arr.reshape(()))
    if not math.isfinite(value):
        raise NonFiniteInputError(f"{name} must be finite; got {value}")
    return value


@runtime_checkable
class Plant(Protocol):
    """Single-input nonlinear plant ``ẋ = f(x, u)``, ``y = C x`` (SI units)."""

    @property
    def n_states(self) -> int:
        """Number of states."""
        ...

    @property
    def state_names(self) -> tuple[str, ...]:
        """Name of each state, in order."""
        ...

    @property
    def state_units(self) -> tuple[str, ...]:
        """SI unit of each state, in order."""
        ...

    @property
    def input_name(self) -> str:
        """Name of the (single) input."""
        ...

    @property
    def input_unit(self) -> str:
        """SI unit of the input."""
        ...

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """State derivative ``ẋ = f(x, u)``, shape ``(n_states,)``."""
        ...

    def linearize(
        self, x0: ArrayLike | None = None, u0: float = 0.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Analytic Jacobians ``A = ∂f/∂x`` (n, n) and ``B = ∂f/∂u`` (n, 1) at ``(x0, u0)``."""
        ...

    def output_matrix(self) -> NDArray[np.float64]:
        """Measured-output matrix ``C``, shape ``(p, n_states)``."""
        ...

    def equilibrium(self) -> tuple[NDArray[np.float64], float]:
        """The operating point ``(x_eq, u_eq)`` a regulator holds."""
        ...


def finite_difference_jacobians(
    f: Callable[[NDArray[np.float64], float], NDArray[np.float64]],
    x0: ArrayLike,
    u0: float,
    *,
    rel_step: float = 1e-6,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Central-difference Jacobians of ``f(x, u)`` at ``(x0, u0)`` — a reference for tests.

    Parameters
    ----------
    f : callable
        ``f(x, u) -> ẋ`` with ``x`` of shape ``(n,)`` and scalar ``u``.
    x0 : array_like, shape (n,)
        Operating state.
    u0 : float
        Operating input.
    rel_step : float, default 1e-6
        Step relative to ``max(1, |x0_i|)`` (and ``max(1, |u0|)``).

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, 1)
    """
    x = np.asarray(x0, dtype=np.float64)
    n = x.size
    A = np.empty((n, n))
    for i in range(n):
        h = rel_step * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        A[:, i] = (f(xp, u0) - f(xm, u0)) / (2.0 * h)
    h = rel_step * max(1.0, abs(u0))
    B = ((f(x, u0 + h) - f(x, u0 - h)) / (2.0 * h)).reshape(n, 1)
    return A, B


def to_nonlinear_iosystem(plant: Plant, name: str | None = None) -> Any:
    """Wrap a plant as a python-control :class:`control.NonlinearIOSystem` (outputs = states).

    Lets python-control's own tools (``control.linearize``, ``control.find_eqpt``,
    ``control.input_output_response``) run on poise plants, e.g. to cross-check
    :meth:`Plant.linearize`.

    Parameters
    ----------
    plant : Plant
        Any poise plant; its ``dynamics`` is called with the first input component.
    name : str, optional
        System name (default: the plant's class name).

    Returns
    -------
    control.NonlinearIOSystem
        One input (``plant.input_name``), states and outputs named ``plant.state_names``.
    """
    import control

    def updfcn(t: float, x: NDArray[np.float64], u: NDArray[np.float64], params: Any) -> Any:
        return plant.dynamics(x, float(np.asarray(u).reshape(-1)[0]))

    return control.nlsys(
        updfcn,
        None,
        inputs=[plant.input_name],
        states=list(plant.state_names),
        outputs=list(plant.state_names),
        name=name or type(plant).__name__,
    )
