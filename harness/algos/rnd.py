"""Random network distillation (Burda et al., 2018) as one torch module.

A frozen, randomly initialised *target* MLP f and a trained *predictor* MLP f^ of the same
architecture embed the normalised observation; the exploration bonus is the prediction
error ``mean_k (f^(x)_k - f(x)_k)^2`` on the normalised **next** observation x.

Normalisation, as in the reference implementations:

- observations: running mean/variance over all observations seen (initialised from a
  random-action warm-up), ``x = clip((o - mean) / std, -obs_clip, obs_clip)``;
- intrinsic rewards: divided by the running std of a discounted forward filter of the
  intrinsic rewards, ``F_t = gamma_int * F_{t-1} + r_t`` per env, never reset at episode
  ends (the intrinsic stream is non-episodic). The filter state itself lives with the
  algorithm (it is per env), the statistics live here.

All statistics are registered buffers, so they travel in the policy's ``state_dict`` and
are saved and restored with it.
"""

from __future__ import annotations

import numpy as np
import torch as th
from torch import nn

_EPS = 1e-8


def rnd_mlp(input_dim: int, net_arch: tuple[int, ...], output_dim: int) -> nn.Sequential:
    """LeakyReLU MLP with orthogonal init (gain sqrt 2), as RND's target and predictor."""
    layers: list[nn.Module] = []
    last = input_dim
    for width in net_arch:
        layers += [nn.Linear(last, width), nn.LeakyReLU()]
        last = width
    layers.append(nn.Linear(last, output_dim))
    for m in layers:
        if isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight, gain=float(np.sqrt(2)))
            nn.init.zeros_(m.bias)
    return nn.Sequential(*layers)


def _merge_moments(mean: th.Tensor, var: th.Tensor, count: th.Tensor, x: np.ndarray) -> None:
    """In-place parallel (Chan et al.) update of running moments with batch ``x`` (rows = samples)."""
    x64 = np.asarray(x, dtype=np.float64)
    batch_count = x64.shape[0]
    if batch_count == 0:
        return
    batch_mean = th.as_tensor(np.asarray(x64.mean(axis=0)))
    batch_var = th.as_tensor(np.asarray(x64.var(axis=0)))
    delta = batch_mean - mean
    total = count + batch_count
    new_mean = mean + delta * batch_count / total
    m2 = var * count + batch_var * batch_count + delta**2 * count * batch_count / total
    mean.copy_(new_mean)
    var.copy_(m2 / total)
    count.copy_(total)


class RND(nn.Module):
    """Target/predictor pair plus observation and intrinsic-return normalisers.

    :param obs_dim: length of the flattened observation.
    :param net_arch: hidden widths of both MLPs.
    :param output_dim: embedding size.
    :param obs_clip: normalised observations are clipped to ``[-obs_clip, obs_clip]``.
    """

    # Buffers registered in __init__ (declared so that type checkers see tensors, not ``Tensor | Module``).
    obs_mean: th.Tensor
    obs_var: th.Tensor
    obs_count: th.Tensor
    ret_mean: th.Tensor
    ret_var: th.Tensor
    ret_count: th.Tensor

    def __init__(self, obs_dim: int, net_arch: tuple[int, ...], output_dim: int, obs_clip: float = 5.0):
        super().__init__()
        self.obs_clip = float(obs_clip)
        self.target = rnd_mlp(obs_dim, net_arch, output_dim)
        self.predictor = rnd_mlp(obs_dim, net_arch, output_dim)
        self.target.requires_grad_(False)
        # Running statistics (float64; the count starts at a tiny value, as in SB3/OpenAI).
        self.register_buffer("obs_mean", th.zeros(obs_dim, dtype=th.float64))
        self.register_buffer("obs_var", th.ones(obs_dim, dtype=th.float64))
        self.register_buffer("obs_count", th.tensor(1e-4, dtype=th.float64))
        self.register_buffer("ret_mean", th.zeros((), dtype=th.float64))
        self.register_buffer("ret_var", th.ones((), dtype=th.float64))
        self.register_buffer("ret_count", th.tensor(1e-4, dtype=th.float64))

    @property
    def obs_stats_initialised(self) -> bool:
        """True once any observation has entered the normaliser (warm-up or rollout)."""
        return bool(self.obs_count > 1.0)

    def update_obs_stats(self, obs: np.ndarray) -> None:
        """Add a batch of raw observations (first axis = samples) to the running mean/var."""
        _merge_moments(self.obs_mean, self.obs_var, self.obs_count, np.asarray(obs).reshape(len(obs), -1))

    def update_return_stats(self, filtered_returns: np.ndarray) -> None:
        """Add forward-filtered intrinsic returns (any shape) to the running return mean/var."""
        _merge_moments(self.ret_mean, self.ret_var, self.ret_count, np.asarray(filtered_returns).reshape(-1))

    @property
    def intrinsic_reward_std(self) -> float:
        """Running std of the forward-filtered intrinsic return; raw errors are divided by it."""
        return float(th.sqrt(self.ret_var + _EPS))

    def normalize_obs(self, obs: th.Tensor) -> th.Tensor:
        """Float32 ``clip((obs - mean) / std, -obs_clip, obs_clip)`` of a (N, ...) batch, flattened to (N, obs_dim)."""
        mean = self.obs_mean.to(th.float32)
        std = th.sqrt(self.obs_var + _EPS).to(th.float32)
        x = obs.reshape(obs.shape[0], -1).to(th.float32)
        return ((x - mean) / std).clamp_(-self.obs_clip, self.obs_clip)

    def embed_target(self, norm_obs: th.Tensor) -> th.Tensor:
        """The frozen target's embedding f(x), shape (N, output_dim), without gradient."""
        with th.no_grad():
            return self.target(norm_obs)

    def prediction_error(self, norm_obs: th.Tensor, target: th.Tensor | None = None) -> th.Tensor:
        """Per-sample mean squared error between predictor and target, shape (N,).

        :param target: ``embed_target(norm_obs)`` if already computed (the target never
            changes, so a rollout's embeddings serve all its PPO epochs); ``None`` computes it.
        """
        if target is None:
            target = self.embed_target(norm_obs)
        return (self.predictor(norm_obs) - target).pow(2).mean(dim=1)

    def predictor_loss(self, norm_obs: th.Tensor, target: th.Tensor | None = None) -> th.Tensor:
        """Mean prediction error of a batch: the predictor's loss (``target`` as in :meth:`prediction_error`)."""
        return self.prediction_error(norm_obs, target).mean()
