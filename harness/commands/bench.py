"""``uav-harness bench env|train|learn``: benchmarks. Each prints a table, or one JSON object with ``--json``.

Command-line glue over :func:`harness.bench.bench_env_pointmass`, :func:`harness.bench_jsbsim.bench_jsbsim`
and :mod:`harness.bench_train` (``bench_train``, ``bench_learn``).
"""

from __future__ import annotations

import argparse
import json

from harness.commands.argtypes import positive_float, positive_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "what",
        choices=["env", "train", "learn"],
        help="env: env steps/s; train: trainer env-steps/s vs plain SB3; "
        "learn: wall-clock until stage 1 reaches 95%% success",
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


def run(args: argparse.Namespace) -> int:
    """Run the benchmark ``args.what`` names; print its figures as a table, or one JSON object with ``--json``."""
    if args.what == "env" and args.dynamics == "pointmass":
        from harness.bench import bench_env_pointmass

        res = bench_env_pointmass(tuple(args.sizes), args.seconds)
    elif args.what == "env":
        from harness.bench_jsbsim import bench_jsbsim

        res = bench_jsbsim()
    elif args.what == "learn":
        from harness.bench_train import bench_learn

        res = bench_learn()
    else:
        from harness.bench_train import bench_train, format_bench_train

        res = bench_train(seconds=args.seconds)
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
