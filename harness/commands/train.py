"""``uav-harness train``: train PPO(+RND+SIL) on a curriculum into a run folder; ``--resume`` continues one.

    uav-harness train --config curriculum/paper.toml --run-dir runs/NAME --seed S [--budget quick]
    uav-harness train --resume runs/NAME

Command-line glue only: the run folder, checkpoints and resume are :class:`harness.train.Trainer`'s
(see :mod:`harness.train`); the config comes from :func:`harness.train.load_train_config` with the
flags' changes (:func:`harness.train.with_overrides`).
"""

from __future__ import annotations

import argparse
import sys

from harness.commands.argtypes import SEED, positive_int
from harness.config import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=None, help="training config TOML (e.g. curriculum/paper.toml)")
    p.add_argument("--run-dir", default=None, help="run folder to create (runs/NAME)")
    p.add_argument("--seed", type=SEED, default=None, help="seed (default: the config's, 0)")
    p.add_argument("--budget", default=None, help="episode budget: a name from [budgets] (paper, quick) or a factor")
    p.add_argument(
        "--n-envs",
        type=positive_int("the number of batched aircraft"),
        default=None,
        help="batched aircraft per rollout (default: the config's n_envs)",
    )
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue an interrupted run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--init",
        default=None,
        metavar="POLICY",
        help="start from this trained policy ('shipped' or a .zip; fine-tuning, e.g. with --dynamics jsbsim)",
    )
    p.add_argument("--dynamics", default=None, help="backend to train on: pointmass or jsbsim (default: the config's)")


def run(args: argparse.Namespace) -> int:
    """``uav-harness train``: exit 0 when finished (or already finished), 128 + signal when stopped by one."""
    from harness.envs.goal_env import make_env_config
    from harness.train import Trainer, load_train_config, with_overrides

    if args.resume:
        if (
            args.config
            or args.run_dir
            or args.seed is not None
            or args.budget is not None
            or args.n_envs
            or args.init is not None
            or args.dynamics is not None
        ):
            raise ConfigError(
                "--resume continues a run with its own config.resolved.toml; drop "
                "--config/--run-dir/--seed/--budget/--n-envs/--init/--dynamics"
            )
        trainer = Trainer.resume(args.resume, progress=not args.no_progress)
        if trainer.already_finished:
            trainer.close()
            print(
                f"run {args.resume} already finished ({trainer.state.total_episodes} episodes, {trainer.timesteps} "
                f"steps); final policy: {trainer.run_dir / 'final_policy.zip'}"
            )
            return 0
    else:
        for flag, value, fix in (
            ("--init", args.init, "give 'shipped' or a policy .zip, or drop --init to start from fresh networks"),
            ("--dynamics", args.dynamics, "give pointmass or jsbsim, or drop --dynamics for the config's"),
        ):
            if value is not None and not value.strip():
                raise ConfigError(f"{flag} {value!r} is empty; {fix}")
        if not args.config or not args.run_dir:
            raise ConfigError("give --config CONFIG.toml and --run-dir runs/NAME (or --resume runs/NAME)")
        # an empty --budget is refused (load_train_config's message), not read as the default paper budget
        budget = "paper" if args.budget is None else args.budget
        cfg = load_train_config(args.config, seed=args.seed, budget=budget)
        given = cfg
        cfg = with_overrides(cfg, n_envs=args.n_envs, dynamics=args.dynamics, init=args.init)
        if args.init:  # the weights fix the observation and network; say so where they replace the config's
            changed = [
                f"{key} {old!r} -> {new!r}"
                for key, old, new in (
                    ("obs_mode", make_env_config(given.env).obs_mode, make_env_config(cfg.env).obs_mode),
                    ("algo.net_arch", list(given.algo.net_arch), list(cfg.algo.net_arch)),
                )
                if old != new
            ]
            if changed:
                print(
                    f"--init {args.init}: its policy card sets {', '.join(changed)} (the config's value replaced)",
                    file=sys.stderr,
                )
        trainer = Trainer.create(cfg, args.run_dir, progress=not args.no_progress)
    final = trainer.run()
    print(
        f"final policy: {final} ({trainer.state.total_episodes} episodes, {trainer.timesteps} steps, "
        f"{trainer.wall_s:.0f} s)"
    )
    return 0
