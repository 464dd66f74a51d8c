"""Sensor fusion: 1-D estimators (thesis 3.2, 5.2) and 3-D attitude filters with one interface.

See :mod:`poise.fusion.base` for the interface and :mod:`poise.fusion.registry` for names.
"""

from __future__ import annotations

from poise.fusion.base import AttitudeFilter, FilterResult
from poise.fusion.registry import available_filters, get_filter

__all__ = ["AttitudeFilter", "FilterResult", "available_filters", "get_filter"]
