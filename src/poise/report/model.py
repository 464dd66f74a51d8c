"""What the thesis report holds: sections of figures, tables and numbers beside the thesis's.

The sections (:mod:`poise.report.thesis_theory`, :mod:`~poise.report.thesis_sensors`,
:mod:`~poise.report.thesis_fusion`, :mod:`~poise.report.thesis_control`) compute their content
and return a :class:`Section`; :mod:`poise.report.html` renders a :class:`Report` as one
self-contained HTML page. Figures are kept as ``data:`` URIs (base64 PNG), so nothing the page
shows is fetched from anywhere.
"""

from __future__ import annotations

import base64
import io
import math
from dataclasses import dataclass, field
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = [
    "Figure",
    "Table",
    "Comparison",
    "Section",
    "Report",
    "png_data_uri",
]

#: Resolution of the embedded figures, dots per inch (the page scales them to its width).
DPI = 80


def png_data_uri(fig: plt.Figure, dpi: float = DPI) -> str:
    """Render a matplotlib figure as a ``data:image/png;base64,…`` URI and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (closed afterwards).
    dpi : float, default 80
        Resolution in dots per inch.

    Returns
    -------
    str
        The URI (ASCII).
    """
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


@dataclass(frozen=True)
class Figure:
    """One reproduced figure.

    Attributes
    ----------
    label : str
        The thesis's number, e.g. ``"Fig. 21"`` (or ``"poise"`` for a figure of poise's own).
    title : str
        What it shows.
    image : str
        The picture as a ``data:`` URI.
    caption : str
        How it was made and what to read in it.
    command : str
        How to reproduce it (a shell command or a Python call).
    """

    label: str
    title: str
    image: str
    caption: str = ""
    command: str = ""


@dataclass(frozen=True)
class Table:
    """One reproduced table (cells already formatted).

    Attributes
    ----------
    label : str
        ``"Table 1"``, or a name for a table of poise's own.
    title : str
    columns : tuple of str
        Column headings.
    rows : tuple of tuple of str
        The cells, row by row.
    caption : str
    command : str
        How to reproduce it.
    """

    label: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""
    command: str = ""


@dataclass(frozen=True)
class Comparison:
    """A number the thesis gives, and poise's figure for the same quantity.

    Attributes
    ----------
    quantity : str
        What is compared (with its unit), e.g. ``"gyro bias on y (°/s)"``.
    thesis : float
        The thesis's value (in the unit of ``quantity``).
    poise : float
        poise's measured value, same unit (NaN: not measured in this run, see ``note``).
    where : str
        Where the thesis gives it (``"5.1, Fig. 21"``).
    note : str
        How poise's figure was obtained, and why it may differ.
    digits : int
        Significant digits to print.
    """

    quantity: str
    thesis: float
    poise: float
    where: str = ""
    note: str = ""
    digits: int = 4

    @property
    def relative_difference(self) -> float:
        """``(poise − thesis) / |thesis|`` (NaN when either is missing or the thesis's is 0)."""
        if not (math.isfinite(self.poise) and math.isfinite(self.thesis)) or self.thesis == 0:
            return math.nan
        return (self.poise - self.thesis) / abs(self.thesis)

    def format(self, value: float) -> str:
        """``value`` with :attr:`digits` significant digits ("—" when not finite).

        Parameters
        ----------
        value : float
            In the unit of :attr:`quantity`.

        Returns
        -------
        str
        """
        return f"{value:.{self.digits}g}" if math.isfinite(value) else "—"


@dataclass
class Section:
    """One part of the report.

    Attributes
    ----------
    key : str
        Short name (``"theory"``, ``"calibration"``, ``"fusion"``, ``"timing"``, ``"control"``),
        also the HTML anchor and the ``poise report --section`` choice.
    title : str
    intro : str
        A paragraph of plain text.
    figures, tables, comparisons : list
        Its :class:`Figure`, :class:`Table` and :class:`Comparison` items.
    notes : list of str
        Further paragraphs (what was not reproduced, and why; caveats).
    data : dict
        The section's numbers for the JSON output (JSON-able values).
    seconds : float
        Wall time spent computing it, s.
    """

    key: str
    title: str
    intro: str = ""
    figures: list[Figure] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0


@dataclass
class Report:
    """The whole report.

    Attributes
    ----------
    title : str
    sections : list of Section
    meta : dict
        Version, options (quick, seeds), timings, the command that made it.
    not_reproduced : list of (str, str)
        Thesis figures the report does not redraw, with the reason.
    """

    title: str
    sections: list[Section]
    meta: dict[str, Any] = field(default_factory=dict)
    not_reproduced: list[tuple[str, str]] = field(default_factory=list)

    def comparisons(self) -> list[Comparison]:
        """Every section's comparisons, in order."""
        return [c for s in self.sections for c in s.comparisons]

    def reproduced(self) -> list[str]:
        """Labels of the thesis figures and tables the report reproduces, in order."""
        figs = [f.label for s in self.sections for f in s.figures]
        tables = [t.label for s in self.sections for t in s.tables]
        thesis = [x for x in figs if x.startswith(("Fig.", "Figs"))]
        thesis += [x for x in tables if x.startswith("Table")]
        return list(dict.fromkeys(thesis))

    def as_dict(self) -> dict[str, Any]:
        """The report without its pictures, as JSON-able data."""
        return {
            "title": self.title,
            "meta": self.meta,
            "reproduced": self.reproduced(),
            "not_reproduced": [{"label": a, "why": b} for a, b in self.not_reproduced],
            "comparisons": [
                {
                    "quantity": c.quantity,
                    "thesis": c.thesis,
                    "poise": c.poise,
                    "relative_difference": c.relative_difference,
                    "where": c.where,
                    "note": c.note,
                }
                for c in self.comparisons()
            ],
            "sections": {
                s.key: {
                    "title": s.title,
                    "seconds": s.seconds,
                    "figures": [
                        {"label": f.label, "title": f.title, "command": f.command}
                        for f in s.figures
                    ],
                    "tables": [
                        {
                            "label": t.label,
                            "title": t.title,
                            "columns": list(t.columns),
                            "rows": [list(r) for r in t.rows],
                            "command": t.command,
                        }
                        for t in s.tables
                    ],  # fmt: skip
                    "data": s.data,
                }
                for s in self.sections
            },
        }
