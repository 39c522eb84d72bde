"""``uav-harness evaluate``: fly a policy on test missions into a results folder, print the summary.

    uav-harness evaluate --policy shipped --out results/NAME [--dynamics jsbsim] [--trials N]
    uav-harness evaluate --policy runs/X/final_policy.zip --random-missions hard --out results/NAME --json

Command-line glue only: the flags become the arguments of
:func:`harness.evaluate.evaluate_policy_to` (the one evaluation entry point), whose tables are
then summarised on stdout (``--json``: one JSON object on stdout, the text on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys

from harness.commands.argtypes import SEED, name_text, nonneg_int, out_dir, positive_int
from harness.commands.wind import add_disturbance_arguments, disturbance_from_args
from harness.config import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", required=True, help="'scripted', 'shipped', or a policy file (.zip)")
    p.add_argument(
        "--label",
        type=name_text("the policy label"),
        default=None,
        help="policy label in the tables (default: from the policy)",
    )
    p.add_argument("--policy-stage", default="final", help="curriculum step the policy comes from (Figure 14)")
    p.add_argument(
        "--scenarios",
        nargs="*",
        default=None,
        help="scenario or scenario/case names (default: all, or none with --random-missions), "
        "or 'random' for the legacy random missions (5 per subgoal count of the paper preset)",
    )
    p.add_argument("--scenarios-file", default=None, help="scenarios TOML (default curriculum/scenarios.toml)")
    p.add_argument(
        "--random-missions",
        nargs="*",
        default=[],
        metavar="PRESET",
        help="random-mission presets of curriculum/random_missions.toml (e.g. hard, paper)",
    )
    p.add_argument(
        "--random-subgoals",
        type=nonneg_int("a subgoal count"),
        nargs="*",
        default=None,
        help="subgoal counts of the random missions (default: the preset's; 1 2 3 for --scenarios random)",
    )
    p.add_argument(
        "--random-n",
        type=positive_int("the number of random missions"),
        default=100,
        help="random missions drawn per subgoal count and preset",
    )
    p.add_argument(
        "--trials",
        type=positive_int("the number of trials"),
        default=30,
        help="trials per case and per random mission (paper: 30)",
    )
    p.add_argument(
        "--seed", type=SEED, default=0, help="seed of trial 0 (trial t uses seed + t) and of the random-mission draws"
    )
    p.add_argument("--dynamics", default="pointmass", help="backend: pointmass or jsbsim")
    p.add_argument("--aircraft", default=None, help="aircraft file (default: the policy card's, else f16)")
    p.add_argument(
        "--workers",
        type=positive_int("the number of JSBSim workers"),
        default=2,
        help="JSBSim worker processes for a batch of trials",
    )
    p.add_argument("--obs-mode", default=None, help="observation mode (default: the policy card's, else full)")
    p.add_argument("--deterministic", action="store_true", help="greedy actions instead of sampling")
    p.add_argument(
        "--max-episode-steps", type=positive_int("the episode's step limit"), default=2000, help="time limit in steps"
    )
    p.add_argument("--no-trajectories", action="store_true", help="skip trajectories.parquet")
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (rates as fractions) on stdout; the human text goes to stderr",
    )
    add_disturbance_arguments(p)
    p.add_argument("--out", required=True, type=out_dir("results folder"), help="results folder")


def run(args: argparse.Namespace) -> int:
    """Check the counts, evaluate into ``--out`` and print the per-case summary, random tables and reasons."""
    from harness.evaluate import evaluate_policy_to, summarize
    from harness.results import evaluation_json, format_random_tables, is_random_scenario, median_path_efficiency
    from harness.runfolder import describe_evaluation, is_evaluation, is_training_run, refuse_foreign_folder, warn

    # --trials, --random-n, --seed, --workers, --max-episode-steps, --random-subgoals: ranges checked by their types
    if args.random_subgoals is not None and not args.random_missions and "random" not in (args.scenarios or []):
        raise ConfigError(
            f"--random-subgoals {' '.join(map(str, args.random_subgoals))} sets the subgoal counts of random "
            f"missions, and none is asked for; add --random-missions PRESET (e.g. hard) or --scenarios random, "
            f"or drop --random-subgoals"
        )
    if is_training_run(args.out):  # its trials, tables and meta.json would mix into the run's files
        refuse_foreign_folder(args.out, "evaluate", "results/NAME")
    if is_evaluation(args.out):  # replacing it is fine, doing so silently is not
        warn(
            f"--out {str(args.out)!r} holds an earlier evaluation ({describe_evaluation(args.out)}); this evaluation "
            f"replaces its results (give another --out to keep them)",
            "evaluate",
        )
    text = sys.stderr if args.json else sys.stdout
    res = evaluate_policy_to(
        args.out,
        args.policy,
        args.dynamics,
        scenarios=args.scenarios or None,
        scenarios_file=args.scenarios_file,
        random_missions=args.random_missions,
        random_subgoals=args.random_subgoals,
        random_n=args.random_n,
        trials=args.trials,
        seed=args.seed,
        label=args.label,
        policy_stage=args.policy_stage,
        obs_mode=args.obs_mode,
        aircraft=args.aircraft,
        deterministic=args.deterministic,
        max_episode_steps=args.max_episode_steps,
        workers=args.workers,
        record_trajectories=not args.no_trajectories,
        disturbance=disturbance_from_args(args),
        twin=args.twin,
    )
    tdf = res.trials
    fixed = tdf[~tdf["scenario"].map(is_random_scenario)]
    if len(fixed):
        summary = summarize(fixed)
        summary = summary.join(median_path_efficiency(fixed, ["scenario", "case"]), on=["scenario", "case"])
        print(summary.to_string(index=False, float_format=lambda x: f"{x:.4f}"), file=text)
    tables = format_random_tables(tdf)
    if tables:
        print(tables, file=text)
    reasons = tdf["termination_reason"].value_counts()
    print("termination reasons: " + ", ".join(f"{k} {v}" for k, v in reasons.items()), file=text)
    written = ", ".join(f.name for f in sorted(res.out.iterdir()) if f.is_file())
    print(f"wrote {res.out}/ ({written})", file=text)
    if args.json:
        print(json.dumps(evaluation_json(tdf, res.policy, res.dynamics), indent=2, sort_keys=False))
    return 0
