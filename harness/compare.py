"""``uav-harness compare``: evaluate policies on both backends with the same seeds, then report.

Simulation happens here (through :mod:`harness.evaluate`); the report step only reads the
written tables (:mod:`harness.reporting`), keeping the one-way data flow.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

from harness.argtypes import SEED, nonneg_int, out_dir, positive_int
from harness.config import ConfigError


def evaluate_to(out: Path, policy_spec: str, backend: str, trials: int, seed: int, scenarios: Sequence[str] | None,
                label: str | None = None, max_episode_steps: int = 2000, backend_options: dict | None = None) -> Path:
    """Evaluate one policy on one backend into ``out`` (an evaluation results folder)."""
    from harness.evaluate import cases_from_args, evaluate, make_meta, write_results
    from harness.envs.goal_env import make_env_config
    from harness.policies import make_policy

    policy = make_policy(policy_spec)
    if label:
        policy.name = label
    obs_mode = (getattr(policy, "card", None) or {}).get("obs_mode") or "full"
    cfg = make_env_config(dynamics=backend, obs_mode=obs_mode, max_episode_steps=max_episode_steps,
                          backend_options=backend_options or {})
    cases = cases_from_args(list(scenarios) if scenarios else None, None, (), seed)
    t0 = time.perf_counter()
    trials_df, traj_df, missions_df = evaluate(policy, cases, trials, cfg, seed=seed, progress=True)
    meta = make_meta(policy, cfg, trials, seed, "curriculum/scenarios.toml", {"wall_s": time.perf_counter() - t0})
    return write_results(out, trials_df, traj_df, missions_df, meta)


def jsbsim_options(trials: int) -> dict:
    """Worker processes for a JSBSim batch: both cores when there are several trials."""
    return {"n_workers": 2} if trials > 1 else {}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default="shipped", help="'shipped', 'scripted' or a policy file")
    p.add_argument("--trials", type=positive_int("trials per case"), default=30,
                   help="trials per case on the point-mass backend")
    p.add_argument("--jsbsim-trials", type=nonneg_int("JSBSim trials per case"), default=None,
                   help="trials per case on JSBSim (default: --trials; 0 skips JSBSim)")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--scenarios", nargs="*", default=None, help="scenario or scenario/case names (default: all)")
    p.add_argument("--out", type=out_dir("report folder"), default="reports/compare",
                   help="report folder; results go to OUT/results/")


def run(args: argparse.Namespace) -> int:
    from harness.reporting import build_report

    if args.trials < 1:
        raise ConfigError(f"--trials {args.trials} must be >= 1")
    out = Path(args.out)
    folders = []
    for backend, n in (("pointmass", args.trials), ("jsbsim", args.jsbsim_trials or args.trials)):
        print(f"evaluating {args.policy} on {backend} ({n} trials per case)", file=sys.stderr)
        folders.append(evaluate_to(out / "results" / f"{backend}-{Path(args.policy).stem}", args.policy, backend, n,
                                   args.seed, args.scenarios,
                                   backend_options=jsbsim_options(n) if backend == "jsbsim" else None))
    summary = build_report(folders, out)
    print(summary.describe())
    return 0
