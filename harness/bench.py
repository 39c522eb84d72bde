"""Benchmarks (``uav-harness bench env|train``). Each prints a table, or one JSON object with ``--json``."""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from harness.argtypes import positive_float, positive_int


def bench_env_pointmass(sizes: tuple[int, ...] = (1, 256, 4096), seconds: float = 3.0) -> dict:
    """Agent-steps/s of the single env (N = 1) and the batched VecEnv (N > 1), hold-all actions."""
    from harness.envs import UAVGoalEnv, UAVGoalVecEnv

    out: dict = {"dynamics": "pointmass", "cpu_count": os.cpu_count(), "numba_threads": _numba_threads()}
    for n in sizes:
        if n == 1:
            env = UAVGoalEnv()
            env.reset(seed=0)
            env.step(13)
            steps, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                for _ in range(1000):
                    _, _, te, tr, _ = env.step(13)
                    if te or tr:
                        env.reset()
                steps += 1000
            out["single_env_steps_per_s"] = steps / (time.perf_counter() - t0)
        else:
            venv = UAVGoalVecEnv(n, seed=0)
            venv.reset()
            rng = np.random.default_rng(0)
            actions = rng.integers(0, 27, size=(64, n))
            venv.step(actions[0])
            steps, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                for k in range(16):
                    venv.step(actions[k % 64])
                steps += 16 * n
            out[f"vec_env_n{n}_steps_per_s"] = steps / (time.perf_counter() - t0)
    out["sizes"] = list(sizes)
    return out


def _numba_threads() -> int:
    import numba

    # numba.config sets its settings with globals() at import time, so mypy cannot see them.
    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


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
    if args.what == "env" and args.dynamics == "pointmass":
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
