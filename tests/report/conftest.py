"""One quick report for the report tests (built once per test process)."""

from __future__ import annotations

import pytest

from poise.report.model import Report
from poise.report.thesis import build_report


@pytest.fixture(scope="session")
def quick_report() -> Report:
    """The thesis report in quick mode with a 40-draw Monte Carlo (firmware when possible)."""
    return build_report(quick=True, n_seeds=40, command="pytest")
