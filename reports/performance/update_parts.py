"""Direct timing of the parts of one trainer update (the README Performance row on the faster host).

``bench train --components`` says what RND and SIL add per env step; this says where inside the
update it goes. It builds the trainer of a config (default ``curriculum/full_margin_fpa_t2.toml``),
runs four iterations (the last fills its rollout buffer), fills the SIL replay, then times at the config's
torch thread count (median of ``--reps`` rounds of ``--n`` calls each, milliseconds):

* ``clip_and_step_ms``: the trainer's flat clip-and-Adam step; ``torch_clip_and_step_ms``: torch's
  ``clip_grad_norm_`` per group and ``optimizer.step()`` on the same optimiser;
* ``minibatch_ms`` / ``minibatch_with_predictor_ms``: one PPO minibatch (forward, backward, step)
  without and with the RND predictor's loss on ``rnd_update_proportion`` of its rows;
* ``predictor_ms``: the predictor's forward and backward pass alone on those rows, and
  ``gather_rows_ms`` the gathering of their inputs and target embeddings;
* ``sil_update_ms``: the whole SIL update of an iteration (``sil_updates_per_iteration`` steps);
* ``sil_store_ms``: the SIL bookkeeping of one rollout (``SILReplay.add_rollout``: finished positive
  episodes stored, unfinished ones kept pending), on the fourth rollout of the run, whose envs hold
  the unfinished episodes of three rollouts before it (``sil_pending_rows``), each call on a copy of
  the replay as it was before that rollout;
* ``distribution_ms``: the action head and distribution of a minibatch alone (logits, ``log_prob``
  and ``entropy``, forward and backward, from the actor's latent features);
* ``tanh_torch_ms`` / ``tanh_numpy_ms`` / ``tanh_rational_ms``: one tanh layer's forward on a minibatch
  (the actor's first pre-activations), by torch at the config's threads, by
  :class:`~harness.algos.numerics.FastTanh` and by :class:`~harness.algos.numerics.RationalTanh`.

A fresh policy's logits are near zero; a trained one's are confident, and some kernels (the
categorical's ``exp`` of very negative logits) cost more then. ``--init POLICY`` starts from a
trained policy's actor-critic weights and ``--stage NAME`` draws the rollout from that stage
(default: the first), so the timing is of a late-stage update.

Fake gradients feed the step timings; parameters change, which does not matter for timing.
Usage: ``python reports/performance/update_parts.py [--config FILE] [--init POLICY --stage NAME] [--json]``.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time
from typing import Callable

import numpy as np
import torch as th


def _ms(f: Callable[[], object], n: int, reps: int) -> float:
    """Median over ``reps`` rounds of the mean time of ``n`` calls of ``f``, in milliseconds (after a warm-up)."""
    for _ in range(max(2, n // 5)):
        f()
    rounds = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        rounds.append((time.perf_counter() - t0) / n * 1e3)
    return statistics.median(rounds)


def measure(config: str, n: int, reps: int, init: str | None = None, stage_name: str | None = None) -> dict:
    from harness.algos import build_model
    from harness.algos.numerics import FastTanh, RationalTanh
    from harness.algos.ppo import set_compute_threads
    from harness.bench_train import _fill_sil_replay
    from harness.curriculum import StageSampler
    from harness.envs.goal_env import make_env_config
    from harness.envs.vec_env import UAVGoalVecEnv
    from harness.train import load_train_config

    cfg = load_train_config(config)
    a = cfg.algo
    set_compute_threads(a.torch_threads)
    stages = {s.name: s for s in cfg.curriculum.stages}
    if stage_name is not None and stage_name not in stages:
        raise SystemExit(f"--stage {stage_name!r} is not a stage of {config}: one of {', '.join(stages)}")
    stage = stages[stage_name] if stage_name else cfg.curriculum.stages[0]
    env_cfg = make_env_config(cfg.env, max_episode_steps=stage.max_episode_steps)
    venv = UAVGoalVecEnv(cfg.n_envs, mission=StageSampler(stage, cfg.curriculum.candidates), config=env_cfg, seed=0)
    model = build_model(venv, a, seed=0)
    if init:
        from harness.finetune import load_init_weights

        load_init_weights(model, init)
    replay = model.sil_buffer
    assert replay is not None, f"{config} trains without SIL: there is no replay to time"
    stored: list = []  # (replay before the call, the call's arguments) of the last rollout
    add_rollout = replay.add_rollout

    def capture(*args: np.ndarray) -> dict[str, int]:
        snapshot = copy.deepcopy(replay)
        snapshot.__dict__.pop("add_rollout", None)  # the copy's own method, not this wrapper
        stored[:] = [snapshot, [np.array(x, copy=True) for x in args]]
        return add_rollout(*args)

    replay.add_rollout = capture  # type: ignore[method-assign, assignment]
    model.learn(total_timesteps=4 * a.n_steps * cfg.n_envs)  # four rollouts: episodes pending across them
    replay.add_rollout = add_rollout  # type: ignore[method-assign]
    before, store_args = stored
    _fill_sil_replay(model)
    policy, buf, rnd = model.policy, model.rollout_buffer, model.policy.rnd
    assert rnd is not None, f"{config} trains without RND: there is no predictor to time"
    opt = policy.optimizer
    data = next(iter(buf.get(a.batch_size)))
    actions = data.actions.long().flatten()
    rows = data.indices[(th.rand(len(data.indices)) < a.rnd_update_proportion).numpy()]

    def fake_grads() -> None:
        for p in policy.parameters():
            p.grad = th.randn_like(p) * 1e-3

    def torch_step() -> None:
        for g in opt.param_groups:
            th.nn.utils.clip_grad_norm_(g["params"], model.max_grad_norm)
        opt.step()

    def minibatch(with_predictor: bool) -> None:
        values, values_int, log_prob, entropy = policy.evaluate_actions_int(data.observations, actions)
        loss = values.mean() + values_int.mean() + log_prob.mean()
        if entropy is not None:
            loss = loss + entropy.mean()
        if with_predictor:
            loss = loss + rnd.predictor_loss(*buf.rnd_rows(rows))
        opt.zero_grad()
        loss.backward()
        model._clip_and_step()

    def distribution() -> None:
        with th.no_grad():
            latent = policy.mlp_extractor.forward_actor(policy.extract_features(data.observations))
        dist = policy._get_action_dist_from_latent(latent.requires_grad_(True))  # the trainer's own path
        (dist.log_prob(actions).mean() + dist.entropy().mean()).backward()

    with th.no_grad():  # the actor's first hidden pre-activations of the minibatch
        pre = policy.mlp_extractor.policy_net[0](policy.extract_features(data.observations))
    fast_tanh, rational_tanh = FastTanh(), RationalTanh()

    def sil_store() -> None:
        fresh = copy.deepcopy(before)
        t0 = time.perf_counter()
        fresh.add_rollout(*store_args)
        store_s.append(time.perf_counter() - t0)

    store_s: list[float] = []
    for _ in range(reps * max(2, n // 4)):
        sil_store()

    def predictor() -> None:
        rnd.predictor_loss(*buf.rnd_rows(rows)).backward()

    fake_grads()
    out = {
        "config": config,
        "init": init,
        "stage": stage.name,
        "fast_categorical": a.fast_categorical,
        "fast_tanh": a.fast_tanh,
        "rational_tanh": a.rational_tanh,
        "torch_threads": a.torch_threads,
        "n_envs": cfg.n_envs,
        "batch_size": a.batch_size,
        "predictor_rows": int(len(rows)),
        "sil_steps": a.sil_updates_per_iteration,
        "sil_batch_size": a.sil_batch_size,
        "n_params": int(sum(p.numel() for p in policy.parameters())),
        "clip_and_step_ms": _ms(model._clip_and_step, n * 10, reps),
        "torch_clip_and_step_ms": _ms(torch_step, n * 10, reps),
        "gather_rows_ms": _ms(lambda: buf.rnd_rows(rows), n * 10, reps),
        "predictor_ms": _ms(predictor, n * 5, reps),
        "minibatch_ms": _ms(lambda: minibatch(False), n, reps),
        "minibatch_with_predictor_ms": _ms(lambda: minibatch(True), n, reps),
        "sil_update_ms": _ms(model._train_sil, max(2, n // 4), reps),
        "sil_store_ms": statistics.median(store_s) * 1e3,  # the call alone, each on a fresh copy
        "sil_pending_rows": int(before.pending_counts.sum()),
        "distribution_ms": _ms(distribution, n * 5, reps),
        "tanh_torch_ms": _ms(lambda: th.tanh(pre), n * 10, reps),
        "tanh_numpy_ms": _ms(lambda: fast_tanh(pre), n * 10, reps),
        "tanh_rational_ms": _ms(lambda: rational_tanh(pre), n * 10, reps),
    }
    venv.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="curriculum/full_margin_fpa_t2.toml")
    p.add_argument("--init", help="start from this trained policy's weights (a policy .zip or .pt)")
    p.add_argument("--stage", help="draw the rollout from this stage of the config (default: its first)")
    p.add_argument("--n", type=int, default=20, help="calls per round (the cheap parts: 5-10x as many)")
    p.add_argument("--reps", type=int, default=5, help="rounds; the median is reported")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = p.parse_args()
    np.random.seed(0)
    th.manual_seed(0)
    res = measure(args.config, args.n, args.reps, args.init, args.stage)
    print(json.dumps(res, indent=1) if args.json else "\n".join(f"{k}: {v}" for k, v in res.items()))


if __name__ == "__main__":
    main()
