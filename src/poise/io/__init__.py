"""Data in and out: datasets (BROAD), IMU logs, orientation files."""

from __future__ import annotations

from poise.io.broad import BroadTrial, list_broad_trials, load_broad_trial

__all__ = ["BroadTrial", "load_broad_trial", "list_broad_trials"]
