"""Throughput benchmark of PPORNDSIL (slow; run with ``pytest -m slow tests/test_algos_perf.py -s``).

Measures env-steps per CPU-second of one torch thread, which on a shared machine tracks
the uncontended wall-clock rate far better than wall time, for plain PPO and the full
algorithm (PPO + RND + SIL, default config: 128x128 MLPs, 4 epochs, 4096 minibatch) on a
fast batched toy VecEnv with a 30-dim observation and 27 actions.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from toy_envs import GoalLineVecEnv

from harness.algos import AlgoConfig, build_model


def _steps_per_cpu_second(cfg: AlgoConfig, n_envs: int, iterations: int = 3) -> float:
    model = build_model(GoalLineVecEnv(n_envs, size=40, max_steps=200, obs_dim=30, n_actions=27), cfg, seed=0)
    model.learn(cfg.n_steps * n_envs)  # first iteration: allocation, RND warm-up, SIL fill
    _, callback = model._setup_learn(10**9, None, reset_num_timesteps=False)
    cpu = []
    for _ in range(iterations):
        start = time.process_time()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
        model.train()
        cpu.append(time.process_time() - start)
    return cfg.n_steps * n_envs / float(np.median(cpu))


@pytest.mark.slow
@pytest.mark.parametrize("n_envs", [256, 1024])
def test_full_algorithm_throughput(n_envs):
    full = AlgoConfig(torch_threads=1)
    plain = dataclasses.replace(full, rnd=False, sil=False)
    rate_full, rate_plain = _steps_per_cpu_second(full, n_envs), _steps_per_cpu_second(plain, n_envs)
    print(f"\nn_envs={n_envs}: PPO {rate_plain:,.0f}, PPO+RND+SIL {rate_full:,.0f} env-steps per CPU-second")
    assert rate_full >= 20_000
    assert rate_full >= 0.6 * rate_plain  # RND + SIL stay a modest fraction of PPO's cost
