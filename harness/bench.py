"""The point-mass env benchmark (``uav-harness bench env``): agent-steps/s of the single env and the VecEnv.

The training benchmarks are :mod:`harness.bench_train`, the JSBSim one :mod:`harness.bench_jsbsim`.
"""

from __future__ import annotations

import time

import numpy as np

from harness.hostinfo import host_facts


def bench_env_pointmass(sizes: tuple[int, ...] = (1, 256, 4096), seconds: float = 3.0) -> dict:
    """Agent-steps/s of the single env (N = 1) and the batched VecEnv (N > 1), hold-all actions."""
    from harness.envs import UAVGoalEnv, UAVGoalVecEnv

    out: dict = {"dynamics": "pointmass", **host_facts(), "numba_threads": _numba_threads()}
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
