"""The ``uav-harness report`` command: evaluation tables -> report PDF, PNGs and CSVs.

Thin entry point over :mod:`harness.reporting` (see :mod:`harness.reporting.build` for the
page list). Usage::

    uav-harness report results/pm results/jsb --out reports/NAME [--run runs/NAME ...]
    python -m harness.report results/pm --out reports/NAME

It reads only the files of docs/data-contracts.md and never imports simulation code.
"""

from __future__ import annotations

import argparse
from typing import Sequence

from harness.reporting import (
    FigureRecord,
    ReportSummary,
    SchemaError,
    add_report_arguments,
    build_report,
    load_results,
    run_report,
)

__all__ = [
    "FigureRecord",
    "ReportSummary",
    "SchemaError",
    "add_report_arguments",
    "build_report",
    "load_results",
    "run_report",
    "main",
]


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point (``python -m harness.report``), same arguments as the subcommand."""
    parser = add_report_arguments(
        argparse.ArgumentParser(prog="uav-harness report", description=__doc__.splitlines()[0])
    )
    return run_report(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
