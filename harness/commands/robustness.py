"""``uav-harness robustness``: success vs wind speed and turbulence level, both backends, several policies.

    uav-harness robustness --out reports/robustness                       # shipped + scripted, both backends
    uav-harness robustness --jsbsim-trials 3 --trials 10 --out /tmp/rob   # a small run
    uav-harness robustness --policy runs/X/final_policy.zip scripted --backends pointmass --out ...

Flies :class:`harness.robustness.RobustnessPlan` (each cell an evaluation folder under
``OUT/results/``, reused when rerun) and writes ``OUT/tables/robustness.csv``,
``OUT/robustness.png|pdf`` and ``OUT/robustness.md``.
"""

from __future__ import annotations

import argparse

from harness.commands.argtypes import SEED, name_text, out_dir, positive_int
from harness.commands.wind import add_twin_argument
from harness.config import ConfigError
from harness.disturbance import TURBULENCE_LEVELS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        nargs="+",
        default=["shipped", "scripted"],
        help="policies: shipped, scripted and/or policy files (default: shipped scripted)",
    )
    p.add_argument(
        "--label",
        type=name_text("the policy label"),
        nargs="*",
        default=None,
        help="labels of the policies in the tables and result folders (one per --policy; default: from each policy)",
    )
    p.add_argument("--backends", nargs="+", default=["pointmass", "jsbsim"], choices=["pointmass", "jsbsim"])
    p.add_argument("--scenarios", nargs="+", default=["scenario2"], help="scenario or scenario/case names")
    p.add_argument(
        "--wind-speeds",
        type=float,
        nargs="+",
        default=[0.0, 5.0, 10.0, 15.0, 20.0],
        help="wind speeds (m/s) of the wind series (no turbulence)",
    )
    p.add_argument("--wind-from-deg", type=float, default=270.0, help="direction the wind blows from (deg)")
    p.add_argument("--turbulence-levels", nargs="+", default=list(TURBULENCE_LEVELS), choices=TURBULENCE_LEVELS)
    p.add_argument("--turbulence-wind-mps", type=float, default=10.0, help="steady wind of the turbulence series")
    p.add_argument(
        "--trials", type=positive_int("trials per case"), default=30, help="trials per case on the point mass"
    )
    p.add_argument(
        "--jsbsim-trials",
        type=positive_int("JSBSim trials per case"),
        default=10,
        help="trials per case on JSBSim (small: 2-3)",
    )
    p.add_argument("--seed", type=SEED, default=0, help="trial t of every cell uses seed + t (also its gusts)")
    p.add_argument("--workers", type=positive_int("JSBSim worker processes"), default=2, help="JSBSim worker processes")
    add_twin_argument(p)
    p.add_argument("--max-episode-steps", type=positive_int("steps per episode"), default=2000)
    p.add_argument("--out", type=out_dir(), default="reports/robustness", help="output folder")


def run(args: argparse.Namespace) -> int:
    from harness.robustness import RobustnessPlan, run_sweep, write_robustness

    if args.label is not None and not args.label:  # `--label` alone: it would silently mean no labels
        raise ConfigError(
            f"--label is given without a value; give one label per --policy ({len(args.policy)} here) or drop --label"
        )
    plan = RobustnessPlan(
        policies=tuple(args.policy),
        backends=tuple(args.backends),
        scenarios=tuple(args.scenarios),
        wind_speeds_mps=tuple(args.wind_speeds),
        wind_from_deg=args.wind_from_deg,
        turbulence_levels=tuple(args.turbulence_levels),
        turbulence_wind_mps=args.turbulence_wind_mps,
        trials=args.trials,
        jsbsim_trials=args.jsbsim_trials,
        seed=args.seed,
        workers=args.workers,
        twin=args.twin,
        max_episode_steps=args.max_episode_steps,
        labels=tuple(args.label or ()),
    )
    trials = run_sweep(plan, args.out)
    table = write_robustness(plan, trials, args.out)
    from harness.reporting.robustness import robustness_markdown

    print(robustness_markdown(table))
    print(f"wrote {args.out}/tables/robustness.csv, {args.out}/robustness.png, .pdf, .md")
    return 0
