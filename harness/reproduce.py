"""``uav-harness reproduce``: the paper's experiments end to end, printed beside its numbers.

For each training seed: train the goal-conditioned-only baseline (``curriculum/baseline.toml``,
stage 1 only) and the curriculum agent (``curriculum/paper.toml``); evaluate both on the
test missions; evaluate the curriculum agent's policy after every curriculum step on
scenario 2 (paper Figure 14) and on random missions with 1-3 subgoals (section 6.2);
evaluate the scripted pilot as a non-learning row. Then print Table 1, Figure 14 and
Figure 15 numbers beside the paper's, and write the report.

Runs resume: an interrupted ``reproduce`` picks up each training run from its last
checkpoint, and finished runs are not retrained.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd

from harness.argtypes import out_dir, positive_int
from harness.config import REPO_ROOT, ConfigError


def _train(config: Path, run_dir: Path, seed: int, budget: str) -> Path:
    from harness.train import Trainer, load_train_config

    final = run_dir / "final_policy.zip"
    if final.is_file():
        print(f"[reproduce] {run_dir}: already trained", file=sys.stderr)
        return final
    if (run_dir / "checkpoints" / "latest.json").is_file():
        print(f"[reproduce] {run_dir}: resuming", file=sys.stderr)
        trainer = Trainer.resume(run_dir)
    else:
        trainer = Trainer.create(load_train_config(config, seed=seed, budget=budget), run_dir)
    return trainer.run()


def _eval(out: Path, policy_path: Path, label: str, stage: str, scenarios, trials: int, seed: int,
          train_seed: int, random_subgoals=(1, 2, 3)) -> Path:
    from harness.envs.goal_env import make_env_config
    from harness.evaluate import cases_from_args, evaluate, make_meta, write_results
    from harness.policies import make_policy

    policy = make_policy(str(policy_path))
    policy.name = label
    cfg = make_env_config(obs_mode=(policy.card or {}).get("obs_mode", "full"), max_episode_steps=2000)
    cases = cases_from_args(scenarios, None, random_subgoals, seed)
    t, tr, m = evaluate(policy, cases, trials, cfg, seed=seed, policy_stage=stage, progress=True)
    meta = make_meta(policy, cfg, trials, seed, "curriculum/scenarios.toml", {"train_seed": train_seed})
    return write_results(out, t, tr, m, meta)


def _pct(x: float) -> str:
    return "  n/a" if pd.isna(x) else f"{100 * x:5.1f}"


def print_tables(folders: list[Path]) -> str:
    """Table 1, Figure 14 and Figure 15 numbers beside the paper's (text)."""
    from harness.reporting import load_results
    from harness.reporting import tables as T

    trials = pd.concat([load_results(f).trials for f in folders], ignore_index=True)
    paper = T.load_paper_results()
    lines = []
    trials = trials[trials["backend"] == "pointmass"]
    final = trials[(trials["policy_stage"] == "final") & trials["scenario"].isin(["scenario1", "scenario2"])]
    t1 = T.table1(final, paper)
    cols = paper["table1"]["columns"]
    lines.append("Table 1: success rate (%) [Wilson 95% CI], point-mass backend")
    lines.append(f"{'method':<38}" + "".join(f"{c:>30}" for c in cols))
    for (src, method, policy), g in t1.groupby(["source", "method", "policy"], sort=False):
        label = f"paper: {method}" if src == "paper" else f"this project: {policy}"
        cells = []
        for c in cols:
            r = g[g["column"] == c].iloc[0]
            if src == "paper":
                cells.append(f"{_pct(r.success_rate):>30}")
            else:
                cells.append(f"{_pct(r.success_rate)} [{_pct(r.ci_low)},{_pct(r.ci_high)}] n={int(r.trials):<4}".rjust(30))
        lines.append(f"{label:<38}" + "".join(cells))
    per_seed = []
    for f in folders:
        res = load_results(f)
        seed = (res.meta or {}).get("train_seed")
        fin = res.trials[(res.trials["policy_stage"] == "final") & res.trials["scenario"].isin(["scenario1", "scenario2"])]
        if seed is None or fin.empty:
            continue
        t = T.table1(fin, paper)
        for _, r in t[t["source"] == "project"].iterrows():
            per_seed.append(dict(policy=r.policy, seed=seed, column=r.column, rate=r.success_rate))
    if per_seed and len({r["seed"] for r in per_seed}) > 1:
        ps = pd.DataFrame(per_seed)
        lines.append("\nSpread over training seeds: mean (min-max) success %")
        for policy, g in ps.groupby("policy", sort=False):
            cells = [f"{100 * x.rate.mean():5.1f} ({100 * x.rate.min():.1f}-{100 * x.rate.max():.1f})".rjust(30)
                     for c in cols for x in [g[g["column"] == c]]]
            lines.append(f"{policy + f' ({g.seed.nunique()} seeds)':<38}" + "".join(cells))
    steps = T.curriculum_steps(trials[trials["policy"] == "curriculum"])
    if len(steps):
        lines.append("\nFigure 14: scenario-2 success (%) after each curriculum step (paper: 0 % for stage 1, >70 % final)")
        piv = steps.pivot_table(index="policy_stage", columns="case", values="success_rate")
        piv = piv.loc[sorted(piv.index, key=T.stage_key)]
        lines.append((100 * piv).round(1).to_string())
    reach = T.subgoal_reach(final[final["policy"] == "curriculum"])
    if len(reach):
        lines.append("\nFigure 15: curriculum agent, scenario 2, reach rate (%) per goal (paper case a: 93.3 % all subgoals)")
        reach = reach.assign(rate=(100 * reach["success_rate"]).round(1))
        piv = reach.pivot_table(index="case", columns="goal", values="rate", sort=False)
        order = sorted(piv.columns, key=lambda g: (g == "final goal", g))
        lines.append(piv[order].to_string())
    rnd = trials[(trials["scenario"] == "random") & (trials["policy_stage"] == "final")]
    if len(rnd):
        sc = T.subgoal_count(rnd, paper)
        lines.append("\nRandom missions: success (%) by number of subgoals (paper: >=95 / >=90 / >=75)")
        lines.append(sc.assign(rate=(100 * sc["success_rate"]).round(1),
                               paper_min=(100 * sc["paper_min_success_rate"]).round(0))
                     [["policy", "n_subgoals", "rate", "paper_min", "trials"]].to_string(index=False))
    return "\n".join(lines)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--budget", default="quick", help="episode budget: paper (the paper's episode counts) or quick (x0.1)")
    p.add_argument("--seeds", type=positive_int("the number of training seeds"), default=1,
                   help="number of training seeds (0..N-1)")
    p.add_argument("--trials", type=int, default=100, help="evaluation trials per case")
    p.add_argument("--runs-dir", default="runs/reproduce", help="where training runs go")
    p.add_argument("--out", type=out_dir("report folder"), default="reports/reproduce",
                   help="report folder (results under OUT/results)")


def run(args: argparse.Namespace) -> int:
    from harness.reporting import build_report

    if args.seeds < 1 or args.trials < 1:
        raise ConfigError(f"--seeds {args.seeds} and --trials {args.trials} must be >= 1")
    t0 = time.perf_counter()
    runs, out = Path(args.runs_dir) / args.budget, Path(args.out)
    folders, run_dirs = [], []
    for s in range(args.seeds):
        base = _train(REPO_ROOT / "curriculum" / "baseline.toml", runs / f"baseline_s{s}", s, args.budget)
        cur = _train(REPO_ROOT / "curriculum" / "paper.toml", runs / f"curriculum_s{s}", s, args.budget)
        run_dirs += [runs / f"baseline_s{s}", runs / f"curriculum_s{s}"]
        res = out / "results"
        folders.append(_eval(res / f"baseline_s{s}", base, "baseline", "final", ["scenario1", "scenario2"],
                             args.trials, 1000 * s, s))
        folders.append(_eval(res / f"curriculum_s{s}", cur, "curriculum", "final",
                             ["scenario1", "scenario2", "random"], args.trials, 1000 * s, s))
        for stage in ("stage1", "stage2_step1", "stage2_step2"):
            folders.append(_eval(res / f"curriculum_s{s}_{stage}", cur.parent / "policies" / f"{stage}.zip",
                                 "curriculum", stage, ["scenario2"], args.trials, 1000 * s, s))
    from harness.compare import evaluate_to

    folders.append(evaluate_to(out / "results" / "scripted", "scripted", "pointmass", args.trials, 0,
                               ["scenario1", "scenario2"]))
    text = print_tables(folders)
    print(text)
    (out).mkdir(parents=True, exist_ok=True)
    (out / "tables.txt").write_text(text + "\n")
    summary = build_report(folders, out, runs=run_dirs, title=f"uav-harness reproduce ({args.budget} budget, "
                           f"{args.seeds} seed(s), {args.trials} trials per case)")
    print(summary.describe())
    print(f"[reproduce] done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0
