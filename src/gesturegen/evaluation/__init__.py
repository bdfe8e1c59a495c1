"""Objective evaluation: metrics, statistics, baselines and ``gesturegen evaluate``."""

from .evaluate import CONDITIONS, evaluate
from .report import format_table, write_report

__all__ = ["evaluate", "CONDITIONS", "format_table", "write_report"]
