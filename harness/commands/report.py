"""``uav-harness report``: evaluation tables -> report PDF, PNGs and CSVs.

    uav-harness report results/pm results/jsb --out reports/NAME [--run runs/NAME ...] [--title T] [--dpi N]
    uav-harness report --sweep sweeps/NAME --out reports/NAME

Command-line glue over :func:`harness.reporting.build_report` (page list in
:mod:`harness.reporting.build`) and :func:`harness.reporting.sweep.build_sweep_report`. It reads only
the files of docs/data-contracts.md and never imports simulation code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.commands.argtypes import existing_dir, int_range, out_dir


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-harness report RESULTS... --out reports/NAME [--run RUN_DIR ...]``."""
    parser.add_argument(
        "results",
        nargs="*",
        type=Path,
        metavar="RESULTS",
        help="evaluation results folders (the --out of `uav-harness evaluate`), e.g. one per backend",
    )
    parser.add_argument(
        "--sweep",
        type=Path,
        default=None,
        metavar="SWEEP_DIR",
        help="a sweep folder (`uav-harness sweep ... --out SWEEP_DIR`): write its ablation pages "
        "(success per axis value, seeds as points, learning curves per cell)",
    )
    parser.add_argument(
        "--out",
        required=True,
        type=out_dir("report folder"),
        metavar="DIR",
        help="report folder to write (report.pdf, PNGs, CSVs), e.g. reports/NAME",
    )
    parser.add_argument(
        "--run",
        dest="runs",
        action="append",
        default=[],
        type=existing_dir("training run folder"),
        metavar="RUN_DIR",
        help="training run folder with episodes.csv for learning curves (repeatable)",
    )
    parser.add_argument("--title", default=None, help="title of the report (default: from the inputs)")
    parser.add_argument(
        "--dpi",
        type=int_range(10, 1200, "the PNG resolution in dots per inch"),
        default=150,
        help="resolution of the PNG files (default 150)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the ``report`` subcommand; returns the exit status (2 on a bad input table)."""
    from harness.reporting import SchemaError, build_report

    try:
        if getattr(args, "sweep", None) is not None:
            if args.results or args.runs:
                raise SchemaError(
                    "--sweep writes a sweep's own report: drop the RESULTS folders and --run "
                    "(its cells' results and training logs are read from the sweep folder)"
                )
            from harness.reporting.sweep import build_sweep_report

            summary = build_sweep_report(args.sweep, args.out, title=args.title, dpi=args.dpi)
        else:
            summary = build_report(args.results, args.out, runs=args.runs, title=args.title, dpi=args.dpi)
    except SchemaError as e:
        print(f"uav-harness report: error: {e}", file=sys.stderr)
        return 2
    print(summary.describe())
    return 0
