"""Reports from runs and sweeps: ``python -m osfd_torchrl.report RUN_OR_SWEEP_DIR``."""

from .build import write_report
from .collect import ReportError, Run, Skipped, find_runs, load_run, scan_runs

__all__ = ["ReportError", "Run", "Skipped", "find_runs", "load_run", "scan_runs", "write_report"]
