"""Tests of harness.algos: config, SIL replay and loss, RND, PPORNDSIL training and persistence.

Everything runs on the tiny batched toy env of ``toy_envs.py`` with 16-unit networks and a
few hundred env steps per run.
"""

from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from toy_envs import GoalLineVecEnv

from harness.algos import (
    PPORNDSIL,
    RND,
    ActorCriticRNDPolicy,
    AlgoConfig,
    SILReplay,
    build_model,
    discounted_returns,
    export_policy,
    load_policy,
    sil_losses,
)
from harness.algos.ppo import HARNESS_STATE_MEMBER
from harness.config import ConfigError, from_mapping

TINY = dict(
    n_steps=16,
    batch_size=64,
    n_epochs=2,
    net_arch=(16, 16),
    rnd_net_arch=(16, 16),
    rnd_output_dim=8,
    rnd_obs_warmup_steps=4,
    sil_buffer_size=2000,
    sil_batch_size=64,
    sil_updates_per_iteration=4,
    sil_min_buffer_size=16,
    torch_threads=1,
)
STEPS = 3 * 16 * 8  # three iterations of 16 steps x 8 envs


def tiny(**overrides) -> AlgoConfig:
    return AlgoConfig(**{**TINY, **overrides})


def train(cfg: AlgoConfig, steps: int = STEPS, seed: int = 0, **env_kwargs) -> PPORNDSIL:
    model = build_model(GoalLineVecEnv(8, **env_kwargs), cfg, seed=seed)
    model.learn(steps)
    return model


def policy_state(model) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def assert_same(a, b, where: str = "") -> None:
    """Exact equality of nested dicts/lists of tensors, arrays and numbers."""
    if isinstance(a, dict):
        assert set(a) == set(b), f"{where}: keys differ: {set(a) ^ set(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, th.Tensor):
        assert th.equal(a, b), f"{where} differs"
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


# ------------------------------------------------------------------------------ config


def test_default_config_is_valid_and_builds_from_toml_table():
    AlgoConfig().validate()
    cfg = from_mapping(AlgoConfig, {"net_arch": [64, 64], "sil": False})
    assert cfg.net_arch == (64, 64) and cfg.sil is False


@pytest.mark.parametrize(
    "key, value",
    [
        ("gamma", 1.5),
        ("learning_rate", -1.0),
        ("activation", "sigmoid"),
        ("sil_min_buffer_size", 10**7),
        ("rnd_update_proportion", 0.0),
        ("rnd_update_epochs", 5),
        ("net_arch", [64, 0]),
    ],
)
def test_config_rejects_bad_value_naming_it(key, value):
    with pytest.raises(ConfigError, match=rf"algo\.{key}=") as err:
        from_mapping(AlgoConfig, {key: value})
    assert "must be" in str(err.value) and str(value if key != "net_arch" else tuple(value)) in str(err.value)


def test_build_model_rejects_minibatch_larger_than_rollout():
    with pytest.raises(ConfigError, match="batch_size=4096 exceeds the rollout size"):
        build_model(GoalLineVecEnv(2), AlgoConfig(n_steps=16, torch_threads=1), seed=0)


def test_build_model_gives_numba_the_torch_thread_count():
    """torch_threads caps numba's env kernels too: two 1-thread trainings on 2 cores must not each spin on both."""
    import numba

    saved = (th.get_num_threads(), numba.get_num_threads())
    try:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        build_model(GoalLineVecEnv(8), AlgoConfig(n_steps=16, batch_size=64, torch_threads=1), seed=0)
        assert (th.get_num_threads(), numba.get_num_threads()) == (1, 1)
        too_many = numba.config.NUMBA_NUM_THREADS + 1  # more than numba's pool holds: capped, not an error
        build_model(GoalLineVecEnv(8), AlgoConfig(n_steps=16, batch_size=64, torch_threads=too_many), seed=0)
        assert (th.get_num_threads(), numba.get_num_threads()) == (too_many, numba.config.NUMBA_NUM_THREADS)
    finally:
        th.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])


def test_default_reward_scale_keeps_sil_advantage_unsaturated():
    """A +20 goal after 50 steps: scaled returns stay below the SIL clip (V = 0), unscaled ones saturate it."""
    cfg = AlgoConfig()
    env_rewards = np.full(50, -0.01)
    env_rewards[-1] += 20.0
    ends = np.zeros(50, dtype=bool)
    ends[-1] = True
    scaled = discounted_returns(cfg.reward_scale * env_rewards, ends, cfg.gamma)
    assert scaled[-1] == pytest.approx(0.05 * 19.99)
    assert scaled[0] == pytest.approx(0.05 * (20 * cfg.gamma**49 - 0.01 * (1 - cfg.gamma**50) / (1 - cfg.gamma)))
    clipped = np.clip(scaled - 0.0, 0, cfg.sil_clip)
    assert np.all(clipped < cfg.sil_clip) and np.all(np.diff(clipped) > 0)  # ranks states, never saturated
    unscaled = discounted_returns(env_rewards, ends, cfg.gamma)
    assert np.all(np.clip(unscaled, 0, cfg.sil_clip) == cfg.sil_clip)  # why the scale is needed


# ------------------------------------------------------------------------------ SIL


def test_discounted_returns_hand_made_and_against_loop():
    r = discounted_returns(np.array([1.0, 0.0, 2.0, 3.0, 4.0]), np.array([0, 0, 1, 0, 1], bool), 0.5)
    np.testing.assert_array_equal(r, [1.5, 1.0, 2.0, 5.0, 4.0])
    rng = np.random.default_rng(0)
    rewards, ends = rng.normal(size=3000), rng.random(3000) < 0.002  # episodes of ~500 steps
    expected, running = np.empty(3000), 0.0
    for t in reversed(range(3000)):
        running = rewards[t] + 0.99 * running * (not ends[t])
        expected[t] = running
    np.testing.assert_allclose(discounted_returns(rewards, ends, 0.99), expected, rtol=1e-12, atol=1e-12)


def _replay(n_envs: int = 2, capacity: int = 100, gamma: float = 0.5) -> SILReplay:
    return SILReplay(capacity, (1,), 1, n_envs, gamma, alpha=0.6)


def _rollout(rewards, dones, t0: int = 0, env_rewards=None):
    """Time-major arrays; observation = 100 * env + global step, action = global step."""
    rewards, dones = np.asarray(rewards, np.float32).T, np.asarray(dones, bool).T
    T, E = rewards.shape
    steps = np.arange(t0, t0 + T)[:, None]
    obs = (100 * np.arange(E)[None, :] + steps).astype(np.float32)[..., None]
    actions = np.broadcast_to(steps, (T, E)).astype(np.int64)[..., None]
    positive = (np.asarray(env_rewards, np.float32).T if env_rewards is not None else rewards) > 0
    return obs, actions, rewards, positive, dones


def test_replay_stores_only_positive_episodes_with_mc_returns_across_rollouts():
    replay = _replay()
    # env 0: goal at step 2 (stored), then an unfinished episode; env 1: a failure (dropped), then unfinished.
    stats = replay.add_rollout(
        *_rollout([[-0.01, -0.01, 1.0, -0.01], [-1.0, -0.01, -0.01, -0.01]], [[0, 0, 1, 0], [0, 1, 0, 0]])
    )
    assert stats == {"episodes_finished": 2, "episodes_stored": 1, "transitions_stored": 3}
    np.testing.assert_array_equal(replay.observations[:3, 0], [0, 1, 2])
    np.testing.assert_allclose(replay.returns[:3], [-0.01 - 0.005 + 0.25, -0.01 + 0.5, 1.0], rtol=1e-6)
    np.testing.assert_array_equal(replay.pending_counts, [1, 2])
    # Next rollout: env 0 finishes positively (episode spans both rollouts), env 1 negatively.
    replay.add_rollout(*_rollout([[-0.01, 2.0], [-0.01, -1.0]], [[0, 1], [0, 1]], t0=4))
    assert replay.size == 6 and replay.episodes_stored == 2
    np.testing.assert_array_equal(replay.observations[3:6, 0], [3, 4, 5])
    np.testing.assert_allclose(replay.returns[3:6], [-0.01 - 0.005 + 0.5, -0.01 + 1.0, 2.0], rtol=1e-6)
    np.testing.assert_array_equal(replay.pending_counts, [0, 0])
    np.testing.assert_array_equal(replay.priorities[:6], 1.0)  # new transitions: max priority


def test_replay_bookkeeping_independent_of_rollout_boundaries():
    rng = np.random.default_rng(1)
    T, E = 40, 3
    rewards = rng.choice([-0.01, -0.5, 1.0], p=[0.8, 0.1, 0.1], size=(E, T))
    dones = rng.random((E, T)) < 0.15
    whole, split = _replay(E, 1000, 0.9), _replay(E, 1000, 0.9)
    whole.add_rollout(*_rollout(rewards, dones))
    for lo, hi in ((0, 13), (13, 29), (29, 40)):
        split.add_rollout(*_rollout(rewards[:, lo:hi], dones[:, lo:hi], t0=lo))
    assert whole.size == split.size > 0
    a, b = np.argsort(whole.observations[: whole.size, 0]), np.argsort(split.observations[: split.size, 0])
    np.testing.assert_array_equal(whole.observations[a], split.observations[b])
    np.testing.assert_array_equal(whole.actions[a], split.actions[b])
    np.testing.assert_allclose(whole.returns[a], split.returns[b], rtol=1e-6)
    np.testing.assert_array_equal(whole.pending_counts, split.pending_counts)


def test_replay_judges_positivity_on_env_reward_not_bootstrap_and_caps_long_episodes():
    replay = _replay(n_envs=1, capacity=3)
    # Truncated episode: the last reward includes a positive bootstrap gamma*V, env rewards are all negative.
    replay.add_rollout(*_rollout([[-0.01, 0.49]], [[0, 1]], env_rewards=[[-0.01, -0.01]]))
    assert replay.size == 0
    # A 5-step positive episode in a 3-transition replay keeps its last 3 steps with full-episode returns.
    replay.add_rollout(*_rollout([[0.0, 0.0, 0.0, 0.0, 1.0]], [[0, 0, 0, 0, 1]], t0=2))
    np.testing.assert_array_equal(np.sort(replay.observations[:3, 0]), [4, 5, 6])
    np.testing.assert_allclose(np.sort(replay.returns[:3]), [0.25, 0.5, 1.0])


def test_replay_gather_and_running_sum_are_numpys_copy_and_cumsum():
    """The bookkeeping's row gather is boolean-mask indexing's copy, and the draw's running sum is np.cumsum."""
    from harness.algos.sil import _gather_rows, _running_sum

    rng = np.random.default_rng(3)
    for dtype, width, n_first, n_second in ((np.float32, 6, 50, 70), (np.int64, 1, 0, 9), (np.float32, 4, 9, 0)):
        first = rng.normal(size=(n_first, width)).astype(dtype)
        second = rng.normal(size=(n_second, width)).astype(dtype)
        idx = rng.integers(0, n_first + n_second, size=40)
        expected = np.empty((40, width), dtype)
        old = idx < n_first
        expected[old], expected[~old] = first[idx[old]], second[idx[~old] - n_first]
        out = np.empty_like(expected)
        _gather_rows(idx, first, second, out)
        np.testing.assert_array_equal(out, expected)
    for n in (0, 1, 7, 100_003):
        x = rng.random(n) ** 0.6 * 10.0 ** rng.integers(-6, 3, size=n)
        out = np.empty_like(x)
        _running_sum(x, out)
        assert np.array_equal(out, np.cumsum(x))  # the same additions in the same order: every bit
    # observations of more than one axis go through the gather as flat rows
    replay = SILReplay(100, (2, 3), 1, 2, 0.5, alpha=0.6)
    obs = rng.normal(size=(4, 2, 2, 3)).astype(np.float32)
    rewards = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], np.float32)
    dones = np.array([[0, 0], [1, 0], [0, 0], [0, 1]], bool)
    replay.add_rollout(obs[:2], np.zeros((2, 2, 1), np.int64), rewards[:2], rewards[:2] > 0, dones[:2])
    replay.add_rollout(obs[2:], np.zeros((2, 2, 1), np.int64), rewards[2:], rewards[2:] > 0, dones[2:])
    # env 0: steps 0-1 stored in the first rollout; env 1: steps 0-3, two of them pending across the boundary
    np.testing.assert_array_equal(replay.observations[:6], np.concatenate([obs[:2, 0], obs[:, 1]]))


def test_priorities_sampling_and_importance_weights():
    replay = _replay(n_envs=1)
    replay.add_rollout(*_rollout([[0.0, 0.0, 0.0, 1.0]], [[0, 0, 0, 1]]))
    replay.update_priorities(np.arange(4), np.array([0.0, 0.25, 1.0, 1.0]))
    np.testing.assert_array_equal(replay.priorities[:4], [1e-6, 0.25, 1.0, 1.0])
    assert replay.max_priority == 1.0
    p = np.array([1e-6, 0.25, 1.0, 1.0]) ** 0.6
    np.random.seed(0)
    batch = replay.sample(20000, beta=0.1)
    freq = np.bincount(batch.indices, minlength=4) / 20000
    np.testing.assert_allclose(freq, p / p.sum(), atol=0.01)
    expected_w = (p[batch.indices] / p.min()) ** -0.1  # (N P(i))^-beta / max_j (N P(j))^-beta
    np.testing.assert_allclose(batch.weights, expected_w, rtol=1e-6)
    assert batch.weights.max() <= 1.0 and freq[0] < 1e-3


def test_cached_priority_powers_sample_exactly_what_the_full_power_would():
    """``priorities_alpha`` is kept equal, bit for bit, to ``priorities ** alpha`` through inserts, updates and wrap."""
    from harness.algos import SILReplay

    rng = np.random.default_rng(3)
    replay = SILReplay(5000, (3,), 1, 1, 0.99, 0.6)
    for _ in range(40):
        n = int(rng.integers(1, 400))
        replay._insert(
            rng.normal(size=(n, 3)).astype(np.float32),
            np.zeros((n, 1), np.int64),
            rng.normal(size=n).astype(np.float32),
        )
        idx = rng.integers(0, replay.size, size=int(rng.integers(1, 600)))
        replay.update_priorities(idx, rng.random(idx.size) * 1.5)
        np.testing.assert_array_equal(replay.priorities_alpha[: replay.size], replay.priorities[: replay.size] ** 0.6)
    state = replay.state_dict()
    fresh = SILReplay(5000, (3,), 1, 1, 0.99, 0.6)
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh.priorities_alpha, replay.priorities_alpha)
    np.random.seed(1)
    a = replay.sample(512, 0.1)
    p = replay.priorities[: replay.size] ** 0.6  # the uncached formula
    np.random.seed(1)
    cdf = np.cumsum(p)
    idx = np.minimum(np.searchsorted(cdf, np.random.random(512) * cdf[-1], side="right"), replay.size - 1)
    np.testing.assert_array_equal(a.indices, idx)


def test_sil_loss_numbers_clip_and_nlogp_cap():
    values = th.tensor([0.0, 0.0, 0.0, 1.0])
    returns = th.tensor([0.5, 2.0, -1.0, 1.0])  # R - V = 0.5, 2 (clipped to 1), -1 and 0 (both invalid)
    log_prob = th.tensor([-1.0, -10.0, -2.0, -3.0], requires_grad=True)  # -log pi 10 capped at 5
    weights = th.tensor([1.0, 0.5, 1.0, 1.0])
    out = sil_losses(values, log_prob, returns, weights, clip=1.0, max_nlogp=5.0, w_value=0.01)
    assert out.n_valid == 2
    np.testing.assert_allclose(out.clipped_advantages.numpy(), [0.5, 1.0, 0.0, 0.0])
    assert out.policy.item() == pytest.approx((1 * 0.5 * 1 + 0.5 * 1.0 * 5) / 64)
    assert out.value.item() == pytest.approx((1 * 0.5 * 0.25 + 0.5 * 0.5 * 4.0) / 64)
    assert out.total.item() == pytest.approx(out.policy.item() + 0.01 * out.value.item())
    out.policy.backward()
    # The cap bounds the loss value but keeps the gradient (straight-through, as in the reference).
    np.testing.assert_allclose(log_prob.grad.numpy(), [-0.5 / 64, -0.5 / 64, 0.0, 0.0])


def test_sil_samples_with_return_below_value_get_exactly_zero_gradient():
    th.manual_seed(0)
    policy = ActorCriticRNDPolicy(
        spaces.Box(-1, 1, (4,), np.float32), spaces.Discrete(3), lambda _: 1e-3, net_arch=dict(pi=[16], vf=[16])
    )
    obs = th.randn(8, 4, requires_grad=True)
    actions = th.tensor([0, 1, 2, 0, 1, 2, 0, 1])
    values, log_prob, _ = policy.evaluate_actions(obs, actions)
    above = th.tensor([1, 0, 1, 0, 1, 0, 1, 0], dtype=th.bool)
    returns = values.detach().flatten() + th.where(above, 0.3, -0.3)
    out = sil_losses(values, log_prob, returns, th.ones(8), clip=1.0, max_nlogp=5.0, w_value=0.01)
    out.total.backward()
    assert th.all(obs.grad[~above] == 0) and th.all(obs.grad[above].abs().sum(dim=1) > 0)
    # A batch with no R > V leaves every parameter gradient exactly zero.
    policy.zero_grad()
    values, log_prob, _ = policy.evaluate_actions(obs.detach(), actions)
    sil_losses(values, log_prob, values.detach().flatten() - 0.1, th.ones(8), 1.0, 5.0, 0.01).total.backward()
    assert all(p.grad is None or th.all(p.grad == 0) for p in policy.parameters())


# ------------------------------------------------------------------------------ RND


def test_rnd_bonus_falls_on_a_repeated_observation_and_inputs_are_clipped():
    th.manual_seed(0)
    rnd = RND(4, (16, 16), 8, obs_clip=5.0)
    rnd.update_obs_stats(np.random.default_rng(0).normal(size=(1000, 4)))
    assert rnd.normalize_obs(th.full((1, 4), 100.0)).max().item() == 5.0
    x = rnd.normalize_obs(th.tensor([[0.5, -1.0, 0.2, 1.5]]))
    before = rnd.prediction_error(x).item()
    target_before = [p.clone() for p in rnd.target.parameters()]
    opt = th.optim.Adam(rnd.predictor.parameters(), lr=1e-2)
    for _ in range(50):
        opt.zero_grad()
        rnd.predictor_loss(x).backward()
        opt.step()
    assert rnd.prediction_error(x).item() < 0.1 * before
    assert all(th.equal(a, b) for a, b in zip(target_before, rnd.target.parameters()))


def test_rnd_target_never_changes_during_training_and_stats_are_set():
    model = build_model(GoalLineVecEnv(8), tiny(sil=False), seed=0)
    target0 = {k: v.clone() for k, v in model.policy.rnd.target.state_dict().items()}
    predictor0 = {k: v.clone() for k, v in model.policy.rnd.predictor.state_dict().items()}
    model.learn(STEPS)
    rnd = model.policy.rnd
    assert all(th.equal(v, rnd.target.state_dict()[k]) for k, v in target0.items())
    assert not all(th.equal(v, rnd.predictor.state_dict()[k]) for k, v in predictor0.items())
    # warm-up (4 x 8 observations) + 3 rollouts of 128 next observations entered the normaliser
    assert rnd.obs_count.item() == pytest.approx(4 * 8 + STEPS, abs=1e-3)
    assert np.isfinite(rnd.intrinsic_reward_std) and rnd.intrinsic_reward_std > 0


@pytest.mark.parametrize("update_epochs, expected_epochs", [(0, 2), (1, 1), (2, 2)])
def test_rnd_predictor_trains_only_in_the_first_rnd_update_epochs(update_epochs, expected_epochs):
    # TINY: 16 steps x 8 envs = 128 transitions per rollout, minibatches of 64 -> 2 per epoch, n_epochs = 2.
    # Adam counts the steps each predictor parameter took: minibatches of the epochs it trained in.
    model = train(tiny(sil=False, rnd_update_proportion=1.0, rnd_update_epochs=update_epochs))
    rnd, opt = model.policy.rnd, model.policy.optimizer
    steps = {int(opt.state[p]["step"]) for p in rnd.predictor.parameters()}
    assert steps == {3 * 2 * expected_epochs}  # 3 iterations x 2 minibatches x epochs with the predictor loss
    ac_steps = {int(opt.state[p]["step"]) for p in model.policy.actor_critic_parameters()}
    assert ac_steps == {3 * 2 * 2}  # the actor-critic steps in every minibatch of every epoch


# ------------------------------------------------------------------------------ PPORNDSIL


@pytest.mark.parametrize("use_rnd, use_sil", [(False, False), (True, False), (False, True), (True, True)])
def test_smoke_losses_finite_and_parameters_change(use_rnd, use_sil):
    cfg = tiny(rnd=use_rnd, sil=use_sil)
    model = build_model(GoalLineVecEnv(8), cfg, seed=0)
    before = policy_state(model)
    model.learn(STEPS)
    losses = model.last_losses
    assert {"train/policy_gradient_loss", "train/value_loss", "train/entropy_loss"} <= set(losses)
    if use_rnd:
        assert {"rnd/predictor_loss", "rnd/intrinsic_reward_mean", "train/value_loss_int"} <= set(losses)
    if use_sil:
        assert {"sil/policy_loss", "sil/value_loss", "sil/valid_samples", "sil/buffer_size"} <= set(losses)
        assert losses["sil/buffer_size"] > 0 and losses["sil/valid_samples"] > 0
    assert all(np.isfinite(v) for v in losses.values()), losses
    after = model.policy.state_dict()
    changed = [k for k in before if not k.startswith("rnd.") and not th.equal(before[k], after[k])]
    assert "action_net.weight" in changed and "value_net.weight" in changed


def test_full_algorithm_with_multidiscrete_actions():
    before = policy_state(build_model(GoalLineVecEnv(8, multi_discrete=True), tiny(), seed=0))
    model = train(tiny(), multi_discrete=True)
    losses = model.last_losses
    assert all(np.isfinite(v) for v in losses.values()), losses
    assert {"rnd/predictor_loss", "sil/policy_loss", "sil/value_loss"} <= set(losses)
    assert losses["sil/valid_samples"] > 0, "SIL must train on multi-discrete episodes too"
    after = model.policy.state_dict()
    assert not th.equal(before["action_net.weight"], after["action_net.weight"])
    # SIL stores one column per action dimension, each within its own range (MultiDiscrete([3, 2])), never a flat index
    buf = model.sil_buffer
    acts = buf.actions[: buf.size]
    assert acts.shape[1] == 2 and buf.size > 0
    assert set(np.unique(acts[:, 0])) <= {0, 1, 2} and set(np.unique(acts[:, 1])) <= {0, 1}
    assert len(np.unique(acts[:, 0])) > 1 and len(np.unique(acts[:, 1])) > 1, "both dimensions must be recorded"
    # the log-probability SIL imitates is the sum over the two dimensions' categorical log-probabilities
    obs = th.as_tensor(buf.observations[:64])
    a = th.as_tensor(acts[:64]).long()
    with th.no_grad():
        _, log_prob, _ = model.policy.evaluate_actions(obs, a)
        dims = model.policy.get_distribution(obs).distribution
        per_dim = sum(d.log_prob(a[:, j]) for j, d in enumerate(dims))
    th.testing.assert_close(log_prob, per_dim)


def test_switches_off_and_unit_reward_scale_is_exactly_sb3_ppo():
    cfg = tiny(rnd=False, sil=False, reward_scale=1.0)
    ours = train(cfg, seed=3)
    ref = PPO(
        "MlpPolicy",
        GoalLineVecEnv(8),
        learning_rate=cfg.learning_rate,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        ent_coef=cfg.ent_coef,
        vf_coef=cfg.vf_coef,
        max_grad_norm=cfg.max_grad_norm,
        policy_kwargs=dict(net_arch=dict(pi=[16, 16], vf=[16, 16])),
        seed=3,
        device="cpu",
    )
    ref.learn(STEPS)
    assert_same(policy_state(ours), policy_state(ref))


class _Recorder(BaseCallback):
    def __init__(self):
        super().__init__()
        self.steps = []

    def _on_step(self) -> bool:
        self.steps.append((self.locals["rewards"].copy(), self.locals["infos"]))
        return True


def test_rollout_scales_rewards_and_bootstraps_time_outs():
    cfg = tiny(rnd=False, sil=False)
    model = build_model(GoalLineVecEnv(8, size=30, max_steps=5), cfg, seed=0)  # many time-outs
    recorder, n_truncated = _Recorder(), 0
    _, callback = model._setup_learn(STEPS, recorder)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, cfg.n_steps)
    for t, (raw, infos) in enumerate(recorder.steps):
        expected = cfg.reward_scale * raw.astype(np.float32)
        for i, info in enumerate(infos):
            if info.get("TimeLimit.truncated"):
                n_truncated += 1
                with th.no_grad():
                    v = model.policy.predict_values(th.as_tensor(info["terminal_observation"][None]))
                expected[i] += cfg.gamma * v.item()
        np.testing.assert_allclose(model.rollout_buffer.rewards[t], expected, rtol=1e-5, atol=1e-7)
    assert n_truncated > 0


def torch_clip_and_step(model: PPORNDSIL) -> None:
    """What PPORNDSIL._clip_and_step replaces: torch's clip_grad_norm_ per group with gradients, optimizer.step()."""
    for group in model.policy.optimizer.param_groups:
        if any(p.grad is not None for p in group["params"]):
            th.nn.utils.clip_grad_norm_(group["params"], model.max_grad_norm)
    model.policy.optimizer.step()


@pytest.mark.parametrize(
    "overrides, env_kwargs",
    [({}, {}), ({"rnd_update_epochs": 1}, {}), ({}, {"multi_discrete": True})],
    ids=["rnd+sil", "predictor-in-epoch-1-only", "multidiscrete"],
)
def test_speed_ups_change_no_bit(monkeypatch, overrides, env_kwargs):
    """The flat clip-and-Adam step, foreach Adam, unchecked distributions and the RND targets embedded once per
    rollout train exactly as torch's defaults (clip_grad_norm_ and per-tensor Adam, checks on) and a target
    forward pass in every predictor minibatch."""
    fast = train(tiny(**overrides), seed=4, **env_kwargs)
    groups = fast.policy.optimizer.param_groups
    assert len(groups) == 2 and all(g["foreach"] for g in groups), "both groups (policy, RND predictor) use foreach"
    flat = fast._flat_adam._groups
    assert sorted(flat) == [0, 1], "both groups were stepped over flat buffers"
    for index, group in enumerate(groups):  # the parameters are views into their group's buffer
        assert all(p.untyped_storage().data_ptr() == flat[index].params.data_ptr() for p in group["params"])
    with th.no_grad():
        obs = th.as_tensor(fast.rollout_buffer.observations[:8])
        dist = fast.policy.get_distribution(obs).distribution
    assert not any(d._validate_args for d in (dist if isinstance(dist, list) else [dist]))
    monkeypatch.setattr(PPORNDSIL, "_use_foreach_adam", lambda self: None)
    monkeypatch.setattr(PPORNDSIL, "_clip_and_step", torch_clip_and_step)
    monkeypatch.setattr(
        ActorCriticRNDPolicy, "_get_action_dist_from_latent", ActorCriticPolicy._get_action_dist_from_latent
    )
    monkeypatch.setattr(RND, "predictor_loss", lambda self, obs, target: RND.prediction_error(self, obs).mean())
    default = train(tiny(**overrides), seed=4, **env_kwargs)
    assert not any(g["foreach"] for g in default.policy.optimizer.param_groups)
    assert_same(policy_state(fast), policy_state(default))
    assert_same(fast.policy.optimizer.state_dict()["state"], default.policy.optimizer.state_dict()["state"])
    assert_same(fast.sil_buffer.state_dict(), default.sil_buffer.state_dict())


def test_predictor_rows_are_the_masked_rows_of_the_minibatch():
    """The predictor gathers only its rows of each minibatch: the same values, in the same order, as masking all;
    their target embeddings, gathered from the rollout's, are the target net's on those rows, bit for bit."""
    model = train(tiny(), seed=2)
    buf, rnd = model.rollout_buffer, model.policy.rnd
    for data in buf.get(64):
        chosen = th.rand(len(data.indices)) < 0.25
        masked = th.as_tensor(buf.rnd_obs[data.indices])[chosen]
        obs, target = buf.rnd_rows(data.indices[chosen.numpy()])
        assert th.equal(obs, masked)
        assert th.equal(target, rnd.embed_target(masked))
        assert len(masked) > 0


def test_two_seeded_runs_are_identical():
    a, b = train(tiny(), seed=7), train(tiny(), seed=7)
    assert_same(policy_state(a), policy_state(b))
    assert_same(a.sil_buffer.state_dict(), b.sil_buffer.state_dict())


def test_save_load_restores_state_and_resumes_exactly(tmp_path):
    straight = train(tiny(), steps=2 * STEPS, seed=5)
    first = train(tiny(), steps=STEPS, seed=5)
    first.save(tmp_path / "ckpt")  # suffix added, like SB3
    assert not [p for p in os.listdir(tmp_path) if p != "ckpt.zip"], "temporary file left behind"
    loaded = PPORNDSIL.load(tmp_path / "ckpt.zip", env=first.env, force_reset=False)
    # Everything a resume needs came back.
    assert_same(policy_state(loaded), policy_state(first), "policy")
    assert_same(loaded.policy.optimizer.state_dict(), first.policy.optimizer.state_dict(), "optimizer")
    assert_same(loaded.sil_buffer.state_dict(), first.sil_buffer.state_dict(), "sil")
    assert_same(loaded._rnd_return_filter, first._rnd_return_filter, "rnd return filter")
    assert loaded.num_timesteps == first.num_timesteps and loaded.algo_config == first.algo_config
    loaded.learn(STEPS, reset_num_timesteps=False)
    assert_same(policy_state(loaded), policy_state(straight), "resumed vs straight")
    assert_same(loaded.policy.optimizer.state_dict(), straight.policy.optimizer.state_dict(), "optimizer")
    assert_same(loaded.sil_buffer.state_dict(), straight.sil_buffer.state_dict(), "sil")


def test_save_is_atomic_when_it_fails(tmp_path, monkeypatch):
    model = train(tiny(), steps=STEPS // 3)
    path = tmp_path / "model.zip"
    model.save(path)
    good = path.read_bytes()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        model.save(path)
    assert path.read_bytes() == good and os.listdir(tmp_path) == ["model.zip"]
    assert HARNESS_STATE_MEMBER in zipfile.ZipFile(path).namelist()


def test_plain_sb3_load_export_and_load_policy(tmp_path):
    model = train(tiny(), steps=STEPS // 3)
    model.save(tmp_path / "model.zip")
    obs = GoalLineVecEnv(8).reset()
    expected, _ = model.predict(obs, deterministic=True)

    plain = PPO.load(tmp_path / "model.zip", device="cpu")  # SB3 alone, harness importable
    np.testing.assert_array_equal(plain.predict(obs, deterministic=True)[0], expected)

    exported = export_policy(model, tmp_path / "policy.pt")
    assert exported.stat().st_size < (tmp_path / "model.zip").stat().st_size / 2
    shipped = ActorCriticPolicy.load(str(exported), device="cpu")  # no harness class involved
    assert type(shipped) is ActorCriticPolicy
    np.testing.assert_array_equal(shipped.predict(obs, deterministic=True)[0], expected)

    rng_before = th.get_rng_state(), np.random.get_state()[1].copy()
    for source in (exported, tmp_path / "model.zip"):
        np.testing.assert_array_equal(load_policy(source).predict(obs, deterministic=True)[0], expected)
    assert th.equal(th.get_rng_state(), rng_before[0]) and np.array_equal(np.random.get_state()[1], rng_before[1])


def test_losses_reach_tensorboard(tmp_path):
    event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    model = build_model(GoalLineVecEnv(8), tiny(), seed=0, tensorboard_log=str(tmp_path))
    model.learn(STEPS)
    (run,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    acc = event_accumulator.EventAccumulator(str(run))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    wanted = {
        "train/policy_gradient_loss",
        "train/value_loss",
        "train/value_loss_int",
        "rnd/predictor_loss",
        "rnd/intrinsic_reward_mean",
        "sil/policy_loss",
        "sil/value_loss",
        "sil/valid_samples",
        "sil/buffer_size",
    }
    assert wanted <= tags, wanted - tags
