"""Sweeps: many ordinary training runs over a grid of settings, scheduled by Ray Tune.

The sweep file's format, the folders and resuming are in docs/SWEEPS.md. Ray is imported inside
the functions only, so validating a sweep and summarising it work without the ``sweep`` extra.
"""
from __future__ import annotations

from uavsim.app.sweep.model import SUMMARY_MD, Sweep, SweepError, Trial
from uavsim.app.sweep.runner import resume_sweep, run_sweep, sweep_dir_for
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.summary import summary_rows, write_summary
from uavsim.app.sweep.trials import run_trial

__all__ = ["SUMMARY_MD", "Sweep", "SweepError", "Trial", "load_sweep", "resume_sweep", "run_sweep", "run_trial",
           "summary_rows", "sweep_dir_for", "write_summary"]
