"""``uav-harness finetune-gap``: fine-tune a point-mass policy on JSBSim in chunks and measure the gap.

    uav-harness finetune-gap --init shipped --out runs/finetune_gap            # 5 chunks of 1e5 JSBSim steps
    uav-harness finetune-gap --init POLICY --chunks 10 --chunk-steps 100000 --trials 30 --out DIR
    uav-harness finetune-gap --init shipped --random-missions hard --random-n 30 --out DIR   # where the gap grows

Before the first chunk and after every chunk the current policy flies the same test missions with
the same seeds on the point mass and on JSBSim; ``DIR/gap.csv`` gets one row per evaluation (JSBSim
steps so far, success per backend with Wilson 95 % intervals, the gap in points) and ``DIR/gap.png``
the figure drawn from it (:mod:`harness.reporting.finetune`). Library: :func:`harness.finetune.finetune_gap`.
"""

from __future__ import annotations

import argparse

from harness.commands.argtypes import SEED, nonneg_int, out_dir, positive_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--init", required=True, metavar="POLICY", help="policy to start from: 'shipped' or a policy .zip")
    p.add_argument(
        "--out", type=out_dir("output folder"), required=True, help="folder for policies, evaluations, gap.csv"
    )
    p.add_argument(
        "--config",
        default="curriculum/finetune_full.toml",
        help="training config (its last stage, algo and env; default curriculum/finetune_full.toml, the "
        "package's when not in this folder)",
    )
    p.add_argument(
        "--chunks", type=nonneg_int("chunks"), default=5, help="fine-tuning chunks (0: only evaluate --init)"
    )
    p.add_argument(
        "--chunk-steps",
        type=positive_int("steps per chunk"),
        default=100_000,
        help="JSBSim env steps per chunk (all aircraft together)",
    )
    p.add_argument(
        "--n-envs",
        type=positive_int("JSBSim aircraft"),
        default=None,
        help="batched JSBSim aircraft (default: the config's)",
    )
    p.add_argument("--workers", type=positive_int("JSBSim worker processes"), default=2)
    p.add_argument(
        "--scenarios", nargs="*", default=["scenario1", "scenario2"], help="evaluation scenarios (or scenario/case)"
    )
    p.add_argument("--trials", type=positive_int("trials per case"), default=10, help="trials per case and backend")
    p.add_argument(
        "--random-missions",
        nargs="*",
        default=[],
        metavar="PRESET",
        help="also fly random missions of these presets (curriculum/random_missions.toml), one trial each",
    )
    p.add_argument("--random-n", type=positive_int("random missions per subgoal count"), default=30)
    p.add_argument("--seed", type=SEED, default=0)


def run(args: argparse.Namespace) -> int:
    from harness.finetune import finetune_gap

    path = finetune_gap(
        args.init,
        args.out,
        config=args.config,
        chunks=args.chunks,
        chunk_steps=args.chunk_steps,
        n_envs=args.n_envs,
        workers=args.workers,
        scenarios=args.scenarios,
        trials=args.trials,
        seed=args.seed,
        random_missions=args.random_missions,
        random_n=args.random_n,
    )
    print(f"wrote {path} and {path.with_suffix('.png')}")
    return 0
