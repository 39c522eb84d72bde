"""Report generation from evaluation tables: PDF/PNG/CSV, no simulation imports.

Public API (also re-exported by :mod:`harness.report`): :func:`build_report`,
:class:`ReportSummary`, :class:`SchemaError`, :func:`add_report_arguments`,
:func:`run_report`, :func:`load_results`. Modules: ``io`` (schemas, validation, atomic
writes), ``tables`` (the numbers behind each figure), ``figures`` (drawing), ``build``
(pages, PDF, CLI glue).
"""

from harness.reporting.build import FigureRecord, ReportSummary, add_report_arguments, build_report, run_report
from harness.reporting.io import SchemaError, load_results

__all__ = [
    "FigureRecord",
    "ReportSummary",
    "SchemaError",
    "add_report_arguments",
    "build_report",
    "load_results",
    "run_report",
]
