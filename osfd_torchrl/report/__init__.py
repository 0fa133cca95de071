"""Reports from runs and sweeps: ``python -m osfd_torchrl.report RUN_OR_SWEEP_DIR``."""

from .build import write_report
from .collect import ReportError, Run, find_runs, load_run

__all__ = ["ReportError", "Run", "find_runs", "load_run", "write_report"]
