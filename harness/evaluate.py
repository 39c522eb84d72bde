"""Evaluation on test missions: policies x cases x trials -> tidy tables (no plotting here).

Trials fly in batches: many trials, of one case or of many different missions (random
missions fly one trial each), share one :class:`GoalCore` (up to :data:`BATCH_SIZE` aircraft
on the point-mass backend; JSBSim distributes a batch over worker processes). Trial ``t``
of a case uses seed ``seed + t`` for two things only: the policy's action sampling and a
small perturbation of the initial state (uniform within +-``PERTURBATION``: 500 m
north/east, 100 m altitude, 2 deg heading, 5 m/s airspeed), so one trial gives the same
result alone or in any batch. A trial succeeds when every subgoal and then the final goal
were reached within 2 km, in order (paper 6.2). Output columns are specified in
``docs/data-contracts.md``.

:func:`evaluate_policy_to` is the one evaluation entry point of the commands (``evaluate``,
``compare``, ``demo``, ``reproduce``): policy spec + backend + cases/presets -> results folder.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import pandas as pd

from harness.atomic import atomic_path
from harness.config import ConfigError
from harness.disturbance import Disturbance
from harness.envs.actions import HOLD_ALL, N_ACTIONS, decode_actions
from harness.envs.config import EnvConfig
from harness.envs.core import DETAILS, REASONS, GoalCore
from harness.envs.goal_env import make_env_config
from harness.envs.missions import Mission, StartState
from harness.envs.observation import observation_bounds
from harness.missiongeom import max_turn_deg, point_rows, polyline_length_m
from harness.provenance import command_line, file_sha256, git_commit, package_versions
from harness.reasons import mission_success
from harness.results import is_random_scenario, success_rates
from harness.runfolder import is_evaluation

#: Half-widths of the uniform initial-state perturbation of a trial.
PERTURBATION = {"north_m": 500.0, "east_m": 500.0, "altitude_m": 100.0, "heading_deg": 2.0, "airspeed_mps": 5.0}

TRAJ_COLUMNS = ("north_m", "east_m", "altitude_m", "airspeed_mps", "heading_rad", "flight_path_rad", "bank_rad")

#: Most aircraft flown together in one GoalCore, per backend (others: :data:`DEFAULT_BATCH_SIZE`).
BATCH_SIZE = {"pointmass": 2048}
DEFAULT_BATCH_SIZE = 64


def perturbed_start(base: StartState, rng: np.random.Generator) -> StartState:
    """``base`` moved by a uniform draw within :data:`PERTURBATION`."""
    d = {k: getattr(base, k) + rng.uniform(-w, w) for k, w in PERTURBATION.items()}
    return dataclasses.replace(base, **d)


@dataclass(frozen=True)
class TrialSpec:
    """One trial to fly: a mission, the seed of its perturbation and action sampling, and its labels."""

    scenario: str
    case: str
    mission: Mission
    seed: int
    trial: int  #: index of the trial within its case (0 .. trials-1)
    record: bool = True  #: record its trajectory


def run_trials(
    policy,
    specs: Sequence[TrialSpec],
    env_config: EnvConfig,
    *,
    policy_stage: str = "final",
    backend=None,
    on_step: Callable[[GoalCore, np.ndarray], None] | None = None,
) -> tuple[list[dict], pd.DataFrame | None]:
    """Fly every trial of ``specs`` together in one :class:`GoalCore`; return trial rows and trajectories.

    Aircraft i flies ``specs[i].mission`` from its perturbed start. Rows follow
    ``docs/data-contracts.md`` (trials table) in the order of ``specs``; trajectories cover the
    specs with ``record`` set (None when there are none). ``on_step(core, done)``, when
    given, is called after the reset and after every step with the core and the mask of
    trials whose episode has ended (this step's included); it may read the flight or change
    the goals of running trials (``uav-harness fly``'s timed events and live progress).
    """
    n = len(specs)
    if n == 0:
        return [], None
    core = GoalCore(env_config, n=n, backend=backend)
    seed_disturbance = getattr(core.backend, "seed_disturbance", None)
    if seed_disturbance is not None:  # turbulence: trial t's stream comes from its own seed (alone = in a batch)
        seed_disturbance(np.arange(n), [sp.seed for sp in specs])
    low, high = observation_bounds(env_config.obs_mode)
    if hasattr(policy, "check_spaces"):
        import gymnasium as gym

        policy.check_spaces(gym.spaces.Box(low, high, dtype=np.float32), gym.spaces.Discrete(N_ACTIONS))
    rngs = [np.random.default_rng(sp.seed) for sp in specs]
    missions = [
        dataclasses.replace(sp.mission, start=perturbed_start(sp.mission.start or env_config.start, r))
        for sp, r in zip(specs, rngs)
    ]
    core.reset_indices(range(n), missions)
    done = np.zeros(n, bool)
    record = np.array([sp.record for sp in specs], bool)
    rows: list[dict | None] = [None] * n
    traj: list[np.ndarray] = []
    b = core.backend
    act3 = np.zeros((n, 3), np.int64)
    # Policies with ``probabilities(obs)`` (learned ones) act from observations alone, so aircraft whose
    # episode ended are left out: a trial's draws from its own generator are those it makes alone.
    obs_only = hasattr(policy, "probabilities")

    def snapshot(mask: np.ndarray) -> None:
        idx = np.flatnonzero(mask)
        cols = [idx.astype(np.float64), core.steps[idx] * env_config.agent_dt_s]
        cols += [b.get(k)[idx] for k in TRAJ_COLUMNS]
        cols.append(np.minimum(core.active[idx], core.n_goals[idx] - 1).astype(np.float64))
        traj.append(np.column_stack(cols))

    if record.any():
        snapshot(~done & record)
    if on_step is not None:
        on_step(core, done)
    fuel0 = core.fuel_start.copy()
    for _ in range(env_config.max_episode_steps):
        if obs_only:  # a learned policy: only the running aircraft need an action (and a random draw)
            alive = np.flatnonzero(~done)
            actions = np.full(n, HOLD_ALL, np.int64)
            actions[alive] = np.asarray(policy.act(core.obs[alive], core, [rngs[i] for i in alive])).reshape(-1)
        else:
            actions = np.asarray(policy.act(core.obs, core, rngs)).reshape(n)
        decode_actions(actions, out=act3)
        core.step(act3)
        ended = (core.terminated | core.truncated) & ~done
        if record.any():
            snapshot(~done & record)
        for i in np.flatnonzero(ended).tolist():
            rows[i] = _trial_row(core, i, specs[i], missions[i], policy.name, policy_stage, env_config, fuel0)
        done |= ended
        if on_step is not None:
            on_step(core, done)
        if done.all():
            break
    b.close()
    tdf = None
    if traj:
        arr = np.concatenate(traj)
        tdf = pd.DataFrame(arr, columns=["trial", "t_s", *TRAJ_COLUMNS, "active_goal"])
        k = tdf["trial"].to_numpy().astype(int)  # batch index -> the spec's labels
        tdf["trial"] = np.array([sp.trial for sp in specs])[k]
        tdf["active_goal"] = tdf["active_goal"].astype(int)
        tdf.insert(0, "seed", np.array([sp.seed for sp in specs])[k])
        for col, v in (("policy_stage", policy_stage), ("policy", policy.name), ("backend", env_config.dynamics)):
            tdf.insert(0, col, v)
        tdf.insert(0, "case", np.array([sp.case for sp in specs], dtype=object)[k])
        tdf.insert(0, "scenario", np.array([sp.scenario for sp in specs], dtype=object)[k])
        tdf["_batch"] = k
        tdf = tdf.sort_values(["_batch", "t_s"], kind="stable").drop(columns="_batch").reset_index(drop=True)
    return [r for r in rows if r is not None], tdf


def _trial_row(
    core: GoalCore,
    i: int,
    spec: TrialSpec,
    flown: Mission,
    policy_name: str,
    policy_stage: str,
    env_config: EnvConfig,
    fuel0: np.ndarray,
) -> dict:
    """The trials-table row of aircraft ``i`` whose episode just ended (``flown``: its mission with its start)."""
    ng = int(core.n_goals[i])
    reached = core.reached[i, :ng]
    start = flown.start or env_config.start
    goals = core.goals[i, :ng]  # the goals at the end (an on_step hook may have changed them)
    poly = polyline_length_m(goals, start)
    path = float(core.path_m[i])
    return {
        "scenario": spec.scenario,
        "case": spec.case,
        "backend": env_config.dynamics,
        "aircraft": env_config.aircraft,
        "policy": policy_name,
        "policy_stage": policy_stage,
        "seed": int(spec.seed),
        "trial": int(spec.trial),
        "success": mission_success(reached),
        "n_subgoals": ng - 1,
        "subgoals_reached": int(reached[:-1].sum()),
        "reached_mask": "".join("1" if r else "0" for r in reached),
        "final_reached": bool(reached[-1]),
        "time_s": float(core.steps[i] * env_config.agent_dt_s),
        "path_length_m": path,
        "fuel_used_kg": float(fuel0[i] - core.backend.get("fuel_kg")[i]),
        "return": float(core.ep_return[i]),
        "termination_reason": REASONS[int(core.reason[i])],
        "termination_detail": DETAILS[int(core.detail[i])],
        "max_turn_deg": max_turn_deg(goals, start),
        "polyline_length_m": poly,
        "path_efficiency": path / poly if poly > 0 else float("nan"),
        **env_config.disturbance.columns(),
    }


def run_case(
    policy,
    mission: Mission,
    seeds: Sequence[int],
    env_config: EnvConfig,
    *,
    scenario: str,
    case: str,
    policy_stage: str = "final",
    record_trajectories: bool = True,
    backend=None,
    on_step: Callable[[GoalCore, np.ndarray], None] | None = None,
) -> tuple[list[dict], pd.DataFrame | None]:
    """Fly ``len(seeds)`` trials of one mission together (trial t: seed ``seeds[t]``); see :func:`run_trials`."""
    specs = [TrialSpec(scenario, case, mission, int(s), t, record_trajectories) for t, s in enumerate(seeds)]
    return run_trials(policy, specs, env_config, policy_stage=policy_stage, backend=backend, on_step=on_step)


def missions_table(cases: Sequence[tuple[str, str, Mission]], env_config: EnvConfig) -> pd.DataFrame:
    """The goals flown, plus each case's nominal start point (``goal_index`` -1)."""
    rows = []
    for scen, case, m in cases:
        for r in point_rows(m, m.start or env_config.start):
            radius_m = 0.0 if r["kind"] == "start" else env_config.goal_radius_m
            rows.append(dict(scenario=scen, case=case, **r, radius_m=radius_m))
    return pd.DataFrame(rows)


def summarize(trials: pd.DataFrame) -> pd.DataFrame:
    """Success counts, rates and Wilson 95% intervals per scenario/case/backend/policy/stage."""
    return success_rates(trials, ["scenario", "case", "backend", "policy", "policy_stage"])


def records_trajectory(scenario: str) -> bool:
    """Trajectories are recorded for every scenario but random-preset missions (``random_<preset>``).

    A preset evaluation flies hundreds of different missions once each; their trajectories
    would be ~100 MB and are never drawn (a trajectory page draws one goal set per case).
    """
    return not (is_random_scenario(scenario) and scenario != "random")


def evaluate(
    policy,
    cases: Sequence[tuple[str, str, Mission]],
    trials: int,
    env_config: EnvConfig,
    seed: int = 0,
    policy_stage: str = "final",
    record_trajectories: bool = True,
    progress: bool = False,
    *,
    random_cases: Sequence[tuple[str, str, Mission]] = (),
    random_trials: int | None = None,
    batch_size: int | None = None,
):
    """Evaluate ``policy`` on every case; returns (trials_df, trajectories_df, missions_df).

    ``cases`` fly ``trials`` trials each and ``random_cases`` (random-preset missions)
    ``random_trials`` each (default ``trials``); trial t of a case uses seed ``seed + t``.
    All trials fly in batches of up to ``batch_size`` aircraft (default :data:`BATCH_SIZE`
    of the backend), different missions side by side; results do not depend on the batching.
    """
    random_trials = trials if random_trials is None else random_trials
    for what, n in (("trials", trials), ("random_trials", random_trials)):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"{what}={n!r} must be an integer >= 1 (the paper used 30)")
    specs = [
        TrialSpec(scen, case, m, seed + t, t, record_trajectories and records_trajectory(scen))
        for group, n in ((cases, trials), (random_cases, random_trials))
        for scen, case, m in group
        for t in range(n)
    ]
    size = batch_size or BATCH_SIZE.get(env_config.dynamics, DEFAULT_BATCH_SIZE)
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise ConfigError(f"batch_size={size!r} must be an integer >= 1")
    rows: list[dict] = []
    trajs = []
    n_batches = -(-len(specs) // size)
    start = time.perf_counter()
    for b in range(n_batches):
        t0 = time.perf_counter()
        r, tdf = run_trials(policy, specs[b * size : (b + 1) * size], env_config, policy_stage=policy_stage)
        rows += r
        if tdf is not None:
            trajs.append(tdf)
        if progress:
            ok = sum(x["success"] for x in r)
            now = time.perf_counter()
            print(
                f"  batch {b + 1}/{n_batches} [{env_config.dynamics}, {policy.name}]: {ok}/{len(r)} trials "
                f"succeeded ({now - t0:.1f} s); {progress_eta(len(rows), len(specs), now - start)}",
                file=sys.stderr,
            )
    trials_df = pd.DataFrame(rows)
    traj_df = pd.concat(trajs, ignore_index=True) if trajs else None
    if progress and len(trials_df):
        print(progress_lines(trials_df), file=sys.stderr)
    return trials_df, traj_df, missions_table([*cases, *random_cases], env_config)


def progress_eta(done: int, total: int, elapsed_s: float) -> str:
    """``"128/320 missions done, 2.1 min elapsed, ETA 3.2 min"``: the rate so far applied to the rest."""
    eta_s = elapsed_s / done * (total - done) if done else float("nan")
    return f"{done}/{total} missions done, {elapsed_s / 60:.1f} min elapsed, ETA {eta_s / 60:.1f} min"


def progress_lines(trials_df: pd.DataFrame) -> str:
    """One line per fixed case and per random preset and subgoal count: successes / trials."""
    lines = []
    key = trials_df["scenario"].map(is_random_scenario)
    for (scen, case, policy, backend), g in trials_df[~key].groupby(
        ["scenario", "case", "policy", "backend"], sort=False
    ):
        lines.append(f"  {scen}/{case} [{backend}, {policy}]: {int(g['success'].sum())}/{len(g)} succeeded")
    for (scen, k, policy, backend), g in trials_df[key].groupby(
        ["scenario", "n_subgoals", "policy", "backend"], sort=False
    ):
        lines.append(
            f"  {scen} {k} subgoals [{backend}, {policy}]: {int(g['success'].sum())}/{len(g)} succeeded "
            f"({g['case'].nunique()} missions)"
        )
    return "\n".join(lines)


def write_results(
    out_dir: str | Path, trials_df: pd.DataFrame, traj_df: pd.DataFrame | None, missions_df: pd.DataFrame, meta: dict
) -> Path:
    """Write the evaluation folder of ``docs/data-contracts.md`` (each file atomically).

    Without trajectories, a ``trajectories.parquet`` left by an earlier evaluation into the
    same folder is removed, so the folder never mixes two evaluations.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is an existing file; give a folder for the results (created if needed)")
    out.mkdir(parents=True, exist_ok=True)
    writers: dict[str, Callable[[Path], object]] = {
        "trials.parquet": lambda p: trials_df.to_parquet(p, index=False),
        "trials.csv": lambda p: trials_df.to_csv(p, index=False),
        "missions.csv": lambda p: missions_df.to_csv(p, index=False),
        "summary.csv": lambda p: summarize(trials_df).to_csv(p, index=False),
        "meta.json": lambda p: p.write_text(json.dumps(meta, indent=2, sort_keys=True, default=str)),
    }
    if traj_df is not None:
        writers["trajectories.parquet"] = lambda p: traj_df.to_parquet(p, index=False)
    else:
        (out / "trajectories.parquet").unlink(missing_ok=True)
    for name, write in writers.items():
        with atomic_path(out / name) as tmp:
            write(tmp)
    return out


def make_meta(
    policy, env_config: EnvConfig, trials: int, seed: int, scenarios_file: str, extra: dict | None = None
) -> dict:
    meta = {
        "policy_card": getattr(policy, "card", None),
        "policy": policy.name,
        "backend": env_config.dynamics,
        "aircraft": env_config.aircraft,
        "trials": trials,
        "seeds": [seed, seed + trials - 1],
        "commit": git_commit(),
        "versions": package_versions(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "scenarios_file": scenarios_file,
        "command": command_line(),
        "obs_mode": env_config.obs_mode,
    }
    meta.update(extra or {})
    return meta


# -- the one evaluation entry point ------------------------------------------------------------


@dataclass
class EvaluationRun:
    """What :func:`evaluate_policy_to` produced: the results folder and its trials table."""

    out: Path
    trials: pd.DataFrame
    policy: str  #: the policy label in the tables
    dynamics: str
    reused: bool = False  #: True when an identical earlier evaluation in ``out`` was kept


def legacy_random_cases(random_subgoals: Sequence[int], seed: int) -> list[tuple[str, str, Mission]]:
    """``--scenarios random``: 5 missions per subgoal count of the ``paper`` preset, scenario ``random``.

    Kept exactly as before the presets (``RandomMissionGenerator`` defaults, seeds
    ``10_000 + seed + k``) so earlier results stay comparable.
    """
    from harness.scenarios import RandomMissionGenerator

    cases = []
    for k in random_subgoals:
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ConfigError(f"--random-subgoals {k!r}: subgoal counts must be integers >= 0, e.g. 1 2 3")
        gen = RandomMissionGenerator(n_subgoals=k)
        rng = np.random.default_rng(10_000 + seed + k)
        for j in range(5):
            cases.append(("random", f"n{k}_{j}", gen.sample(rng)))
    return cases


def cases_from_args(names: list[str] | None, scenarios_file: str | None, random_subgoals: Sequence[int], seed: int):
    """Scenario/case names (None or empty: every scenario of the file) plus ``random`` -> (scenario, case, mission)."""
    from harness.scenarios import load_scenarios, select_cases

    names = list(names or [])
    cases = []
    if "random" in names:
        names.remove("random")
        cases = legacy_random_cases(random_subgoals, seed)
        if not names:
            return cases
    return select_cases(load_scenarios(scenarios_file), names or None) + cases


def evaluate_policy_to(
    out: str | Path,
    policy_spec: str,
    backend: str = "pointmass",
    *,
    scenarios: Sequence[str] | None = None,
    scenarios_file: str | None = None,
    random_missions: Sequence[str] = (),
    random_subgoals: Sequence[int] | None = None,
    random_n: int = 100,
    random_trials: int | None = None,
    mission_seed: int | None = None,
    trials: int = 30,
    seed: int = 0,
    label: str | None = None,
    policy_stage: str = "final",
    obs_mode: str | None = None,
    aircraft: str | None = None,
    deterministic: bool = False,
    max_episode_steps: int = 2000,
    workers: int = 2,
    record_trajectories: bool = True,
    extra_meta: dict | None = None,
    progress: bool = True,
    reuse: bool = False,
    disturbance: Disturbance | None = None,
    twin: str = "paper",
) -> EvaluationRun:
    """Evaluate one policy on one backend into the results folder ``out`` (``docs/data-contracts.md``).

    * ``policy_spec``: ``scripted``, ``shipped`` or a policy file; ``label`` renames it in the tables;
    * ``scenarios``: scenario or ``scenario/case`` names, ``random`` for the legacy random missions;
      None means every scenario of ``scenarios_file`` unless ``random_missions`` are given, then none;
    * ``random_missions``: preset names of ``curriculum/random_missions.toml``; each draws
      ``random_n`` missions per subgoal count (``random_subgoals``, default the preset's) from
      ``mission_seed`` (default ``seed``), flown ``random_trials`` trials each (default ``trials``);
    * ``disturbance``: wind and turbulence (:class:`harness.disturbance.Disturbance`, default calm air);
      ``twin``: the point-mass twin (``paper`` or ``lagged``);
    * ``reuse``: when ``out`` already holds an evaluation of exactly this request (same
      arguments, same policy file and scenario-file contents), keep it instead of flying again.
    """
    from harness.policies import card_setting, make_policy, shipped_policy_path
    from harness.scenarios import default_scenarios_file, draw_random_cases, random_preset

    mission_seed = seed if mission_seed is None else mission_seed
    for what, v in (("seed", seed), ("mission seed", mission_seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ConfigError(f"{what} {v!r} must be an integer >= 0")
    names = list(scenarios) if scenarios is not None else ([] if random_missions else None)
    legacy_counts = list(random_subgoals) if random_subgoals is not None else [1, 2, 3]
    cases = cases_from_args(names, scenarios_file, legacy_counts, seed) if names is None or len(names) else []
    presets = [random_preset(name) for name in random_missions]
    rnd_cases: list[tuple[str, str, Mission]] = []
    env_cfg = make_env_config(dynamics=backend, max_episode_steps=max_episode_steps)
    for pr in presets:
        counts = list(random_subgoals) if random_subgoals is not None else list(pr.subgoal_counts)
        rnd_cases += draw_random_cases(pr, counts, random_n, mission_seed, env_cfg.start, env_cfg.world)
    if not cases and not rnd_cases:
        raise ConfigError("nothing to evaluate: give --scenarios NAMES and/or --random-missions PRESET")
    spec_path = shipped_policy_path() if policy_spec == "shipped" else Path(policy_spec)
    scen_file = Path(scenarios_file) if scenarios_file else default_scenarios_file()
    request: dict[str, Any] = {
        "policy": policy_spec,
        "policy_sha256": file_sha256(spec_path) if spec_path.is_file() else None,
        "backend": backend,
        "cases": [f"{s}/{c}" for s, c, _ in cases],
        "scenarios_sha256": file_sha256(scen_file),
        "random_missions": [dataclasses.asdict(p) for p in presets],
        "random_subgoals": random_subgoals,
        "random_n": random_n if presets else None,
        "random_trials": random_trials,
        "mission_seed": mission_seed,
        "trials": trials,
        "seed": seed,
        "label": label,
        "policy_stage": policy_stage,
        "obs_mode": obs_mode,
        "aircraft": aircraft,
        "deterministic": deterministic,
        "max_episode_steps": max_episode_steps,
        "record_trajectories": record_trajectories,
    }
    if disturbance is not None and disturbance.active:
        request["disturbance"] = dataclasses.asdict(disturbance)
    if twin != "paper":
        request["twin"] = twin
    out = Path(out)
    if reuse and is_evaluation(out):
        try:
            old = json.loads((out / "meta.json").read_text())
        except json.JSONDecodeError:
            old = {}
        if json.loads(json.dumps(old.get("request"), default=str)) == json.loads(json.dumps(request, default=str)):
            if progress:
                print(f"  {out}: already evaluated (same request), kept", file=sys.stderr)
            tdf = pd.read_parquet(out / "trials.parquet")
            return EvaluationRun(out, tdf, str(old.get("policy")), str(old.get("backend")), reused=True)
    policy = make_policy(policy_spec, deterministic=deterministic)
    if label:
        policy.name = label
    n_total = len(cases) * trials + len(rnd_cases) * (random_trials or trials)
    options = {"n_workers": max(1, min(workers, n_total))} if backend == "jsbsim" else {}
    cfg = make_env_config(
        dynamics=backend,
        aircraft=card_setting(policy, "aircraft", aircraft, "f16"),
        obs_mode=card_setting(policy, "obs_mode", obs_mode, "full"),
        max_episode_steps=max_episode_steps,
        backend_options=options,
        disturbance=disturbance,
        twin=twin,
    )
    # missions, start and world box are drawn for the f16; another airframe flies them scaled ([missions])
    from harness.missionscale import scale_cases, scale_env_config

    cfg = scale_env_config(cfg)
    cases, rnd_cases = scale_cases(cases, cfg.aircraft), scale_cases(rnd_cases, cfg.aircraft)
    t0 = time.perf_counter()
    trials_df, traj_df, missions_df = evaluate(
        policy,
        cases,
        trials,
        cfg,
        seed=seed,
        policy_stage=policy_stage,
        record_trajectories=record_trajectories,
        progress=progress,
        random_cases=rnd_cases,
        random_trials=random_trials,
    )
    extra = {
        "wall_s": time.perf_counter() - t0,
        "request": request,
        "disturbance": dataclasses.asdict(cfg.disturbance),
        "twin": cfg.twin,
        "random_missions": {
            p.name: {
                "subgoals": sorted({int(c.split("_")[0][1:]) for s, c, _ in rnd_cases if s == "random_" + p.name}),
                "missions_per_count": random_n,
                "mission_seed": mission_seed,
            }
            for p in presets
        },
    }
    meta = make_meta(
        policy, cfg, trials, seed, str(scenarios_file or "curriculum/scenarios.toml"), {**extra, **(extra_meta or {})}
    )
    write_results(out, trials_df, traj_df, missions_df, meta)
    return EvaluationRun(out, trials_df, policy.name, cfg.dynamics)
