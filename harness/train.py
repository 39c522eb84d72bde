"""Training runs: config -> batched envs -> PPO(+RND+SIL) -> curriculum -> run folder; resumable.

``uav-harness train --config curriculum/paper.toml --run-dir runs/NAME --seed S [--budget quick]``
``uav-harness train --resume runs/NAME``

Run folder (``docs/data-contracts.md``)::

    config.resolved.toml     complete, sorted config (seed and budget applied)
    episodes.csv             one row per finished episode
    tb/                      TensorBoard logs (SB3 losses + curriculum/*)
    checkpoints/latest.json  pointer to the newest complete checkpoint
    checkpoints/ckpt_<steps>/{model.zip, trainer_state.json, torch_rng.pt}
    policies/<stage>.zip     the policy at the end of each stage (Figure 14 evaluations)
    final_policy.zip         the final policy (+ final_policy.card.json)

Checkpoints are taken at the start of a rollout (after the previous PPO/SIL/RND update),
at every stage boundary and every ``checkpoint_interval_s`` of wall-clock. A checkpoint
is written into a temporary folder that is renamed into place, then ``latest.json`` is
replaced atomically, so a kill at any moment leaves the previous checkpoint intact.

What resume restores: networks, optimisers, RND normalisers and the SIL replay
(``PPORNDSIL.save``), curriculum position and recent outcomes, episode counters, the
per-env mission generators, numpy's and torch's global RNG states. What it rebuilds: the
episodes in flight at the checkpoint are discarded and the envs reset (their generators
continue), so a resumed run is deterministic but not bit-identical to an uninterrupted one.
Rows of ``episodes.csv`` written after the checkpoint are dropped on resume.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import os
import shutil
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from harness import __version__
from harness.algos.config import AlgoConfig
from harness.atomic import atomic_path, atomic_write_text
from harness.config import ConfigError, dump_toml, from_mapping, load_toml, require, to_dict
from harness.curriculum import CurriculumConfig, CurriculumState, StageSampler
from harness.envs.goal_env import make_env_config
from harness.provenance import provenance

#: Bump when the checkpoint layout changes; older run folders then fail to resume with a reason.
CHECKPOINT_FORMAT = 1

EPISODE_COLUMNS = ["episode", "timesteps", "wall_s", "stage", "stage_index", "success", "subgoals_reached",
                   "n_goals", "return", "length", "termination_reason"]


@dataclass(frozen=True)
class TrainConfig:
    """A training run: env overrides, algorithm, curriculum and run-time settings."""

    name: str
    curriculum: CurriculumConfig
    description: str = ""
    n_envs: int = 256  #: batched aircraft
    checkpoint_interval_s: float = 300.0  #: wall-clock checkpoint interval
    budgets: dict = field(default_factory=lambda: {"paper": 1.0})  #: name -> episode-budget factor
    only_stages: tuple[str, ...] = ()  #: train only these stages (empty: all); the baseline uses ["stage1"]
    env: dict = field(default_factory=dict)  #: harness.envs.EnvConfig overrides
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    seed: int = 0
    budget: str = "paper"  #: the budget applied (a key of ``budgets`` or a number)
    budget_scale: float = 1.0  #: the factor applied to the stage budgets of ``curriculum``
    extends: str = ""  #: the base config this one was derived from (informational once resolved)

    def validate(self) -> None:
        require(self.n_envs >= 1, f"n_envs={self.n_envs} must be >= 1")
        require(self.checkpoint_interval_s > 0, f"checkpoint_interval_s={self.checkpoint_interval_s} must be > 0")
        names = [s.name for s in self.curriculum.stages]
        for s in self.only_stages:
            require(s in names, f"only_stages entry {s!r} is not a stage of the curriculum; stages: {names}")
        make_env_config(self.env)  # validates the env overrides


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_train_config(path: str | Path, seed: int | None = None, budget: str | None = None) -> TrainConfig:
    """Load a training TOML (following ``extends``), apply seed and budget, validate."""
    p = Path(path)
    data = load_toml(p)
    if "extends" in data:
        base = load_toml(p.parent / data["extends"])
        data = _merge(base, {k: v for k, v in data.items() if k != "extends"}) | {"extends": data["extends"]}
    if seed is not None:
        data["seed"] = seed
    if budget is not None:
        budgets = data.get("budgets", {"paper": 1.0})
        if budget in budgets:
            scale = float(budgets[budget])
        else:
            try:
                scale = float(budget)
            except ValueError:
                raise ConfigError(f"--budget {budget!r} is not one of {sorted(budgets)} or a number") from None
        data["budget"], data["budget_scale"] = budget, scale
    try:
        cfg = from_mapping(TrainConfig, data)
    except ConfigError as e:
        raise ConfigError(f"config {str(p)!r}: {e}") from None
    cur = cfg.curriculum
    if cfg.only_stages:
        cur = replace(cur, stages=tuple(s for s in cur.stages if s.name in cfg.only_stages))
    if budget is not None:
        cur = cur.scaled(cfg.budget_scale)
    return replace(cfg, curriculum=cur, only_stages=())


class Trainer:
    """Owns one run folder; :meth:`run` trains until the curriculum is finished."""

    def __init__(self, config: TrainConfig, run_dir: str | Path, progress: bool = True) -> None:
        self.config = config
        self.run_dir = Path(run_dir)
        self.progress = progress
        self.state = CurriculumState(config.curriculum)
        self.timesteps = 0
        self.wall_s = 0.0
        self.episodes_logged = 0
        self.model = None
        self.venv = None

    # -- construction --------------------------------------------------------------------
    @classmethod
    def create(cls, config: TrainConfig, run_dir: str | Path, progress: bool = True) -> "Trainer":
        run = Path(run_dir)
        if (run / "checkpoints" / "latest.json").exists():
            raise ConfigError(f"run folder {str(run)!r} already holds a run; continue it with "
                              f"`uav-harness train --resume {run}` or choose a new --run-dir")
        run.mkdir(parents=True, exist_ok=True)
        atomic_write_text(run / "config.resolved.toml", dump_toml(to_dict(config)))
        with open(run / "episodes.csv", "w", newline="") as f:
            csv.writer(f).writerow(EPISODE_COLUMNS)
        return cls(config, run, progress)

    @classmethod
    def resume(cls, run_dir: str | Path, progress: bool = True) -> "Trainer":
        run = Path(run_dir)
        latest = run / "checkpoints" / "latest.json"
        if not latest.is_file():
            raise ConfigError(f"run folder {str(run)!r} has no checkpoint to resume from "
                              f"(no checkpoints/latest.json); start it with --config ... --run-dir {run}")
        config = load_train_config(run / "config.resolved.toml")
        pointer = json.loads(latest.read_text())
        ckpt = run / "checkpoints" / pointer["checkpoint"]
        tstate = json.loads((ckpt / "trainer_state.json").read_text())
        if tstate.get("format") != CHECKPOINT_FORMAT:
            raise ConfigError(
                f"checkpoint {str(ckpt)!r} has format {tstate.get('format')!r} (written by uav-harness "
                f"{tstate.get('harness_version')}); this uav-harness {__version__} reads format {CHECKPOINT_FORMAT}. "
                f"Resume it with that version, or start a new run")
        t = cls(config, run, progress)
        t._restore(ckpt, tstate)
        return t

    def _stage_env_config(self):
        return make_env_config(self.config.env, max_episode_steps=self.state.stage.max_episode_steps)

    def stage_sampler(self) -> StageSampler:
        """The mission sampler of the current stage."""
        env_cfg = make_env_config(self.config.env)
        return StageSampler(self.state.stage, self.config.curriculum.candidates, start=env_cfg.start,
                            world=env_cfg.world)

    def apply_stage(self, venv) -> None:
        """Push the current stage into ``venv``: its missions for future episodes and its time limit."""
        venv.set_sampler(self.stage_sampler())
        venv.set_max_episode_steps(self.state.stage.max_episode_steps)

    def _build_env(self, seed: int | None):
        from harness.envs.vec_env import UAVGoalVecEnv

        return UAVGoalVecEnv(self.config.n_envs, mission=self.stage_sampler(), config=self._stage_env_config(),
                             seed=seed)

    def _setup_new(self) -> None:
        from harness.algos import build_model

        self.venv = self._build_env(self.config.seed)
        self.model = build_model(self.venv, self.config.algo, seed=self.config.seed,
                                 tensorboard_log=str(self.run_dir / "tb"))

    def _restore(self, ckpt: Path, tstate: dict) -> None:
        import torch

        from harness.algos import PPORNDSIL

        self.state.load_state_dict(tstate["curriculum"])
        self.timesteps, self.wall_s = int(tstate["timesteps"]), float(tstate["wall_s"])
        self.episodes_logged = int(tstate["episodes_logged"])
        self._truncate_episodes(self.episodes_logged)
        self.venv = self._build_env(None)
        self.model = PPORNDSIL.load(ckpt / "model.zip", env=self.venv, device=self.config.algo.device)
        # after load: SB3's load re-seeds the env for its next reset; the checkpoint's streams win
        self.venv.set_rng_states(tstate["env_rng_states"])
        self.model.tensorboard_log = str(self.run_dir / "tb")
        np.random.set_state(_np_state_from_json(tstate["numpy_rng"]))
        torch.set_rng_state(torch.load(ckpt / "torch_rng.pt"))

    def _truncate_episodes(self, n_rows: int) -> None:
        path = self.run_dir / "episodes.csv"
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if len(rows) - 1 != n_rows:
            with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
                csv.writer(f).writerows(rows[: n_rows + 1])

    # -- checkpoints ---------------------------------------------------------------------
    def save_checkpoint(self, tag: str = "") -> Path:
        """Write a complete checkpoint atomically and point ``latest.json`` at it."""
        import torch

        ck_root = self.run_dir / "checkpoints"
        ck_root.mkdir(exist_ok=True)
        name = f"ckpt_{self.timesteps:012d}" + (f"_{tag}" if tag else "")
        final = ck_root / name
        tmp = ck_root / f".{name}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        self.model.save(tmp / "model.zip")
        torch.save(torch.get_rng_state(), tmp / "torch_rng.pt")
        tstate = {
            "format": CHECKPOINT_FORMAT, "harness_version": __version__, "timesteps": self.timesteps,
            "wall_s": self.wall_s, "episodes_logged": self.episodes_logged, "curriculum": self.state.state_dict(),
            "env_rng_states": self.venv.rng_states(), "numpy_rng": _np_state_to_json(np.random.get_state()),
        }
        (tmp / "trainer_state.json").write_text(json.dumps(tstate))
        if final.exists():
            shutil.rmtree(final)
        os.rename(tmp, final)
        atomic_write_text(ck_root / "latest.json", json.dumps({"checkpoint": name, "timesteps": self.timesteps}))
        self._prune(ck_root, keep=name)
        return final

    @staticmethod
    def _prune(ck_root: Path, keep: str, n_keep: int = 2) -> None:
        """Keep stage-boundary checkpoints, the newest ``n_keep`` periodic ones and ``keep``."""
        periodic = sorted(p for p in ck_root.glob("ckpt_*") if p.is_dir() and p.name.count("_") == 1)
        for p in periodic[:-n_keep]:
            if p.name != keep:
                shutil.rmtree(p, ignore_errors=True)

    def export_stage_policy(self, stage_name: str) -> Path:
        from harness.algos import export_policy

        (self.run_dir / "policies").mkdir(exist_ok=True)
        path = self.run_dir / "policies" / f"{stage_name}.zip"
        export_policy(self.model, path)
        self._write_card(path, stage_name)
        return path

    def _write_card(self, policy_path: Path, stage_name: str) -> None:
        env_cfg = make_env_config(self.config.env)
        card = {
            "policy": self.config.name, "stage": stage_name, "config": self.config.name, "seed": self.config.seed,
            "budget": self.config.budget, "budget_scale": self.config.budget_scale, **provenance(),
            "harness_version": __version__, "timesteps": self.timesteps, "episodes": self.state.total_episodes,
            "train_wall_s": round(self.wall_s, 1), "obs_mode": env_cfg.obs_mode, "aircraft": env_cfg.aircraft,
            "dynamics": env_cfg.dynamics,
            "algo": {"rnd": self.config.algo.rnd, "sil": self.config.algo.sil, "net_arch": list(self.config.algo.net_arch)},
        }
        atomic_write_text(policy_path.with_suffix(".card.json"), json.dumps(card, indent=2, sort_keys=True))

    # -- the loop ------------------------------------------------------------------------
    def run(self) -> Path:
        """Train until every stage's budget is spent; returns the final policy path."""
        if self.model is None:
            self._setup_new()
            self.save_checkpoint("start")
        from harness.train_callback import CurriculumCallback

        cb = CurriculumCallback(self)
        try:
            if not self.state.finished:
                self.model.learn(total_timesteps=10**12, callback=cb, reset_num_timesteps=False, tb_log_name="run",
                                 log_interval=10**9)
        except KeyboardInterrupt:
            cb.close()
            print(f"\ninterrupted: resume with `uav-harness train --resume {self.run_dir}`", file=sys.stderr)
            raise
        cb.close()
        self.save_checkpoint("final")
        from harness.algos import export_policy

        final = self.run_dir / "final_policy.zip"
        export_policy(self.model, final)
        self._write_card(final, "final")
        self.venv.close()
        return final


def _np_state_to_json(st) -> dict:
    name, keys, pos, has_gauss, cached = st
    return {"name": name, "keys": keys.tolist(), "pos": int(pos), "has_gauss": int(has_gauss), "cached": float(cached)}


def _np_state_from_json(d: dict):
    return (d["name"], np.array(d["keys"], dtype=np.uint32), d["pos"], d["has_gauss"], d["cached"])


# -- benchmark -----------------------------------------------------------------------------


def bench_train(seconds: float = 20.0, plain_envs: int = 16) -> dict:
    """Env-steps/s of plain SB3 PPO over DummyVecEnv vs this project's trainer (PPO+RND+SIL, batched).

    The baseline is what a user writes first: ``PPO("MlpPolicy", DummyVecEnv([UAVGoalEnv] * 16))``
    with torch's default thread count and the same network and rollout sizes; ours is
    ``build_model`` on the batched ``UAVGoalVecEnv`` with the paper config (``curriculum/paper.toml``).
    Both learn on stage-1 missions; the first ``learn`` call (compilation, warm-up) is not timed.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from harness.algos import build_model
    from harness.envs import UAVGoalEnv
    from harness.envs.vec_env import UAVGoalVecEnv

    cfg = load_train_config(Path(__file__).resolve().parent.parent / "curriculum" / "paper.toml")
    sampler = StageSampler(cfg.curriculum.stages[0], cfg.curriculum.candidates)

    def timed(model, steps_per_iter: int) -> float:
        model.learn(total_timesteps=steps_per_iter)  # warm-up: compile, first rollout
        done, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            model.learn(total_timesteps=steps_per_iter, reset_num_timesteps=False)
            done += steps_per_iter
        return done / (time.perf_counter() - t0)

    env_cfg = make_env_config(cfg.env, max_episode_steps=400)
    plain = DummyVecEnv([lambda: UAVGoalEnv(mission=sampler, config=env_cfg) for _ in range(plain_envs)])
    plain_model = PPO("MlpPolicy", plain, n_steps=128, batch_size=512, n_epochs=4, seed=0, device="cpu",
                      policy_kwargs={"net_arch": list(cfg.algo.net_arch)})
    plain_threads = torch.get_num_threads()  # torch's default: what a first script gets
    plain_sps = timed(plain_model, 128 * plain_envs)
    n_envs = cfg.n_envs
    venv = UAVGoalVecEnv(n_envs, mission=sampler, config=env_cfg, seed=0)
    ours = build_model(venv, cfg.algo, seed=0)
    ours_sps = timed(ours, cfg.algo.n_steps * n_envs)
    return {"plain_sb3_ppo_dummyvecenv_steps_per_s": plain_sps, "plain_n_envs": plain_envs,
            "harness_ppo_rnd_sil_steps_per_s": ours_sps, "harness_n_envs": n_envs,
            "speedup": ours_sps / plain_sps, "cpu_count": os.cpu_count(), "plain_torch_threads": plain_threads,
            "harness_torch_threads": torch.get_num_threads(), "rnd": cfg.algo.rnd, "sil": cfg.algo.sil,
            "seconds_per_measurement": seconds}


def bench_learn(threshold: float = 0.95, window: int = 1000, seed: int = 0, run_dir: str | None = None) -> dict:
    """Wall-clock for stage 1 to reach ``threshold`` success over the last ``window`` episodes.

    Trains the paper config's stage 1 (``curriculum/baseline.toml``) with promotion by
    success rate, so the run stops as soon as the target is met (or at the stage-1 budget).
    """
    import tempfile

    cfg = load_train_config(Path(__file__).resolve().parent.parent / "curriculum" / "baseline.toml", seed=seed,
                            budget="paper")
    cfg = replace(cfg, curriculum=replace(cfg.curriculum, promotion="success", success_threshold=threshold,
                                          success_window=window))
    with tempfile.TemporaryDirectory() as tmp:
        t = Trainer.create(cfg, run_dir or Path(tmp) / "run", progress=False)
        t0 = time.perf_counter()
        t.run()
        wall = time.perf_counter() - t0
        reached = t.state.total_episodes < cfg.curriculum.stages[0].episodes
        return {"stage": "stage1", "success_threshold": threshold, "success_window_episodes": window,
                "reached": reached, "wall_s": wall, "timesteps": t.timesteps, "episodes": t.state.total_episodes,
                "steps_per_s": t.timesteps / wall, "n_envs": cfg.n_envs, "seed": seed, "cpu_count": os.cpu_count()}


# -- CLI -----------------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=None, help="training config TOML (e.g. curriculum/paper.toml)")
    p.add_argument("--run-dir", default=None, help="run folder to create (runs/NAME)")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the config's, 0)")
    p.add_argument("--budget", default=None, help="episode budget: a name from [budgets] (paper, quick) or a factor")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue an interrupted run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    if args.resume:
        if args.config or args.seed is not None or args.budget:
            raise ConfigError("--resume continues a run with its own config.resolved.toml; drop --config/--seed/--budget")
        trainer = Trainer.resume(args.resume, progress=not args.no_progress)
    else:
        if not args.config or not args.run_dir:
            raise ConfigError("give --config CONFIG.toml and --run-dir runs/NAME (or --resume runs/NAME)")
        cfg = load_train_config(args.config, seed=args.seed, budget=args.budget or "paper")
        trainer = Trainer.create(cfg, args.run_dir, progress=not args.no_progress)
    final = trainer.run()
    print(f"final policy: {final} ({trainer.state.total_episodes} episodes, {trainer.timesteps} steps, "
          f"{trainer.wall_s:.0f} s)")
    return 0
