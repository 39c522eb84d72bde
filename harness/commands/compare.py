"""``uav-harness compare``: evaluate policies on both backends with the same seeds, then report.

Simulation happens here (through :mod:`harness.evaluate`); the report step only reads the
written tables (:mod:`harness.reporting`), keeping the one-way data flow.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.commands.argtypes import SEED, nonneg_int, out_dir, positive_int
from harness.config import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default="shipped", help="'shipped', 'scripted' or a policy file")
    p.add_argument(
        "--trials", type=positive_int("trials per case"), default=30, help="trials per case on the point-mass backend"
    )
    p.add_argument(
        "--jsbsim-trials",
        type=nonneg_int("JSBSim trials per case"),
        default=None,
        help="trials per case on JSBSim (default: --trials; 0 skips JSBSim)",
    )
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--scenarios", nargs="*", default=None, help="scenario or scenario/case names (default: all)")
    p.add_argument(
        "--aircraft",
        default=None,
        help="aircraft file (default: the policy card's, else f16); missions are scaled by its [missions]",
    )
    p.add_argument(
        "--out",
        type=out_dir("report folder"),
        default="reports/compare",
        help="report folder; results go to OUT/results/",
    )


def run(args: argparse.Namespace) -> int:
    from harness.evaluate import evaluate_policy_to
    from harness.reporting import build_report

    if args.trials < 1:
        raise ConfigError(f"--trials {args.trials} must be >= 1")
    out = Path(args.out)
    folders = []
    for backend, n in (("pointmass", args.trials), ("jsbsim", args.jsbsim_trials or args.trials)):
        print(f"evaluating {args.policy} on {backend} ({n} trials per case)", file=sys.stderr)
        folders.append(
            evaluate_policy_to(
                out / "results" / f"{backend}-{Path(args.policy).stem}",
                args.policy,
                backend,
                scenarios=args.scenarios,
                trials=n,
                seed=args.seed,
                aircraft=args.aircraft,
            ).out
        )
    summary = build_report(folders, out)
    print(summary.describe())
    return 0
