"""A versioned calibration file (JSON with units and metadata), and applying it to raw data.

Format ``poise-calibration``, version 1::

    {
      "format": "poise-calibration",
      "version": 1,
      "created": "2026-01-01T12:00:00+00:00",
      "model": "calibrated = matrix @ (raw - bias)",
      "metadata": {"device": "...", "poise_version": "0.1.0", ...},
      "sensors": {
        "gyr": {"unit": "rad/s", "bias": [3], "matrix": [[3], [3], [3]],
                "method": "static bias + 90° turn", "quality": {...}},
        "acc": {"unit": "m/s^2", ...},
        "mag": {"unit": "uT", ...}
      },
      "alignment": {"q_ab": [w, x, y, z], "from": "B", "to": "A", "method": "...",
                    "residual_rad": 0.001}
    }

``matrix`` is the correction ``T⁻¹`` (for the thesis's model 5.1, ``diag(1/Δscal)``) and
``bias`` the offset in raw units; every sensor entry is optional.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise import __version__
from poise._validate import as_batch
from poise.errors import InputShapeError, PoiseError

__all__ = [
    "FORMAT",
    "VERSION",
    "UNITS",
    "CalibrationFileError",
    "TriadCalibration",
    "ImuCalibration",
]

Array = NDArray[np.float64]
FORMAT = "poise-calibration"
VERSION = 1
#: Unit of each sensor's raw and calibrated values in the file.
UNITS = {"gyr": "rad/s", "acc": "m/s^2", "mag": "uT"}


class CalibrationFileError(PoiseError):
    """A file that is not a readable poise calibration file (the message names it)."""


@dataclass(frozen=True)
class TriadCalibration:
    """Calibration of one triad: ``calibrated = matrix @ (raw − bias)``.

    Attributes
    ----------
    bias : ndarray, shape (3,)
        Offset in raw units (rad/s, m/s², µT).
    matrix : ndarray, shape (3, 3)
        Correction (inverse gain), dimensionless.
    method : str
        How it was obtained.
    quality : dict
        Figures of merit (residuals, coverage, noise …), JSON-serialisable.
    """

    bias: Array = field(default_factory=lambda: np.zeros(3))
    matrix: Array = field(default_factory=lambda: np.eye(3))
    method: str = ""
    quality: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        b = np.asarray(self.bias, dtype=np.float64)
        m = np.asarray(self.matrix, dtype=np.float64)
        if b.shape != (3,) or m.shape != (3, 3):
            raise InputShapeError(f"bias must be (3,) and matrix (3, 3); got {b.shape}, {m.shape}")
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(m))):
            raise InputShapeError("bias and matrix must be finite")
        object.__setattr__(self, "bias", b)
        object.__setattr__(self, "matrix", m)

    def apply(self, raw: ArrayLike) -> Array:
        """Calibrated samples ``(raw − bias) @ matrixᵀ``.

        Parameters
        ----------
        raw : array_like, shape (3,) or (N, 3)
            Raw samples in the triad's unit (rad/s, m/s² or µT).

        Returns
        -------
        ndarray, shape (3,) or (N, 3)
            Calibrated samples, same shape as ``raw``.

        Raises
        ------
        InputShapeError
            ``raw`` is not of shape (3,) or (N, 3).
        """
        x, single = as_batch(raw, "raw", (3,))
        out = (x - self.bias) @ self.matrix.T
        return out[0] if single else out

    def to_dict(self, unit: str) -> dict[str, Any]:
        """JSON-ready dict.

        Parameters
        ----------
        unit : str
            Unit recorded in the entry (``UNITS[name]``: "rad/s", "m/s^2" or "uT").

        Returns
        -------
        dict
            ``{"unit", "bias", "matrix", "method", "quality"}`` with lists for the arrays.
        """
        return {
            "unit": unit,
            "bias": self.bias.tolist(),
            "matrix": self.matrix.tolist(),
            "method": self.method,
            "quality": _jsonable(self.quality),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TriadCalibration:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            A sensor entry: ``"bias"`` (3 numbers) and ``"matrix"`` (3 × 3) are required,
            ``"method"`` and ``"quality"`` optional; ``"unit"`` is not checked here (see
            :meth:`ImuCalibration.from_dict`).

        Returns
        -------
        TriadCalibration

        Raises
        ------
        KeyError
            ``"bias"`` or ``"matrix"`` is missing.
        InputShapeError
            Wrong shapes or non-finite values.
        """
        return cls(
            np.array(d["bias"]),
            np.array(d["matrix"]),
            d.get("method", ""),
            dict(d.get("quality", {})),
        )


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


@dataclass(frozen=True)
class ImuCalibration:
    """Calibration of an IMU, with optional alignment to a second IMU.

    Attributes
    ----------
    gyr, acc, mag : TriadCalibration or None
    alignment : dict or None
        ``{"q_ab": [w, x, y, z], "method": str, "residual_rad": float}``: ``q_ab`` maps sensor
        B's (the second IMU's) vectors into sensor A's frame.
    metadata : dict
        Free-form (device, date, temperature, operator, source file…).
    created : str
        ISO 8601 time stamp (UTC).
    """

    gyr: TriadCalibration | None = None
    acc: TriadCalibration | None = None
    mag: TriadCalibration | None = None
    alignment: dict[str, Any] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))

    def with_sensor(self, name: str, cal: TriadCalibration) -> ImuCalibration:
        """A copy with one sensor's calibration replaced.

        Parameters
        ----------
        name : {"gyr", "acc", "mag"}
            Which sensor.
        cal : TriadCalibration
            Its new calibration.

        Returns
        -------
        ImuCalibration

        Raises
        ------
        ValueError
            ``name`` is not one of the three sensors.
        """
        if name not in UNITS:
            raise ValueError(f"sensor must be one of {sorted(UNITS)}; got {name!r}")
        return replace(self, **{name: cal})

    def apply(
        self,
        gyr: ArrayLike | None = None,
        acc: ArrayLike | None = None,
        mag: ArrayLike | None = None,
    ) -> dict[str, Array]:
        """Apply the calibration to raw samples (SI units; µT for the magnetometer).

        Sensors without a calibration pass through unchanged.

        Parameters
        ----------
        gyr : array_like, shape (3,) or (N, 3), optional
            Raw gyro samples, rad/s.
        acc : array_like, shape (3,) or (N, 3), optional
            Raw accelerometer samples, m/s².
        mag : array_like, shape (3,) or (N, 3), optional
            Raw magnetometer samples, µT.

        Returns
        -------
        dict
            ``{"gyr": ..., "acc": ..., "mag": ...}`` for the arguments given.
        """
        out: dict[str, Array] = {}
        for name, raw in (("gyr", gyr), ("acc", acc), ("mag", mag)):
            if raw is None:
                continue
            cal = getattr(self, name)
            out[name] = cal.apply(raw) if cal is not None else np.asarray(raw, dtype=np.float64)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the whole file."""
        meta = {"poise_version": __version__, **_jsonable(self.metadata)}
        d: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "created": self.created,
            "model": "calibrated = matrix @ (raw - bias)",
            "metadata": meta,
            "sensors": {
                n: getattr(self, n).to_dict(UNITS[n]) for n in UNITS if getattr(self, n) is not None
            },
        }
        if self.alignment is not None:
            d["alignment"] = _jsonable(self.alignment)
        return d

    def save(self, path: str | Path) -> Path:
        """Write the JSON file (parent directories created), atomically.

        Non-finite numbers (e.g. a standard deviation that could not be estimated) are written
        as ``null``; the file is replaced only by a complete one and keeps its permission bits
        (:func:`poise._jsonio.write_json`).

        Parameters
        ----------
        path : str or Path
            File to write (replaced if it exists).

        Returns
        -------
        Path
            ``path`` as a :class:`~pathlib.Path`.
        """
        from poise._jsonio import write_json

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        return write_json(p, self.to_dict())

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ImuCalibration:
        """Parse a dict read from a calibration file, checking format, version and units.

        Parameters
        ----------
        d : dict
            The decoded JSON (format in the module docstring). ``"format"`` and
            ``"version"`` are required; ``"sensors"``, ``"alignment"``, ``"metadata"`` and
            ``"created"`` are optional.

        Returns
        -------
        ImuCalibration

        Raises
        ------
        ValueError
            Wrong format or version, an unknown sensor, or a sensor whose unit is not the one
            in :data:`UNITS`.
        """
        if d.get("format") != FORMAT:
            raise ValueError(f"not a poise calibration file (format {d.get('format')!r})")
        if d.get("version") != VERSION:
            raise ValueError(
                f"unsupported calibration file version {d.get('version')!r}; this poise reads "
                f"version {VERSION}"
            )
        sensors = {}
        for name, entry in d.get("sensors", {}).items():
            if name not in UNITS:
                raise ValueError(f"unknown sensor {name!r} in calibration file")
            if entry.get("unit") != UNITS[name]:
                raise ValueError(
                    f"sensor {name!r} has unit {entry.get('unit')!r}; expected {UNITS[name]!r}"
                )
            sensors[name] = TriadCalibration.from_dict(entry)
        return cls(
            alignment=d.get("alignment"),
            metadata=dict(d.get("metadata", {})),
            created=d.get("created", ""),
            **sensors,
        )

    @classmethod
    def load(cls, path: str | Path) -> ImuCalibration:
        """Read a calibration file.

        Parameters
        ----------
        path : str or Path
            A JSON file written by :meth:`save`.

        Returns
        -------
        ImuCalibration

        Raises
        ------
        FileNotFoundError
            The file does not exist.
        CalibrationFileError
            The file is not valid JSON, or not a poise calibration file (see
            :meth:`from_dict`); the message names the file.
        """
        p = Path(path)
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise CalibrationFileError(
                f"{p}: not a poise calibration file (not UTF-8 text)"
            ) from None
        except json.JSONDecodeError as exc:
            raise CalibrationFileError(
                f"{p}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}), so "
                "not a poise calibration file"
            ) from None
        if not isinstance(d, dict):
            raise CalibrationFileError(
                f"{p}: not a poise calibration file (a JSON {type(d).__name__}, not an object)"
            )
        try:
            return cls.from_dict(d)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            text = f"missing entry {exc}" if isinstance(exc, KeyError) else str(exc)
            if not text.startswith("not a poise"):
                text = f"not a valid poise calibration file: {text}"
            raise CalibrationFileError(f"{p}: {text}") from None
