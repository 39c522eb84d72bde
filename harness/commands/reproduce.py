"""``uav-harness reproduce``: the paper's experiments end to end, printed beside its numbers.

    uav-harness reproduce [--budget quick|paper] [--seeds N] [--trials N] [--label NAME] [--out reports/reproduce]

Command-line glue only: what is trained, evaluated and tabulated is :func:`harness.reproduce.reproduce`
(its module docstring tells the experiments and how reruns resume).
"""

from __future__ import annotations

import argparse
import sys
import time

from harness.commands.argtypes import out_dir, positive_int
from harness.reproduce import DEFAULT_BASELINE_CONFIG, DEFAULT_CONFIG


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--budget", default="quick", help="episode budget: paper (the paper's episode counts) or quick (x0.1)"
    )
    p.add_argument(
        "--seeds",
        type=positive_int("the number of training seeds"),
        default=1,
        help="number of training seeds (0..N-1)",
    )
    p.add_argument(
        "--trials",
        type=positive_int("trials per case"),
        default=100,
        help="evaluation trials per case; random missions: 300 per subgoal count at >= 100 (else 3 per "
        "trial, at least 10), one trial each",
    )
    p.add_argument(
        "--config",
        default=DEFAULT_CONFIG,
        help="curriculum training config (default curriculum/paper.toml)",
    )
    p.add_argument(
        "--baseline-config",
        default=DEFAULT_BASELINE_CONFIG,
        help="baseline training config, or 'none' to train no baseline (default curriculum/baseline.toml)",
    )
    p.add_argument(
        "--label",
        default="",
        help="prefix of this config's runs, result folders and policy labels (LABEL:curriculum), so "
        "several configs can share one --out; default: none",
    )
    p.add_argument(
        "--runs-dir",
        type=out_dir("training runs folder"),
        default="runs/reproduce",
        help="where training runs go (a folder; created if missing)",
    )
    p.add_argument(
        "--out",
        type=out_dir("report folder"),
        default="reports/reproduce",
        help="report folder (results under OUT/results)",
    )


def run(args: argparse.Namespace) -> int:
    """Run :func:`harness.reproduce.reproduce` with the flags; print the tables and the report summary."""
    from harness.reproduce import reproduce

    t0 = time.perf_counter()
    res = reproduce(
        args.out,
        budget=args.budget,
        seeds=args.seeds,
        trials=args.trials,
        config=args.config,
        baseline_config=None if args.baseline_config.lower() == "none" else args.baseline_config,
        label=args.label,
        runs_dir=args.runs_dir,
    )
    print(res.tables)
    print(res.report.describe())
    print(f"[reproduce] done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0
