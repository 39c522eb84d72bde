"""Linear-layer arithmetic per env step (``harness.algos.cost``): a hand count and the real networks' layers."""

from __future__ import annotations

import dataclasses

import pytest
from torch import nn

from harness.algos import AlgoConfig, build_model
from harness.algos.cost import step_arithmetic, step_arithmetic_of_env

# obs 3 -> hidden 4 -> actions 2 / value 1; RND 3 -> 5 -> 6; 2 epochs of a 2-step x 4-env rollout
TINY = AlgoConfig(
    net_arch=(4,),
    rnd_net_arch=(5,),
    rnd_output_dim=6,
    n_epochs=2,
    n_steps=2,
    batch_size=8,
    rnd_update_proportion=0.5,
    rnd_update_epochs=1,
    sil_batch_size=8,
    sil_updates_per_iteration=3,
)


def test_step_arithmetic_matches_a_hand_count():
    got = step_arithmetic(TINY, obs_dim=3, n_logits=2, n_envs=4)
    # actor (3x4, 4x2): forward 20; forward + weight grads 40 + input grads of the second layer only 8 -> 48
    # critic (3x4, 4x1): forward 16; backward 16 + 4 -> 36
    assert got.plain_ppo == (20 + 16) + 2 * (48 + 36)  # the rollout's forward + 2 epochs of both nets: 204
    assert got.intrinsic_value_head == 4 * (1 + 3 * 2)  # 4 -> 1 in the rollout, forward + 2 grads in 2 epochs
    assert got.rnd_bonus == 2 * (15 + 30)  # target and predictor forward
    assert got.rnd_predictor == 0.5 * 1 * (2 * 45 + 30)  # half a minibatch, first epoch only
    assert got.sil == (3 * 8 / (2 * 4)) * (48 + 36)  # 24 SIL rows per 8 env steps
    assert got.method == 28 + 90 + 60 + 252
    assert got.ceiling_vs_plain_ppo == pytest.approx(204 / 634)
    assert got.as_dict()["total"] == 634


def test_step_arithmetic_without_rnd_or_sil_is_plain_ppo():
    got = step_arithmetic(dataclasses.replace(TINY, rnd=False, sil=False), obs_dim=3, n_logits=2, n_envs=4)
    assert got.method == 0 and got.ceiling_vs_plain_ppo == 1.0 and got.plain_ppo == 204
    assert step_arithmetic(dataclasses.replace(TINY, rnd_update_epochs=0), 3, 2, 4).rnd_predictor == 0.5 * 2 * 120
    with pytest.raises(ValueError, match="n_envs=0"):
        step_arithmetic(TINY, obs_dim=3, n_logits=2, n_envs=0)


def test_step_arithmetic_counts_the_layers_the_trainer_builds():
    """The count's model of the networks (separate actor and critic, their heads, RND's pair) is the trainer's."""
    from tests.toy_envs import GoalLineVecEnv

    env = GoalLineVecEnv(4, obs_dim=5, n_actions=27)
    cfg = AlgoConfig(net_arch=(8, 6), rnd_net_arch=(5, 7), rnd_output_dim=3, n_steps=4, batch_size=16, torch_threads=1)
    model = build_model(env, cfg, seed=0)
    policy = model.policy

    def macs(module: nn.Module) -> int:
        return sum(m.in_features * m.out_features for m in module.modules() if isinstance(m, nn.Linear))

    assert policy.rnd is not None and policy.value_net_int is not None
    rollout_forward = macs(policy.mlp_extractor) + macs(policy.action_net) + macs(policy.value_net)
    got = step_arithmetic_of_env(cfg, env)
    multi = step_arithmetic_of_env(cfg, GoalLineVecEnv(4, obs_dim=5, multi_discrete=True))
    # 3 + 2 logits instead of 27: the 6 -> n head's forward in the rollout and forward + 2 grads in each epoch
    assert got.plain_ppo - multi.plain_ppo == 6 * (27 - 5) * (1 + 3 * cfg.n_epochs)
    first = [policy.mlp_extractor.policy_net[0], policy.mlp_extractor.value_net[0]]
    no_input_grad = sum(m.in_features * m.out_features for m in first)
    assert got.plain_ppo == rollout_forward + cfg.n_epochs * (3 * rollout_forward - no_input_grad)
    assert got.intrinsic_value_head == macs(policy.value_net_int) * (1 + 3 * cfg.n_epochs)
    assert got.rnd_bonus == macs(policy.rnd.target) + macs(policy.rnd.predictor)
    env.close()
