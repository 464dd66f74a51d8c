"""The one JSON writer of poise's results (private): NaN/inf become ``null``, files are
written in one place with one format."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = ["json_safe", "write_json"]


def json_safe(x: Any) -> Any:
    """``x`` with every non-finite float (in nested dicts, lists and tuples) replaced by None.

    Parameters
    ----------
    x : any
        A JSON-like structure.

    Returns
    -------
    any
        The same structure (tuples as lists), strict-JSON safe.
    """
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x


def write_json(path: str | Path, obj: Any, indent: int | None = 2) -> Path:
    """Write ``obj`` as JSON to ``path`` (replaced; its directory must exist).

    Parameters
    ----------
    path : str or Path
        Output file.
    obj : any
        JSON-like structure; objects JSON does not know are written as ``str``.
    indent : int or None, default 2
        As :func:`json.dumps`.

    Returns
    -------
    Path
        The written file.
    """
    p = Path(path)
    p.write_text(json.dumps(obj, indent=indent, default=str))
    return p
