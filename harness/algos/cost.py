"""Multiply-accumulates of the linear layers per env step: plain PPO's work and what RND and SIL add.

``bench train --components`` measures what the method adds per env step in microseconds; this
counts it in arithmetic, from the config alone, so the two can be set side by side. Every figure
is the expected number of multiply-accumulates (MACs) of the networks' linear layers per env step
of training, ``in_features * out_features`` per layer and row:

- a forward pass of a row costs the layer's MACs once; its backward pass twice (the weight
  gradient, and the input gradient of every layer but a network's first, whose input is the
  observation and needs none);
- ``plain_ppo``: the rollout's forward pass of actor and critic (one row a step) and
  ``n_epochs`` forward and backward passes of both over every row (the same work in SB3's ``PPO``
  and in :class:`~harness.algos.ppo.PPORNDSIL` with RND and SIL off);
- ``intrinsic_value_head``: RND's second value head on the critic's latent, in the rollout and in
  every PPO epoch;
- ``rnd_bonus``: the target's and the predictor's forward pass over the rollout's next
  observations (one row a step);
- ``rnd_predictor``: the predictor's forward and backward pass over ``rnd_update_proportion`` of
  each minibatch in each of its epochs (``rnd_update_epochs``, 0 = all);
- ``sil``: ``sil_updates_per_iteration`` forward and backward passes of actor and critic over
  ``sil_batch_size`` rows per ``n_steps * n_envs`` env steps (the replay full, as in training).

Left out, since both sides have them or they are small: activations, the action distribution, the
optimiser steps, the critic's last-value pass and the time-out bootstraps. The ratio
``ceiling_vs_plain_ppo = plain_ppo / total`` is the trainer's speed relative to plain PPO if every
MAC cost the same time and nothing else did: the method's arithmetic alone caps it there.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium import spaces

from harness.algos.config import AlgoConfig


def _layer_sizes(n_in: int, hidden: tuple[int, ...], n_out: int) -> list[tuple[int, int]]:
    widths = [n_in, *hidden, n_out]
    return list(zip(widths[:-1], widths[1:]))


def _forward(layers: list[tuple[int, int]]) -> int:
    """MACs of one row's forward pass through ``layers`` ((in, out) pairs)."""
    return sum(i * o for i, o in layers)


def _forward_backward(layers: list[tuple[int, int]]) -> int:
    """MACs of one row's forward and backward pass: forward, weight gradients, and the input gradients of every
    layer but the first (its input is the observation)."""
    fwd = _forward(layers)
    return 3 * fwd - layers[0][0] * layers[0][1]


@dataclasses.dataclass(frozen=True)
class StepArithmetic:
    """Expected linear-layer MACs per env step of training, by part (see the module docstring)."""

    plain_ppo: float
    intrinsic_value_head: float
    rnd_bonus: float
    rnd_predictor: float
    sil: float

    @property
    def method(self) -> float:
        """What RND and SIL add to plain PPO's work."""
        return self.intrinsic_value_head + self.rnd_bonus + self.rnd_predictor + self.sil

    @property
    def total(self) -> float:
        return self.plain_ppo + self.method

    @property
    def ceiling_vs_plain_ppo(self) -> float:
        """``plain_ppo / total``: the trainer's steps/s over plain PPO's if only these MACs took time."""
        return self.plain_ppo / self.total

    def as_dict(self) -> dict[str, float]:
        """The parts, ``method``, ``total`` and ``ceiling_vs_plain_ppo``, for JSON."""
        out = dataclasses.asdict(self)
        out.update(method=self.method, total=self.total, ceiling_vs_plain_ppo=self.ceiling_vs_plain_ppo)
        return out


def step_arithmetic(cfg: AlgoConfig, obs_dim: int, n_logits: int, n_envs: int) -> StepArithmetic:
    """Linear-layer MACs per env step of training with ``cfg`` (module docstring).

    :param obs_dim: length of the flattened observation.
    :param n_logits: width of the action head (27 for this project's ``Discrete(27)`` actions).
    :param n_envs: envs stepped together (the rollout is ``n_steps * n_envs`` env steps).
    """
    for name, value in (("obs_dim", obs_dim), ("n_logits", n_logits), ("n_envs", n_envs)):
        if value < 1:
            raise ValueError(f"{name}={value} is not allowed: must be a positive integer")
    hidden = tuple(cfg.net_arch)
    actor = _layer_sizes(obs_dim, hidden, n_logits)
    critic = _layer_sizes(obs_dim, hidden, 1)
    actor_critic_fb = _forward_backward(actor) + _forward_backward(critic)
    plain = _forward(actor) + _forward(critic) + cfg.n_epochs * actor_critic_fb
    head = bool(cfg.rnd) * hidden[-1] * (1 + 3 * cfg.n_epochs)  # net_arch is never empty (AlgoConfig.validate)
    rnd_net = _layer_sizes(obs_dim, tuple(cfg.rnd_net_arch), cfg.rnd_output_dim)
    bonus = bool(cfg.rnd) * 2 * _forward(rnd_net)
    predictor_epochs = cfg.rnd_update_epochs or cfg.n_epochs
    predictor = bool(cfg.rnd) * cfg.rnd_update_proportion * predictor_epochs * _forward_backward(rnd_net)
    sil_rows_per_step = cfg.sil_updates_per_iteration * cfg.sil_batch_size / (cfg.n_steps * n_envs)
    sil = bool(cfg.sil) * sil_rows_per_step * actor_critic_fb
    return StepArithmetic(float(plain), float(head), float(bonus), float(predictor), float(sil))


def action_logits(space: spaces.Space) -> int:
    """Width of the action head for ``space``: ``n`` for ``Discrete``, ``sum(nvec)`` for ``MultiDiscrete``."""
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    if isinstance(space, spaces.MultiDiscrete):
        return int(np.sum(space.nvec))
    raise TypeError(f"PPORNDSIL supports Discrete and MultiDiscrete actions, got {space}")


def step_arithmetic_of_env(cfg: AlgoConfig, env: Any, n_envs: int | None = None) -> StepArithmetic:
    """:func:`step_arithmetic` for a (vector) env's observation and action spaces; ``n_envs`` defaults to its own."""
    obs_shape = env.observation_space.shape
    if obs_shape is None:
        raise TypeError(f"the observation space {env.observation_space} has no shape")
    n = n_envs if n_envs is not None else getattr(env, "num_envs", 1)
    return step_arithmetic(cfg, int(np.prod(obs_shape)), action_logits(env.action_space), n)
