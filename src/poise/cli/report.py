"""``poise report``: the thesis reproduced as one self-contained HTML file.

Figures 11–29 and Tables 1–2 of the thesis recomputed by poise (theory, calibration, the
filter comparison, running times on Python and the simulated ATmega328P, and the PID-vs-LQR
Monte Carlo), each number beside the thesis's and each figure with the command that
reproduces it. ``poise demo`` writes the same report. Progress by section goes to stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from poise.cli._common import (
    PoiseCommand,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    json_option,
    json_to_stdout,
    note,
    wrote,
)

__all__ = ["report", "make_report", "summary_lines"]

_SECTIONS = ("theory", "calibration", "fusion", "timing", "control", "platform")


def summary_lines(rep: Any) -> list[str]:
    """The report's headline for the terminal: reproduced items and the numbers compared.

    Parameters
    ----------
    rep : Report
        From :func:`poise.report.thesis.build_report`.

    Returns
    -------
    list of str
    """
    lines = [f"reproduced: {', '.join(rep.reproduced()) or 'none'}"]
    for c in rep.comparisons():
        lines.append(f"  {c.quantity:<58} thesis {c.format(c.thesis):>9}   poise "
                     f"{c.format(c.poise):>9}")  # fmt: skip
    for s in rep.sections:
        lines += [n for n in s.notes if n.startswith("Verdict:")]
    return lines


def make_report(
    path: Path,
    *,
    quick: bool,
    n_seeds: int | None,
    seed: int,
    sections: tuple[str, ...] | None,
    firmware: bool,
    command: str,
) -> Any:
    """Build the report with a progress bar and write it to ``path`` (shared with the demo).

    Parameters
    ----------
    path : Path
        The HTML file.
    quick : bool
        Quick mode (fewer Monte Carlo draws and timing samples).
    n_seeds : int or None
        Monte Carlo draws (None: the default for ``quick``).
    seed : int
        Base seed.
    sections : tuple of str or None
        Sections to compute (None: all).
    firmware : bool
        Measure the firmware on simavr when possible.
    command : str
        The command line, shown in the report.

    Returns
    -------
    Report
    """
    from poise.cli._progress import Progress
    from poise.report.html import write_html
    from poise.report.thesis import build_report

    bar: Progress | None = None

    def show(done: int, total: int, label: str) -> None:
        nonlocal bar
        if bar is None:
            bar = Progress(total, "report", unit=" sections")
        bar.update(done, item=label)

    try:
        rep = build_report(quick=quick, n_seeds=n_seeds, seed=seed, sections=sections,
                           firmware=firmware, progress=show, command=command)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    write_html(rep, path)
    return rep


@click.command("report", cls=PoiseCommand)
@click.option(
    "-o", "--output", "output", type=click.Path(dir_okay=False, path_type=Path),
    default=Path("report.html"), show_default=True, help="The HTML file to write.",
)  # fmt: skip
@click.option("--quick", is_flag=True, help="100 Monte Carlo draws and fewer timing samples.")
@click.option(
    "--seeds", "n_seeds", type=click.IntRange(min=1, max=1_000_000), default=None,
    help="Draws of the PID-vs-LQR Monte Carlo [default: 1000, or 100 with --quick].",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Base seed.")
@click.option(
    "--section", "sections", type=click.Choice(_SECTIONS), multiple=True,
    help="Compute only this section (repeatable) [default: all].",
)  # fmt: skip
@click.option(
    "--firmware/--no-firmware", default=True, show_default=True,
    help="Measure the firmware's cycle counts on simavr (when the AVR toolchain is present).",
)  # fmt: skip
@json_option("the report's numbers (no pictures)")
def report(
    output: Path, quick: bool, n_seeds: int | None, seed: int, sections: tuple[str, ...],
    firmware: bool, json_path: Path | None,
) -> None:  # fmt: skip
    """Write the thesis reproduced by poise as one self-contained HTML file.

    Figures 11-29 and Tables 1-2: LTI theory, sensor calibration and noise (simulated runs
    through poise.calibrate), Kalman vs complementary filter, running times (Python and the
    firmware on a simulated ATmega328P), and the PID-vs-LQR Monte Carlo with its verdict;
    every thesis number beside poise's, and how to reproduce each figure.
    """
    check_paths({"--output": output, "--json": json_path})
    check_writable(output, create=True)
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path, create=True)
    command = "poise " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["report"] else "poise report"
    rep = make_report(output, quick=quick, n_seeds=n_seeds, seed=seed,
                      sections=sections or None, firmware=firmware, command=command)  # fmt: skip
    echo_result("\n".join(summary_lines(rep)))
    emit_json(json_path, rep.as_dict())
    note(f"report: {len(rep.sections)} sections in {rep.meta['seconds']:.1f} s")
    wrote(output)
