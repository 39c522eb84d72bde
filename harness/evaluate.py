"""Evaluation on test missions: policies x cases x trials -> tidy tables (no plotting here).

All trials of one case fly together in one :class:`GoalCore` (batched on the point-mass
backend; JSBSim distributes them over worker processes). Trial ``t`` uses seed
``seed + t`` for two things only: the policy's action sampling and a small perturbation
of the initial state (uniform within +-``PERTURBATION``: 500 m north/east, 100 m
altitude, 2 deg heading, 5 m/s airspeed), so one trial gives the same result alone or in
a batch. A trial succeeds when every subgoal and then the final goal were reached within
2 km, in order (paper 6.2). Output columns are specified in ``docs/data-contracts.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from harness.atomic import atomic_path
from harness.config import REPO_ROOT, ConfigError
from harness.envs.config import EnvConfig
from harness.envs.core import REASONS, GoalCore
from harness.envs.goal_env import make_env_config
from harness.envs.missions import Mission, StartState
from harness.envs.observation import observation_bounds
from harness.stats import wilson_interval

#: Half-widths of the uniform initial-state perturbation of a trial.
PERTURBATION = {"north_m": 500.0, "east_m": 500.0, "altitude_m": 100.0, "heading_deg": 2.0, "airspeed_mps": 5.0}

TRAJ_COLUMNS = ("north_m", "east_m", "altitude_m", "airspeed_mps", "heading_rad", "flight_path_rad", "bank_rad")


def perturbed_start(base: StartState, rng: np.random.Generator) -> StartState:
    """``base`` moved by a uniform draw within :data:`PERTURBATION`."""
    d = {k: getattr(base, k) + rng.uniform(-w, w) for k, w in PERTURBATION.items()}
    return dataclasses.replace(base, **d)


def success_from_mask(reached: np.ndarray) -> bool:
    """The paper's success rule on one trial's per-goal reached flags (subgoals..., final).

    Goals can only be reached in order (the env activates them one at a time), so the
    mission succeeded iff every flag is set: a skipped subgoal, or a final goal reached
    after skipping, is a failure.
    """
    reached = np.asarray(reached, dtype=bool)
    return bool(reached.size > 0 and reached.all())


def run_case(policy, mission: Mission, seeds: Sequence[int], env_config: EnvConfig, *, scenario: str, case: str,
             policy_stage: str = "final", record_trajectories: bool = True, backend=None,
             on_step: Callable[[GoalCore, np.ndarray], None] | None = None) -> tuple[list[dict], pd.DataFrame | None]:
    """Fly ``len(seeds)`` trials of one mission together; return trial rows and trajectories.

    ``on_step(core, done)``, when given, is called after the reset and after every step with
    the core and the mask of trials whose episode has ended (this step's included); it may
    read the flight or change the goals of running trials (``uav-harness fly``'s timed events
    and live progress).
    """
    n = len(seeds)
    core = GoalCore(env_config, n=n, backend=backend)
    low, high = observation_bounds(env_config.obs_mode)
    if hasattr(policy, "check_spaces"):
        import gymnasium as gym

        policy.check_spaces(gym.spaces.Box(low, high, dtype=np.float32), gym.spaces.Discrete(27))
    rngs = [np.random.default_rng(s) for s in seeds]
    base = mission.start or env_config.start
    missions = [dataclasses.replace(mission, start=perturbed_start(base, r)) for r in rngs]
    core.reset_indices(np.arange(n), missions)
    done = np.zeros(n, bool)
    rows: list[dict | None] = [None] * n
    traj: list[np.ndarray] = []
    b = core.backend
    act3 = np.zeros((n, 3), np.int64)

    def snapshot(mask: np.ndarray) -> None:
        idx = np.flatnonzero(mask)
        cols = [idx.astype(np.float64), core.steps[idx] * env_config.agent_dt_s]
        cols += [b.get(k)[idx] for k in TRAJ_COLUMNS]
        cols.append(np.minimum(core.active[idx], core.n_goals[idx] - 1).astype(np.float64))
        traj.append(np.column_stack(cols))

    if record_trajectories:
        snapshot(~done)
    if on_step is not None:
        on_step(core, done)
    fuel0 = core.fuel0.copy()
    for _ in range(env_config.max_episode_steps):
        actions = np.asarray(policy.act(core.obs, core, rngs)).reshape(n)
        act3[:, 0], act3[:, 1], act3[:, 2] = actions // 9, (actions // 3) % 3, actions % 3
        core.step(act3)
        ended = (core.terminated | core.truncated) & ~done
        if record_trajectories:
            snapshot(~done)
        for i in np.flatnonzero(ended):
            ng = int(core.n_goals[i])
            reached = core.reached[i, :ng]
            rows[i] = {
                "scenario": scenario, "case": case, "backend": env_config.dynamics, "aircraft": env_config.aircraft,
                "policy": policy.name, "policy_stage": policy_stage, "seed": int(seeds[i]), "trial": int(i),
                "success": success_from_mask(reached), "n_subgoals": ng - 1,
                "subgoals_reached": int(reached[:-1].sum()), "reached_mask": "".join("1" if r else "0" for r in reached),
                "final_reached": bool(reached[-1]), "time_s": float(core.steps[i] * env_config.agent_dt_s),
                "path_length_m": float(core.path_m[i]), "fuel_used_kg": float(fuel0[i] - b.get("fuel_kg")[i]),
                "return": float(core.ep_return[i]), "termination_reason": REASONS[int(core.reason[i])],
            }
        done |= ended
        if on_step is not None:
            on_step(core, done)
        if done.all():
            break
    b.close()
    tdf = None
    if record_trajectories:
        arr = np.concatenate(traj)
        tdf = pd.DataFrame(arr, columns=["trial", "t_s", *TRAJ_COLUMNS, "active_goal"])
        tdf["trial"] = tdf["trial"].astype(int)
        tdf["active_goal"] = tdf["active_goal"].astype(int)
        tdf.insert(0, "seed", np.asarray(seeds)[tdf["trial"].to_numpy()])
        for k, v in (("policy_stage", policy_stage), ("policy", policy.name), ("backend", env_config.dynamics),
                     ("case", case), ("scenario", scenario)):
            tdf.insert(0, k, v)
        tdf = tdf.sort_values(["trial", "t_s"], kind="stable").reset_index(drop=True)
    return [r for r in rows if r is not None], tdf


def missions_table(cases: Sequence[tuple[str, str, Mission]], env_config: EnvConfig) -> pd.DataFrame:
    """The goals flown, plus each case's nominal start point (``goal_index`` -1)."""
    rows = []
    for scen, case, m in cases:
        s = m.start or env_config.start
        rows.append(dict(scenario=scen, case=case, goal_index=-1, kind="start", north_m=s.north_m, east_m=s.east_m,
                         altitude_m=s.altitude_m, radius_m=0.0))
        for k, g in enumerate(m.goals_m):
            rows.append(dict(scenario=scen, case=case, goal_index=k, kind="final" if k == m.n_goals - 1 else "subgoal",
                             north_m=g[0], east_m=g[1], altitude_m=g[2], radius_m=env_config.goal_radius_m))
    return pd.DataFrame(rows)


def summarize(trials: pd.DataFrame) -> pd.DataFrame:
    """Success counts, rates and Wilson 95% intervals per scenario/case/backend/policy/stage."""
    keys = ["scenario", "case", "backend", "policy", "policy_stage"]
    g = trials.groupby(keys, sort=True)["success"].agg(trials="size", successes="sum").reset_index()
    g["success_rate"] = g["successes"] / g["trials"]
    lo, hi = wilson_interval(g["successes"].to_numpy(), g["trials"].to_numpy())
    g["ci_low"], g["ci_high"] = lo, hi
    return g


def evaluate(policy, cases: Sequence[tuple[str, str, Mission]], trials: int, env_config: EnvConfig, seed: int = 0,
             policy_stage: str = "final", record_trajectories: bool = True, progress: bool = False):
    """Evaluate ``policy`` on every case; returns (trials_df, trajectories_df, missions_df)."""
    if not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials={trials!r} must be an integer >= 1 (the paper used 30)")
    rows, trajs = [], []
    seeds = [seed + t for t in range(trials)]
    for scen, case, mission in cases:
        t0 = time.perf_counter()
        r, tdf = run_case(policy, mission, seeds, env_config, scenario=scen, case=case, policy_stage=policy_stage,
                          record_trajectories=record_trajectories)
        rows += r
        if tdf is not None:
            trajs.append(tdf)
        if progress:
            ok = sum(x["success"] for x in r)
            print(f"  {scen}/{case} [{env_config.dynamics}, {policy.name}]: {ok}/{len(r)} succeeded "
                  f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    trials_df = pd.DataFrame(rows)
    traj_df = pd.concat(trajs, ignore_index=True) if trajs else None
    return trials_df, traj_df, missions_table(cases, env_config)


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True,
                             timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO_ROOT,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return (out.stdout.strip() or "unknown") + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _atomic_write(path: Path, writer) -> None:
    with atomic_path(path) as tmp:
        writer(tmp)


def write_results(out_dir: str | Path, trials_df: pd.DataFrame, traj_df: pd.DataFrame | None,
                  missions_df: pd.DataFrame, meta: dict) -> Path:
    """Write the evaluation folder of ``docs/data-contracts.md`` (each file atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "trials.parquet", lambda p: trials_df.to_parquet(p, index=False))
    _atomic_write(out / "trials.csv", lambda p: trials_df.to_csv(p, index=False))
    if traj_df is not None:
        _atomic_write(out / "trajectories.parquet", lambda p: traj_df.to_parquet(p, index=False))
    _atomic_write(out / "missions.csv", lambda p: missions_df.to_csv(p, index=False))
    _atomic_write(out / "summary.csv", lambda p: summarize(trials_df).to_csv(p, index=False))
    _atomic_write(out / "meta.json", lambda p: p.write_text(json.dumps(meta, indent=2, sort_keys=True, default=str)))
    return out


def make_meta(policy, env_config: EnvConfig, trials: int, seed: int, scenarios_file: str, extra: dict | None = None) -> dict:
    meta = {
        "policy_card": getattr(policy, "card", None), "policy": policy.name, "backend": env_config.dynamics,
        "aircraft": env_config.aircraft, "trials": trials, "seeds": [seed, seed + trials - 1], "commit": git_commit(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "scenarios_file": scenarios_file,
        "command": " ".join(sys.argv), "obs_mode": env_config.obs_mode,
    }
    meta.update(extra or {})
    return meta


# -- CLI -------------------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", required=True, help="'scripted', 'shipped', or a policy file (.zip)")
    p.add_argument("--label", default=None, help="policy label in the tables (default: from the policy)")
    p.add_argument("--policy-stage", default="final", help="curriculum step the policy comes from (Figure 14)")
    p.add_argument("--scenarios", nargs="*", default=None,
                   help="scenario or scenario/case names (default: all), or 'random' for random missions")
    p.add_argument("--scenarios-file", default=None, help="scenarios TOML (default curriculum/scenarios.toml)")
    p.add_argument("--random-subgoals", type=int, nargs="*", default=[1, 2, 3],
                   help="subgoal counts of the random missions (with --scenarios random)")
    p.add_argument("--trials", type=int, default=30, help="trials per case (paper: 30)")
    p.add_argument("--seed", type=int, default=0, help="seed of trial 0; trial t uses seed + t")
    p.add_argument("--dynamics", default="pointmass", help="backend: pointmass or jsbsim")
    p.add_argument("--aircraft", default="f16")
    p.add_argument("--workers", type=int, default=2, help="JSBSim worker processes for a batch of trials")
    p.add_argument("--obs-mode", default=None, help="observation mode (default: the policy card's, else full)")
    p.add_argument("--deterministic", action="store_true", help="greedy actions instead of sampling")
    p.add_argument("--max-episode-steps", type=int, default=2000)
    p.add_argument("--no-trajectories", action="store_true", help="skip trajectories.parquet")
    p.add_argument("--out", required=True, help="results folder")


def cases_from_args(names: list[str] | None, scenarios_file: str | None, random_subgoals: Sequence[int], seed: int):
    from harness.scenarios import RandomMissionGenerator, load_scenarios, select_cases

    names = list(names or [])
    cases = []
    if "random" in names:
        names.remove("random")
        for k in random_subgoals:
            gen = RandomMissionGenerator(n_subgoals=k)
            rng = np.random.default_rng(10_000 + seed + k)
            for j in range(5):
                cases.append(("random", f"n{k}_{j}", gen.sample(rng)))
        if not names:
            return cases
    return select_cases(load_scenarios(scenarios_file), names or None) + cases


def run(args: argparse.Namespace) -> int:
    from harness.policies import make_policy

    if args.trials < 1:
        raise ConfigError(f"--trials {args.trials} must be >= 1 (the paper used 30)")
    policy = make_policy(args.policy, deterministic=args.deterministic)
    if args.label:
        policy.name = args.label
    obs_mode = args.obs_mode or ((getattr(policy, "card", None) or {}).get("obs_mode")) or "full"
    options = {"n_workers": max(1, min(args.workers, args.trials))} if args.dynamics == "jsbsim" else {}
    cfg = make_env_config(dynamics=args.dynamics, aircraft=args.aircraft, obs_mode=obs_mode,
                          max_episode_steps=args.max_episode_steps, backend_options=options)
    cases = cases_from_args(args.scenarios, args.scenarios_file, args.random_subgoals, args.seed)
    t0 = time.perf_counter()
    trials_df, traj_df, missions_df = evaluate(policy, cases, args.trials, cfg, seed=args.seed,
                                               policy_stage=args.policy_stage,
                                               record_trajectories=not args.no_trajectories, progress=True)
    meta = make_meta(policy, cfg, args.trials, args.seed, args.scenarios_file or "curriculum/scenarios.toml",
                     {"wall_s": time.perf_counter() - t0})
    out = write_results(args.out, trials_df, traj_df, missions_df, meta)
    print(summarize(trials_df).to_string(index=False))
    print(f"wrote {out}/ (trials.parquet, trials.csv, trajectories.parquet, missions.csv, summary.csv, meta.json)")
    return 0
