"""The thesis report's pieces: what it reproduces, the numbers beside the thesis's, the page."""

from __future__ import annotations

import json
import math
import re

import pytest

from poise.report.html import render_html
from poise.report.model import Comparison, Report, Section
from poise.report.thesis import NOT_IN_QUICK, NOT_REPRODUCED, SECTIONS, build_report

FIGURES = [f"Fig. {n}" for n in (11, 12, 13)] + ["Figs 14–15"]
FIGURES += [f"Fig. {n}" for n in (16, 17, 18, 19, 21, 22, 23, 24, 25, 26, 28, 29)]


def _comparison(rep: Report, start: str) -> Comparison:
    return next(c for c in rep.comparisons() if c.quantity.startswith(start))


def test_reproduces_every_data_figure_and_both_tables(quick_report: Report) -> None:
    assert quick_report.reproduced() == FIGURES + ["Table 1", "Table 2"]
    assert [s.key for s in quick_report.sections] == [k for k in SECTIONS if k not in NOT_IN_QUICK]
    assert {a for a, _ in quick_report.not_reproduced} == {a for a, _ in NOT_REPRODUCED}
    for s in quick_report.sections:
        for f in s.figures:
            assert f.image.startswith("data:image/png;base64,") and len(f.image) > 10_000
            assert f.command, f.label


def test_numbers_beside_the_thesis(quick_report: Report) -> None:
    # each simulated procedure recovers the thesis's figure within its own noise
    bias = _comparison(quick_report, "gyro bias")
    assert bias.thesis == -1.764 and abs(bias.poise - bias.thesis) < 0.03
    var = _comparison(quick_report, "gyro noise variance")
    assert var.thesis == 0.1166 and abs(var.relative_difference) < 0.1
    scale = _comparison(quick_report, "gyro scale")
    assert abs(scale.thesis - 1.0167) < 1e-4 and abs(scale.poise - scale.thesis) < 0.003
    assert abs(_comparison(quick_report, "90° turn").poise - 91.5) < 0.3
    slope = _comparison(quick_report, "σ²_acc slope")
    icpt = _comparison(quick_report, "σ²_acc at rest")
    assert (slope.thesis, icpt.thesis) == (0.078, 0.1442)
    assert abs(slope.relative_difference) < 0.1 and abs(icpt.relative_difference) < 0.1
    assert _comparison(quick_report, "complementary filter gain").poise == 0.97
    py = _comparison(quick_report, "Kalman / complementary time, Python")
    assert py.thesis == 3.24 and py.poise > 1.0
    fw = [c for c in quick_report.comparisons() if "ATmega328P" in c.quantity]
    timing = next(s for s in quick_report.sections if s.key == "timing")
    if "atmega328p_us" in timing.data:  # the AVR toolchain is here: exact simavr counts
        assert len(fw) == 2 and all(c.poise > 1.0 for c in fw)
    else:  # the report says why instead of failing
        assert len(fw) == 1 and math.isnan(fw[0].poise) and "not measured" in fw[0].note


def test_tables_set_poise_beside_the_printed_values(quick_report: Report) -> None:
    cal = next(s for s in quick_report.sections if s.key == "calibration")
    t1 = next(t for t in cal.tables if t.label == "Table 1")
    assert t1.rows[0][0] == "X axis" and t1.rows[0][1].endswith("(9.60)")
    pos = float(t1.rows[0][1].split()[0])
    assert abs(pos - 9.60) < 0.03
    t2 = next(t for t in cal.tables if t.label == "Table 2")
    assert t2.rows[2][4].endswith("(9.99)") and "slip" in t2.caption


def test_control_verdict_and_json(quick_report: Report) -> None:
    ctl = next(s for s in quick_report.sections if s.key == "control")
    assert ctl.notes[0].startswith("Verdict: Over 40 paired draws")
    assert {r[1] for r in ctl.tables[0].rows} == {"PID", "LQR"}
    assert "poise study pid-vs-lqr --seeds 10000" in ctl.intro
    d = json.loads(json.dumps(quick_report.as_dict(), allow_nan=True))
    assert d["reproduced"][-2:] == ["Table 1", "Table 2"]
    assert d["sections"]["control"]["data"]["study"]["n_draws"] == 40


def test_page_is_self_contained(quick_report: Report) -> None:
    page = render_html(quick_report)
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert "<script" not in page and "@import" not in page
    assert not re.search(r"""(src|href)=["'](https?:)?//""", page)
    assert page.count("<img ") == sum(len(s.figures) for s in quick_report.sections)


def test_escapes_text_and_rejects_unknown_sections() -> None:
    rep = Report("<b>x</b>", [Section("theory", "a & b", intro="<script>")], {"seconds": 0.0})
    page = render_html(rep)
    assert "&lt;b&gt;x&lt;/b&gt;" in page and "&lt;script&gt;" in page and "<script" not in page
    with pytest.raises(ValueError, match="unknown report section"):
        build_report(sections=["nope"])
    with pytest.raises(ValueError, match="n_seeds"):
        build_report(sections=["theory"], n_seeds=0)
