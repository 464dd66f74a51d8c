"""Reader for the BROAD benchmark trials (``.mat`` and ``.hdf5``).

BROAD — "A Benchmark for Robust Inertial Orientation Estimation", Laidig et al. 2021,
*Data* 6(7); data CC-BY 4.0. Each trial holds IMU data (``imu_gyr`` rad/s, ``imu_acc`` m/s²,
``imu_mag`` µT), the optical reference ``opt_quat`` (unit quaternion ``[w, x, y, z]``, body → ENU,
the same convention as poise), ``opt_pos`` (m), the boolean ``movement`` mask that selects the
samples to score, and the sampling rate (Hz).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poise.errors import PoiseError
from poise.io.recording import ImuRecording

__all__ = ["BroadTrial", "load_broad_trial", "list_broad_trials", "BroadFormatError"]

Array = NDArray[np.float64]
_FIELDS = ("imu_gyr", "imu_acc", "imu_mag", "opt_quat", "movement")


class BroadFormatError(PoiseError):
    """A BROAD file is missing a field, has inconsistent lengths, or cannot be read."""


@dataclass(frozen=True)
class BroadTrial:
    """One BROAD trial.

    Attributes
    ----------
    name : str
        Trial name (file stem), e.g. ``"01_undisturbed_slow_rotation_A"``.
    gyr : ndarray, shape (N, 3)
        Angular rate in rad/s, IMU frame.
    acc : ndarray, shape (N, 3)
        Specific force in m/s².
    mag : ndarray, shape (N, 3)
        Magnetic field in µT.
    quat_ref : ndarray, shape (N, 4)
        Optical reference orientation, body → ENU, ``[w, x, y, z]``; NaN where the optical
        system lost the marker.
    movement : ndarray of bool, shape (N,)
        Samples that count for the error metrics.
    rate_hz : float
        Sampling rate in Hz.
    pos_ref : ndarray, shape (N, 3) or None
        Optical position in m.
    """

    name: str
    gyr: Array
    acc: Array
    mag: Array
    quat_ref: Array
    movement: NDArray[np.bool_]
    rate_hz: float
    pos_ref: Array | None = None

    @property
    def dt(self) -> float:
        """Sample period in s."""
        return 1.0 / self.rate_hz

    def __len__(self) -> int:
        return len(self.gyr)

    def to_recording(self, path: str | Path | None = None) -> ImuRecording:
        """The trial as an :class:`~poise.io.recording.ImuRecording` (``t = k / rate``).

        Parameters
        ----------
        path : str or Path, optional
            The file it was read from (kept in ``source["path"]``).

        Returns
        -------
        ImuRecording
            ``ref_quat`` is the optical reference, ``extra["movement"]`` the scoring mask.
        """
        source = {
            "format": "broad",
            "name": self.name,
            "timestamps": False,
            "gaps": [],
            "jitter": 0.0,
        }
        if path is not None:
            source["path"] = str(path)
        return ImuRecording(
            t=np.arange(len(self)) / self.rate_hz,
            gyr=self.gyr,
            acc=self.acc,
            mag=self.mag,
            rate_hz=self.rate_hz,
            source=source,
            ref_quat=self.quat_ref,
            units={"gyr": "rad_s", "acc": "m_s2", "mag": "uT"},
            extra={"movement": self.movement},
        )


def _read_mat(path: Path) -> dict[str, np.ndarray]:
    import scipy.io as sio

    m = sio.loadmat(path)
    out = {k: np.asarray(v) for k, v in m.items() if not k.startswith("__")}
    out["sampling_rate"] = np.asarray(m.get("sampling_rate", np.nan)).ravel()[0]
    return out


def _read_hdf5(path: Path) -> dict[str, np.ndarray]:
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - h5py is a dependency
        raise BroadFormatError("reading .hdf5 needs h5py (pip install h5py)") from exc
    with h5py.File(path, "r") as f:
        out = {k: np.asarray(f[k]) for k in f}
        out["sampling_rate"] = float(f.attrs.get("sampling_rate", np.nan))
    return out


def load_broad_trial(path: str | Path) -> BroadTrial:
    """Load one BROAD trial from a ``.mat`` or ``.hdf5`` file.

    Parameters
    ----------
    path : str or Path
        A trial file: ``.mat``, ``.hdf5`` or ``.h5`` (case-insensitive), holding ``imu_gyr``,
        ``imu_acc``, ``imu_mag`` (N, 3), ``opt_quat`` (N, 4), ``movement`` (N,), a positive
        ``sampling_rate`` (Hz) and optionally ``opt_pos``.

    Returns
    -------
    BroadTrial
        Named after the file stem.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    BroadFormatError
        Unknown extension, unreadable file, a missing field or inconsistent lengths.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"BROAD trial not found: {p}")
    suffix = p.suffix.lower()
    try:
        if suffix == ".mat":
            raw = _read_mat(p)
        elif suffix in (".hdf5", ".h5"):
            raw = _read_hdf5(p)
        else:
            raise BroadFormatError(f"{p.name}: expected a .mat or .hdf5 BROAD file")
    except BroadFormatError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure is a format problem
        raise BroadFormatError(f"{p.name}: cannot read ({exc})") from exc
    missing = [k for k in _FIELDS if k not in raw]
    if missing:
        raise BroadFormatError(f"{p.name}: missing field(s) {', '.join(missing)}")
    gyr = np.ascontiguousarray(raw["imu_gyr"], dtype=np.float64)
    n = len(gyr)
    arrays = {}
    for key, width in (("imu_gyr", 3), ("imu_acc", 3), ("imu_mag", 3), ("opt_quat", 4)):
        a = np.ascontiguousarray(raw[key], dtype=np.float64)
        if a.shape != (n, width):
            raise BroadFormatError(f"{p.name}: {key} has shape {a.shape}, expected ({n}, {width})")
        arrays[key] = a
    movement = np.asarray(raw["movement"]).astype(bool).ravel()
    if movement.shape != (n,):
        raise BroadFormatError(f"{p.name}: movement has {movement.size} samples, expected {n}")
    rate = float(raw["sampling_rate"])
    if not (np.isfinite(rate) and rate > 0):
        raise BroadFormatError(f"{p.name}: no valid sampling_rate ({rate})")
    pos = raw.get("opt_pos")
    return BroadTrial(
        name=p.stem,
        gyr=arrays["imu_gyr"],
        acc=arrays["imu_acc"],
        mag=arrays["imu_mag"],
        quat_ref=arrays["opt_quat"],
        movement=movement,
        rate_hz=rate,
        pos_ref=None if pos is None else np.asarray(pos, dtype=np.float64),
    )


def list_broad_trials(directory: str | Path) -> list[Path]:
    """BROAD trial files in ``directory``, sorted by name; ``.hdf5`` preferred over ``.mat``.

    Parameters
    ----------
    directory : str or Path
        Directory holding the trials; a trial is a ``.mat``, ``.hdf5`` or ``.h5`` file whose
        name starts with two digits (``NN_name``). Subdirectories are not searched.

    Returns
    -------
    list of Path
        One file per trial name.

    Raises
    ------
    FileNotFoundError
        The directory does not exist or holds no trial.
    """
    d = Path(directory)
    if not d.is_dir():
        raise FileNotFoundError(f"BROAD directory not found: {d}")
    by_stem: dict[str, Path] = {}
    for f in sorted(d.iterdir()):
        is_trial = f.suffix.lower() in (".mat", ".hdf5", ".h5") and f.stem[:2].isdigit()
        if is_trial and (f.stem not in by_stem or f.suffix.lower() != ".mat"):
            by_stem[f.stem] = f
    if not by_stem:
        raise FileNotFoundError(f"no BROAD trials (NN_name.mat / .hdf5) in {d}")
    return [by_stem[k] for k in sorted(by_stem)]
