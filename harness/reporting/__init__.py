"""Report generation from evaluation tables: PDF/PNG/CSV, no simulation imports.

Public API: :func:`build_report`, :class:`ReportSummary`, :class:`SchemaError`,
:func:`load_results`. Modules: ``io`` (schemas, validation, atomic writes), ``tables`` (the
numbers behind each figure), ``figures`` (drawing), ``build`` (pages, PDF). The command line
(``uav-harness report``) is :mod:`harness.commands.report`.
"""

from harness.reporting.build import FigureRecord, ReportSummary, build_report
from harness.reporting.io import SchemaError, load_results

__all__ = [
    "FigureRecord",
    "ReportSummary",
    "SchemaError",
    "build_report",
    "load_results",
]
