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
    if args.trials < 1:
        raise ConfigError(f"--trials {args.trials} must be >= 1")
    if args.scenarios is not None and not args.scenarios:
        raise ConfigError(
            "--scenarios is given without a name: nothing to evaluate; give scenario or scenario/case names, "
            "e.g. --scenarios scenario1 scenario2/c, or drop --scenarios for all"
        )
    from harness.evaluate import evaluate_policy_to  # after the checks: bad input fails before slow imports
    from harness.reporting import build_report

    out = Path(args.out)
    jsbsim_trials = args.trials if args.jsbsim_trials is None else args.jsbsim_trials
    plan = [("pointmass", args.trials)] + ([("jsbsim", jsbsim_trials)] if jsbsim_trials > 0 else [])
    if jsbsim_trials == 0:
        print("--jsbsim-trials 0: JSBSim skipped, the report covers the point mass only", file=sys.stderr)
    folders = []
    for backend, n in plan:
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
