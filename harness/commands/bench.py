"""``uav-harness bench env|train|learn``: benchmarks. Each prints a table, or one JSON object with ``--json``.

Command-line glue over :func:`harness.bench.bench_env_pointmass`, :func:`harness.bench_jsbsim.bench_jsbsim`
and :mod:`harness.bench_train` (``bench_train``, ``bench_learn``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from harness.commands.argtypes import SEED, positive_float, positive_int
from harness.config import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "what",
        choices=["env", "train", "learn"],
        help="env: env steps/s; train: trainer env-steps/s vs plain SB3; "
        "learn: wall-clock until stage 1 reaches 95%% success, or with --config to the end of that curriculum",
    )
    p.add_argument("--dynamics", default="pointmass", choices=["pointmass", "jsbsim"])
    p.add_argument(
        "--sizes",
        type=positive_int("a number of aircraft"),
        nargs="+",
        default=[1, 256, 4096],
        help="numbers of aircraft (env bench)",
    )
    p.add_argument(
        "--seconds", type=positive_float("the measuring time in seconds"), default=3.0, help="measuring time per size"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object of named figures")
    p.add_argument(
        "--config",
        default=None,
        help="learn: train this config (e.g. curriculum/full.toml) to its last stage's success gate and report "
        "wall-clock and steps to each stage promotion; train: the config to profile (default curriculum/paper.toml)",
    )
    p.add_argument(
        "--components",
        action="store_true",
        help="train: also time the trainer with RND and SIL off, RND only and SIL only (at 2 threads), "
        "and print what each adds per env step and per 1,000 multiply-accumulates of its arithmetic",
    )
    p.add_argument("--seed", type=SEED, default=None, help="learn: training seed (default 0)")
    p.add_argument("--out", default=None, metavar="RUN_DIR", help="learn: keep the run in this new folder")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark ``args.what`` names; print its figures as a table, or one JSON object with ``--json``."""
    if args.what == "env" and (args.config or args.out):
        raise ConfigError("--config and --out belong to `bench train` / `bench learn`, not `bench env`; drop them")
    if args.components and args.what != "train":
        raise ConfigError(f"--components belongs to `bench train`, not `bench {args.what}`; drop it")
    if args.seed is not None and args.what != "learn":  # env and train fly fixed seeds (figures comparable)
        raise ConfigError(
            f"--seed {args.seed} belongs to `bench learn` (its training seed), not `bench {args.what}`, which "
            f"always measures the same seeded workload; drop it"
        )
    if args.what == "train" and args.out:
        raise ConfigError("--out belongs to `bench learn` (it keeps the run folder), not `bench train`; drop it")
    if args.what == "learn" and args.out:  # the trainer's own checks speak of --run-dir, a flag bench does not have
        out = Path(args.out)
        if out.is_file():
            raise ConfigError(f"--out {args.out!r} is a file, not a folder; choose a new folder such as runs/NAME")
        if out.is_dir() and any(out.iterdir()):
            raise ConfigError(
                f"--out {args.out!r} is not empty; `bench learn` times a new run: choose a new folder such as "
                f"runs/NAME (continue a run in it with `uav-harness train --resume {args.out}`)"
            )
    if args.what == "env" and args.dynamics == "pointmass":
        from harness.bench import bench_env_pointmass

        res = bench_env_pointmass(tuple(args.sizes), args.seconds)
    elif args.what == "env":
        from harness.bench_jsbsim import bench_jsbsim

        res = bench_jsbsim()
    elif args.what == "learn" and args.config:
        from harness.bench_train import bench_learn_curriculum

        res = bench_learn_curriculum(args.config, seed=args.seed or 0, run_dir=args.out)
    elif args.what == "learn":
        from harness.bench_train import bench_learn

        res = bench_learn(seed=args.seed or 0, run_dir=args.out)
    else:
        from harness.bench_train import bench_train, format_bench_train

        res = bench_train(seconds=args.seconds, config=args.config, components=args.components)
        if not args.json:
            print(format_bench_train(res))
            return 0
    if args.json:
        print(json.dumps(res, sort_keys=True))
    else:
        for k, v in res.items():
            print(
                f"{k:>40}: {v:,.0f}"
                if isinstance(v, float) and abs(v) >= 100
                else f"{k:>40}: {v:.3g}"
                if isinstance(v, float)
                else f"{k:>40}: {v}"
            )
    return 0
