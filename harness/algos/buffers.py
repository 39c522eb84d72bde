"""SB3 rollout buffer with the extra arrays RND and SIL need.

Beyond SB3's arrays (whose meaning is unchanged: ``rewards`` holds the *scaled* extrinsic
reward plus ``gamma * V(terminal obs)`` at time-outs, ``advantages`` the advantage PPO
optimises), it stores per step and env:

- ``dones``: step t ended its episode; ``positive``: the env reward of step t was > 0
  (both for SIL's episode bookkeeping);
- with RND: ``next_observations`` (terminal observation where the episode ended),
  ``values_int``, ``rewards_int`` (normalised bonus), ``returns_int``, and ``rnd_obs``
  (normalised next observations the predictor trains on).

:meth:`compute_intrinsic_returns_and_advantage` runs a non-episodic GAE on the intrinsic
stream and replaces ``advantages`` by ``ext_coef * A_ext + int_coef * A_int``.
"""

from __future__ import annotations

from typing import Generator, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class RNDRolloutBufferSamples(NamedTuple):
    """SB3's ``RolloutBufferSamples`` fields plus the intrinsic values and the minibatch's row indices.

    The RND inputs are not gathered here: the predictor trains on a random part of each
    minibatch (``rnd_update_proportion``), and :meth:`HarnessRolloutBuffer.rnd_rows`
    gathers only those rows (the same values as gathering all and masking, a quarter of the copying).
    """

    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    old_values_int: th.Tensor
    returns_int: th.Tensor
    indices: np.ndarray  #: rows of the flattened rollout in this minibatch, in its order


class HarnessRolloutBuffer(RolloutBuffer):
    """RolloutBuffer plus SIL bookkeeping arrays and, with ``with_rnd``, the intrinsic stream."""

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
        with_rnd: bool = False,
        rnd_obs_dim: int = 0,
        rnd_target_dim: int = 0,
    ):
        self.with_rnd = with_rnd
        self.rnd_obs_dim = rnd_obs_dim
        self.rnd_target_dim = rnd_target_dim
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)

    def reset(self) -> None:
        super().reset()
        shape = (self.buffer_size, self.n_envs)
        self.dones = np.zeros(shape, dtype=bool)
        self.positive = np.zeros(shape, dtype=bool)
        if self.with_rnd:
            self.next_observations = np.zeros((*shape, *self.obs_shape), dtype=self.observation_space.dtype)
            self.values_int = np.zeros(shape, dtype=np.float32)
            self.rewards_int = np.zeros(shape, dtype=np.float32)
            self.returns_int = np.zeros(shape, dtype=np.float32)
            self.rnd_obs = np.zeros((*shape, self.rnd_obs_dim), dtype=np.float32)
            #: RND target embeddings of ``rnd_obs``, (buffer_size * n_envs, rnd_target_dim) in time-major
            #: rows (t * n_envs + e; not flattened env-major as the arrays above), set by the algorithm
            self.rnd_target = th.zeros((0, self.rnd_target_dim), device=self.device)

    def add_extras(
        self,
        dones: np.ndarray,
        positive: np.ndarray,
        next_observations: np.ndarray | None = None,
        values_int: th.Tensor | None = None,
    ) -> None:
        """Store this step's extra arrays; call right *before* :meth:`add` (same ``pos``)."""
        self.dones[self.pos] = dones
        self.positive[self.pos] = positive
        if self.with_rnd:
            if values_int is None:
                raise ValueError("add_extras: values_int is required when the buffer holds RND extras")
            self.next_observations[self.pos] = next_observations
            self.values_int[self.pos] = values_int.cpu().numpy().reshape(-1)

    def compute_intrinsic_returns_and_advantage(
        self, last_values_int: th.Tensor, gamma_int: float, ext_coef: float, int_coef: float
    ) -> None:
        """Non-episodic GAE(lambda) of ``rewards_int``; then ``advantages = ext_coef*A_ext + int_coef*A_int``.

        Call after SB3's :meth:`compute_returns_and_advantage` (which leaves A_ext in
        ``advantages`` and the extrinsic value targets in ``returns``).
        """
        next_values = last_values_int.cpu().numpy().reshape(-1)
        adv_int = np.zeros_like(self.rewards_int)
        last = np.zeros(self.n_envs, dtype=np.float32)
        for step in reversed(range(self.buffer_size)):
            delta = self.rewards_int[step] + gamma_int * next_values - self.values_int[step]
            last = delta + gamma_int * self.gae_lambda * last
            adv_int[step] = last
            next_values = self.values_int[step]
        self.returns_int = adv_int + self.values_int
        self.advantages = (ext_coef * self.advantages + int_coef * adv_int).astype(np.float32)

    def get(self, batch_size: int | None = None) -> Generator:
        if self.with_rnd and not self.generator_ready:
            for name in ("values_int", "returns_int", "rnd_obs"):
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
        yield from super().get(batch_size)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None):
        """SB3's minibatch (plus the RND extras), each array copied once, not twice.

        Fancy indexing already makes fresh arrays, so they become tensors without SB3's second
        copy (``th.tensor``); the values are SB3's exactly. ``env`` (VecNormalize) is unused, as in SB3.
        """
        data = [
            self.observations[batch_inds],
            self.actions[batch_inds].astype(np.float32, copy=False),  # SB3's cast (a no-op for its float32 actions)
            self.values[batch_inds].reshape(-1),
            self.log_probs[batch_inds].reshape(-1),
            self.advantages[batch_inds].reshape(-1),
            self.returns[batch_inds].reshape(-1),
        ]
        if not self.with_rnd:
            return RolloutBufferSamples(*(th.as_tensor(a, device=self.device) for a in data))
        data += [self.values_int[batch_inds].reshape(-1), self.returns_int[batch_inds].reshape(-1)]
        obs, actions, values, log_prob, advantages, returns, values_int, returns_int = (
            th.as_tensor(a, device=self.device) for a in data
        )
        return RNDRolloutBufferSamples(
            obs, actions, values, log_prob, advantages, returns, values_int, returns_int, batch_inds
        )

    def rnd_rows(self, rows: np.ndarray) -> tuple[th.Tensor, th.Tensor]:
        """Normalised next observations of flattened rollout ``rows`` and their target embeddings (in :meth:`get`).

        The frozen target's embeddings were computed once for the rollout (its RND bonus);
        gathering them gives the values the target net computes on the gathered rows
        (``tests/test_algos.py``), without a forward pass per minibatch.
        """
        obs = th.as_tensor(self.rnd_obs[rows], device=self.device)
        env, step = np.divmod(rows, self.buffer_size)  # flattened env-major row = env * buffer_size + step
        return obs, self.rnd_target[th.as_tensor(step * self.n_envs + env, device=self.device)]
