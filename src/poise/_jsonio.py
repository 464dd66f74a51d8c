"""The one JSON writer of poise's results (private): NaN/inf become ``null``, NumPy arrays and
scalars become lists and numbers, and files are written atomically in one format."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["json_safe", "json_text", "write_json"]


def json_safe(x: Any) -> Any:
    """``x`` with every non-finite float (in nested dicts, lists and tuples) replaced by None.

    NumPy arrays become (nested) lists and NumPy scalars Python numbers, checked the same way.

    Parameters
    ----------
    x : any
        A JSON-like structure.

    Returns
    -------
    any
        The same structure (tuples and arrays as lists, dict keys as str), strict-JSON safe.
    """
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.generic):
        return json_safe(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x


def json_text(obj: Any, indent: int | None = 2) -> str:
    """``obj`` as strict JSON text (:func:`json_safe` applied), ending with a newline.

    Parameters
    ----------
    obj : any
        JSON-like structure; objects JSON does not know are written as ``str``.
    indent : int or None, default 2
        As :func:`json.dumps`.

    Returns
    -------
    str
    """
    return json.dumps(json_safe(obj), indent=indent, default=str, allow_nan=False) + "\n"


def write_json(path: str | Path, obj: Any, indent: int | None = 2) -> Path:
    """Write ``obj`` as JSON to ``path``, atomically (its directory must exist).

    The file is replaced only by a complete one and keeps its permission bits
    (:func:`poise.io._atomic.atomic_write`).

    Parameters
    ----------
    path : str or Path
        Output file.
    obj : any
        JSON-like structure (see :func:`json_text`).
    indent : int or None, default 2
        As :func:`json.dumps`.

    Returns
    -------
    Path
        The written file.
    """
    from poise.io._atomic import atomic_write_text

    return atomic_write_text(path, json_text(obj, indent))
