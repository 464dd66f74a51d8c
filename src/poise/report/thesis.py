"""The thesis reproduced as one report: which sections, in which order, with what settings.

:func:`build_report` computes the sections (:mod:`~poise.report.thesis_theory`,
:mod:`~poise.report.thesis_sensors`, :mod:`~poise.report.thesis_fusion`,
:mod:`~poise.report.thesis_control`, :mod:`~poise.report.thesis_platform`) into a
:class:`~poise.report.model.Report`; :func:`poise.report.html.write_html` writes it as one
self-contained HTML file. ``poise report`` and ``poise demo`` call these; a quick report
leaves out :data:`NOT_IN_QUICK` unless it is named.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime

from poise.report.model import Report, Section

__all__ = [
    "SECTIONS",
    "NOT_IN_QUICK",
    "NOT_REPRODUCED",
    "THESIS_TITLE",
    "default_seeds",
    "build_report",
]

THESIS_TITLE = "Attitude measurement and control — the thesis reproduced by poise"

#: Section keys in report order (``poise report --section``).
SECTIONS = ("theory", "calibration", "fusion", "timing", "control", "platform")

#: Sections a quick report (``poise demo --quick``, ``poise report --quick``) leaves out
#: unless asked for by name: the platform twin's compilation (about 12 s on a cold cache)
#: would take most of the quick demo's time budget.
NOT_IN_QUICK = ("platform",)

#: Thesis figures the report does not redraw, and why.
NOT_REPRODUCED = (
    ("Figs 1–2", "photographs (a control moment gyroscope on the ISS, an air-bearing platform)"),
    ("Figs 3–7", "drawings of the angles, frames, a quaternion, the gravity and field vectors "
                 "and an infinitesimal rotation: conventions, pinned by poise's tests and "
                 "docs/conventions.md rather than drawn"),
    ("Figs 8–10", "illustrations of Gaussian fusion and of gyro/accelerometer signals with no "
                  "data behind them (poise.fusion.bayes computes 3.21–3.27)"),
    ("Fig. 20", "the 3-D model and a photograph of the prototype"),
    ("Fig. 27", "a sketch of the two accelerometers' placement (d1, d2; the twin's geometry is "
                "in poise.sim.twin_sensors)"),
)  # fmt: skip


def default_seeds(quick: bool) -> int:
    """Draws of the PID-vs-LQR Monte Carlo: 100 with ``quick``, else 1000.

    Parameters
    ----------
    quick : bool
        Quick mode.

    Returns
    -------
    int
    """
    return 100 if quick else 1000


def build_report(
    *,
    quick: bool = False,
    n_seeds: int | None = None,
    seed: int = 0,
    sections: Sequence[str] | None = None,
    firmware: bool = True,
    client: object = None,
    progress: Callable[[int, int, str], None] | None = None,
    command: str = "poise report",
) -> Report:
    """Compute the report.

    Parameters
    ----------
    quick : bool, default False
        Fewer Monte Carlo draws and timing samples (the figures are the same).
    n_seeds : int, optional
        Draws of the PID-vs-LQR Monte Carlo (default :func:`default_seeds`).
    seed : int, default 0
        Base seed of every simulation.
    sections : sequence of str, optional
        Keys of :data:`SECTIONS` to compute (default all, less :data:`NOT_IN_QUICK` with
        ``quick``), in report order.
    firmware : bool, default True
        Measure the firmware's cycles on simavr when the AVR toolchain is present.
    client : distributed.Client, optional
        Run the Monte Carlo on a Dask cluster.
    progress : callable(done, total, label), optional
        Called before each section (``done`` sections finished of ``total``) and at the end.
    command : str, default "poise report"
        The command line that made the report (shown in it).

    Returns
    -------
    Report

    Raises
    ------
    ValueError
        For an unknown section key or ``n_seeds < 1``.
    """
    if sections is None:
        sections = [k for k in SECTIONS if not (quick and k in NOT_IN_QUICK)]
    keys = list(dict.fromkeys(sections))
    unknown = [k for k in keys if k not in SECTIONS]
    if unknown:
        raise ValueError(f"unknown report section(s) {unknown}; expected some of {SECTIONS}")
    keys = [k for k in SECTIONS if k in keys]
    n = default_seeds(quick) if n_seeds is None else int(n_seeds)
    if n < 1:
        raise ValueError(f"n_seeds must be >= 1; got {n_seeds}")
    t0 = time.perf_counter()
    out: list[Section] = []
    cal_data: dict | None = None
    gyro = None

    def step(i: int, label: str) -> None:
        if progress is not None:
            progress(i, len(keys), label)

    for i, key in enumerate(keys):
        step(i, key)
        if key == "theory":
            from poise.report.thesis_theory import theory_section

            out.append(theory_section())
        elif key == "calibration":
            from poise.report.thesis_sensors import calibration_section

            sec, gyro = calibration_section(seed)
            cal_data = sec.data
            out.append(sec)
        elif key == "fusion":
            from poise.report.thesis_fusion import filter_comparison_section

            out.append(
                filter_comparison_section(
                    seed,
                    gyro_bias=None if gyro is None else float(gyro.bias[1]),
                    gyro_scale=None if gyro is None else gyro.scale,
                    acc_cal=cal_data,
                )
            )
        elif key == "timing":
            from poise.report.thesis_fusion import timing_section

            out.append(timing_section(quick=quick, firmware=firmware, seed=seed))
        elif key == "platform":
            from poise.report.thesis_platform import platform_section

            out.append(platform_section(seed))
        else:
            from poise.report.thesis_control import control_section

            def mc(done: int, total: int, i: int = i) -> None:
                step(i, f"control: {done}/{total} runs")

            out.append(control_section(n, seed=seed, client=client, progress=mc))
    step(len(keys), "done")
    from poise import __version__

    meta = {
        "poise_version": __version__,
        "created": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
        "quick": quick,
        "monte_carlo_draws": n if "control" in keys else None,
        "seed": seed,
        "sections": keys,
        "seconds": time.perf_counter() - t0,
    }
    return Report(THESIS_TITLE, out, meta, list(NOT_REPRODUCED))
