"""Figures and reports (matplotlib, non-interactive Agg backend)."""

from __future__ import annotations

from poise.report.figures import demo_figure, twin_figure

__all__ = ["demo_figure", "twin_figure"]
