"""PPO + random network distillation + self-imitation learning on stable-baselines3.

:class:`PPORNDSIL` subclasses SB3's ``PPO`` and overrides only what differs:

``collect_rollouts``
    Same loop as SB3 (callbacks see the raw env ``rewards``, ``dones``, ``infos``), but the
    buffer gets ``reward_scale * reward``; time-outs are bootstrapped with one batched
    critic call over the truncated envs only (SB3 calls it once per env); terminal
    observations are gathered only for the envs that finished. Once per rollout it then
    computes the RND bonus on the next observations and the intrinsic GAE, and hands the
    rollout arrays to the SIL replay (vectorised episode bookkeeping).
``train``
    Without RND: SB3's ``PPO.train`` unchanged. With RND: the same PPO loop plus the
    intrinsic value loss and the predictor loss on a random ``rnd_update_proportion`` of
    each minibatch, in the first ``rnd_update_epochs`` epochs (default: all); the frozen
    target's embeddings come from the rollout's bonus pass, not a forward pass per minibatch. With SIL:
    ``sil_updates_per_iteration`` prioritised SIL steps after the PPO epochs, through the
    policy's Adam (as in the reference PPO+SIL). The gradient clipping and Adam steps of both
    go through :class:`~harness.algos.flat_adam.FlatAdamStep`: torch's numbers, one kernel call
    per operation instead of one per parameter tensor.

With ``rnd = sil = False`` and ``reward_scale = 1`` it trains exactly like ``PPO``.

Losses and statistics go to SB3's logger (hence TensorBoard) under ``train/``, ``rnd/``
and ``sil/``, and the latest values are kept in :attr:`PPORNDSIL.last_losses`.

Saving and resuming
    :meth:`PPORNDSIL.save` writes SB3's zip (policy, which holds the RND networks and
    normalisers and the intrinsic value head; the policy optimiser, which also steps the
    RND predictor; counters; last observation; the per-env intrinsic-return filter) to a
    temporary file, appends ``harness_state.npz`` (the SIL replay including each env's
    unfinished episode, and the global torch/numpy random states) and moves it into place
    with ``os.replace``. :meth:`PPORNDSIL.load` restores all of it; continuing with the
    same env object, ``force_reset=False`` and ``learn(..., reset_num_timesteps=False)``
    reproduces training straight through bit for bit on CPU. Rebuilt, not restored: the
    rollout buffer (refilled every rollout), the logger, and, when the env is reset
    (SB3's default on load, or a new env count), the unfinished SIL episodes and (new env
    count only) the intrinsic-return filter. CUDA random states are not saved.
"""

from __future__ import annotations

import io
import os
import pathlib
import warnings
import zipfile
from collections import defaultdict
from typing import Any, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv
from torch import nn
from torch.nn import functional as F

from harness.algos.buffers import HarnessRolloutBuffer
from harness.algos.config import AlgoConfig
from harness.algos.flat_adam import FlatAdamStep
from harness.algos.numerics import FastTanh, RationalTanh
from harness.algos.policy import ActorCriticRNDPolicy
from harness.algos.sil import SILReplay, sil_losses
from harness.atomic import atomic_path
from harness.config import ConfigError

#: Name of the extra member that :meth:`PPORNDSIL.save` adds to SB3's zip.
HARNESS_STATE_MEMBER = "harness_state.npz"

_RND_CHUNK = 8192  # rows per RND forward pass over a rollout

ACTIVATION_FNS: dict[str, type[nn.Module]] = {
    "tanh": nn.Tanh,
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "leaky_relu": nn.LeakyReLU,
}


def activation_class(cfg: AlgoConfig) -> type[nn.Module]:
    """The hidden layers' activation module of ``cfg``: for tanh, :class:`FastTanh` under ``fast_tanh`` and
    :class:`RationalTanh` under ``rational_tanh``."""
    if cfg.activation == "tanh" and cfg.fast_tanh:
        return FastTanh
    if cfg.activation == "tanh" and cfg.rational_tanh:
        return RationalTanh
    return ACTIVATION_FNS[cfg.activation]


def policy_kwargs_from_config(cfg: AlgoConfig) -> dict[str, Any]:
    """``policy_kwargs`` of :class:`ActorCriticRNDPolicy` for ``cfg``."""
    kwargs: dict[str, Any] = dict(
        net_arch=dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch)), activation_fn=activation_class(cfg)
    )
    if cfg.fast_categorical:  # only then: the kwargs of torch's numbers stay those of the files saved before it
        kwargs.update(fast_categorical=True)
    if cfg.inverse_cdf_sampling:
        kwargs.update(inverse_cdf_sampling=True)
    if cfg.rnd:
        kwargs.update(
            rnd_net_arch=tuple(cfg.rnd_net_arch),
            rnd_output_dim=cfg.rnd_output_dim,
            rnd_learning_rate=cfg.rnd_learning_rate,
            rnd_obs_clip=cfg.rnd_obs_clip,
        )
    return kwargs


class PPORNDSIL(PPO):
    """PPO with optional RND exploration bonus and self-imitation learning (see module docstring).

    :param policy: :class:`ActorCriticRNDPolicy` or a subclass; a string (e.g. ``"MlpPolicy"``) means
        ``ActorCriticRNDPolicy``. Its architecture comes from ``algo_config``.
    :param env: a VecEnv (or gym env) with Discrete or MultiDiscrete actions.
    :param algo_config: all hyper-parameters; ``None`` means ``AlgoConfig()``.
    :param seed: seed of torch, numpy, the action space and the env's next reset.
    :param device: torch device; ``None`` means ``algo_config.device``.
    """

    policy: ActorCriticRNDPolicy
    rollout_buffer: HarnessRolloutBuffer

    def __init__(
        self,
        policy: type[ActorCriticRNDPolicy] | str = ActorCriticRNDPolicy,
        env: VecEnv | Any = None,
        algo_config: AlgoConfig | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str | None = None,
        _init_setup_model: bool = True,
    ):
        cfg = algo_config if algo_config is not None else AlgoConfig()
        cfg.validate()
        self.algo_config = cfg
        self.sil_buffer: SILReplay | None = None
        self.last_losses: dict[str, float] = {}
        self._rnd_return_filter: np.ndarray | None = None
        self._flat_adam: FlatAdamStep | None = None  # built at the first update (the optimiser comes with the policy)
        if isinstance(policy, str):  # "MlpPolicy" and friends: the one policy this algorithm has
            policy = ActorCriticRNDPolicy
        if not (isinstance(policy, type) and issubclass(policy, ActorCriticRNDPolicy)):
            raise TypeError(f"PPORNDSIL needs ActorCriticRNDPolicy or a subclass as policy, got {policy!r}")
        with warnings.catch_warnings():
            if not _init_setup_model:  # SB3's load path: settings come from the file, not from cfg
                warnings.simplefilter("ignore")
            super().__init__(
                policy,
                env,
                learning_rate=cfg.learning_rate,
                n_steps=cfg.n_steps,
                batch_size=cfg.batch_size,
                n_epochs=cfg.n_epochs,
                gamma=cfg.gamma,
                gae_lambda=cfg.gae_lambda,
                clip_range=cfg.clip_range,
                ent_coef=cfg.ent_coef,
                vf_coef=cfg.vf_coef,
                max_grad_norm=cfg.max_grad_norm,
                rollout_buffer_class=HarnessRolloutBuffer,
                policy_kwargs=policy_kwargs_from_config(cfg),
                tensorboard_log=tensorboard_log,
                verbose=verbose,
                seed=seed,
                device=device if device is not None else cfg.device,
                _init_setup_model=False,
            )
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        cfg = self.algo_config
        if not isinstance(self.action_space, (spaces.Discrete, spaces.MultiDiscrete)):
            raise TypeError(f"PPORNDSIL supports Discrete and MultiDiscrete actions, got {self.action_space}")
        if (cfg.rnd or cfg.sil) and not isinstance(self.observation_space, spaces.Box):
            raise TypeError(
                f"RND and SIL need a Box observation space, got {self.observation_space}; set rnd = sil = false"
            )
        obs_shape = self.observation_space.shape
        assert obs_shape is not None, f"observation space {self.observation_space} has no shape"
        obs_dim = int(np.prod(obs_shape))
        self.rollout_buffer_kwargs = {
            "with_rnd": cfg.rnd,
            "rnd_obs_dim": obs_dim if cfg.rnd else 0,
            "rnd_target_dim": cfg.rnd_output_dim if cfg.rnd else 0,
        }
        super()._setup_model()
        self.sil_buffer = None
        if cfg.sil:
            obs_space = self.observation_space
            assert isinstance(obs_space, spaces.Box)  # checked above
            self.sil_buffer = SILReplay(
                cfg.sil_buffer_size,
                obs_space.shape,
                self.rollout_buffer.action_dim,
                self.n_envs,
                cfg.gamma,
                cfg.sil_alpha,
                obs_space.dtype,
                self.rollout_buffer.actions.dtype,
            )
        if self._rnd_return_filter is None or len(self._rnd_return_filter) != self.n_envs:
            self._rnd_return_filter = np.zeros(self.n_envs, dtype=np.float64)
        self.last_losses = {}
        self._use_foreach_adam()

    def _use_foreach_adam(self) -> None:
        """Step the policy's Adam with torch's multi-tensor (``foreach``) kernels: the same numbers, bit for bit.

        On CPU torch defaults to one Python-level update per parameter tensor (~1 ms an optimiser
        step for this policy's 20 tensors); ``foreach`` runs the same element-wise formula as one
        call per operation (~0.75 ms). ``tests/test_algos.py`` trains with both and compares every bit.
        Called after building and after loading (a saved file carries its own groups' setting).
        """
        optimizer = self.policy.optimizer
        if isinstance(optimizer, th.optim.Adam):
            for group in optimizer.param_groups:
                group["foreach"] = True

    def _clip_and_step(self) -> None:
        """``clip_grad_norm_(group, max_grad_norm)`` for each optimiser group with gradients, then the Adam step.

        Through :class:`~harness.algos.flat_adam.FlatAdamStep`: torch's numbers with one call per
        operation instead of one per tensor (``tests/test_algos.py`` trains both ways).
        """
        if self._flat_adam is None or self._flat_adam.optimizer is not self.policy.optimizer:
            self._flat_adam = FlatAdamStep(self.policy.optimizer)
        self._flat_adam.clip_and_step(self.max_grad_norm)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "sil_buffer", "last_losses", "_flat_adam"]

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """SB3's schedule for every parameter group except the RND predictor's (fixed rate)."""
        lr = self.lr_schedule(self._current_progress_remaining)
        self.logger.record("train/learning_rate", lr)
        for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
            for group in optimizer.param_groups:
                if group.get("name") != "rnd":
                    group["lr"] = lr

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        """SB3's episode/success bookkeeping, looking only at the envs that finished this step.

        SB3 reads ``info["episode"]`` (written by ``Monitor`` at episode ends) and
        ``info["is_success"]`` at episode ends only, so the other envs' infos are skipped.
        """
        if dones is None:
            return super()._update_info_buffer(infos, dones)
        finished = np.flatnonzero(dones)
        super()._update_info_buffer([infos[i] for i in finished], np.ones(finished.size, dtype=bool))

    def _log(self, key: str, value: float) -> None:
        self.logger.record(key, value)
        self.last_losses[key] = float(value)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        env_reset = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if env_reset and self.sil_buffer is not None:
            self.sil_buffer.clear_pending()  # unfinished episodes do not survive an env reset
        rnd = self.policy.rnd
        if rnd is not None and not rnd.obs_stats_initialised and self.algo_config.rnd_obs_warmup_steps > 0:
            self._rnd_warmup()
        return result

    def _random_actions(self, n: int) -> np.ndarray:
        space = self.action_space
        if isinstance(space, spaces.Discrete):
            return space.start + np.random.randint(0, space.n, size=n)
        assert isinstance(space, spaces.MultiDiscrete)  # the only other kind _setup_model accepts
        return space.start + np.random.randint(0, space.nvec, size=(n, *space.nvec.shape))

    def _rnd_warmup(self) -> None:
        """Initialise RND's observation normaliser from uniformly random actions, then reset the env.

        These ``rnd_obs_warmup_steps * n_envs`` env steps are not counted in
        ``num_timesteps``, not shown to callbacks and not learned from.
        """
        assert self.env is not None and self.policy.rnd is not None
        seen = []
        for _ in range(self.algo_config.rnd_obs_warmup_steps):
            obs, _, _, _ = self.env.step(self._random_actions(self.env.num_envs))
            seen.append(np.asarray(obs))
        self.policy.rnd.update_obs_stats(np.concatenate(seen))
        self._last_obs = cast(np.ndarray, self.env.reset())  # arrays: a RolloutBuffer, see collect_rollouts
        self._last_episode_starts = np.ones((self.env.num_envs,), dtype=bool)

    # ------------------------------------------------------------------ rollouts
    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """SB3's rollout loop with reward scaling, batched time-out bootstrap and the RND/SIL extras."""
        assert isinstance(rollout_buffer, HarnessRolloutBuffer), "rollout_buffer_class is HarnessRolloutBuffer"
        # The buffer is a RolloutBuffer, not SB3's DictRolloutBuffer: observations are arrays.
        assert isinstance(self._last_obs, np.ndarray), "No previous observation was provided"
        assert self._last_episode_starts is not None  # set with _last_obs by _setup_learn
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        scale = np.float32(self.algo_config.reward_scale)
        with_rnd = self.policy.rnd is not None
        discrete = isinstance(self.action_space, spaces.Discrete)
        while n_steps < n_rollout_steps:
            with th.no_grad():
                obs_tensor = th.as_tensor(self._last_obs, device=self.device)  # obs_as_tensor of an array
                actions_t, values, values_int, log_probs = self.policy.forward_rollout(obs_tensor)
            actions = actions_t.cpu().numpy()
            step_obs, rewards, dones, infos = env.step(actions)
            new_obs = cast(np.ndarray, step_obs)  # arrays: see the buffer check above
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            if discrete:
                actions = actions.reshape(-1, 1)

            buffer_rewards = np.asarray(rewards, dtype=np.float32) * scale
            next_obs = new_obs
            finished = np.flatnonzero(dones)
            if finished.size:
                if with_rnd:
                    next_obs = np.array(new_obs, copy=True)
                truncated, terminal_obs = [], []
                for i in finished:
                    terminal = infos[i].get("terminal_observation")
                    if terminal is None:
                        continue
                    if with_rnd:
                        next_obs[i] = terminal
                    if infos[i].get("TimeLimit.truncated", False):
                        truncated.append(i)
                        terminal_obs.append(terminal)
                if truncated:  # a time limit is truncation: bootstrap with V(terminal obs)
                    with th.no_grad():
                        terminal_values = self.policy.predict_values(obs_as_tensor(np.stack(terminal_obs), self.device))
                    buffer_rewards[truncated] += self.gamma * terminal_values.cpu().numpy().reshape(-1)

            rollout_buffer.add_extras(dones, np.asarray(rewards) > 0, next_obs, values_int)
            rollout_buffer.add(
                self._last_obs,
                actions,
                buffer_rewards,
                self._last_episode_starts,
                values,
                log_probs,
            )
            self._last_obs = new_obs
            self._last_episode_starts = dones

        with th.no_grad():
            obs_tensor = th.as_tensor(new_obs, device=self.device)
            values = self.policy.predict_values(obs_tensor)
            values_int = self.policy.predict_values_int(obs_tensor) if with_rnd else None
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        if with_rnd:
            assert values_int is not None
            self._add_intrinsic_rewards(rollout_buffer, values_int)
        if self.sil_buffer is not None:
            stats = self.sil_buffer.add_rollout(
                rollout_buffer.observations,
                rollout_buffer.actions,
                rollout_buffer.rewards,
                rollout_buffer.positive,
                rollout_buffer.dones,
            )
            self._log("sil/episodes_stored", stats["episodes_stored"])
            self._log("sil/buffer_size", self.sil_buffer.size)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _add_intrinsic_rewards(self, buffer: HarnessRolloutBuffer, last_values_int: th.Tensor) -> None:
        """RND bonus on the rollout's next observations, normalised; then intrinsic GAE and combined advantage."""
        rnd, cfg = self.policy.rnd, self.algo_config
        assert rnd is not None
        n_steps, n_envs = buffer.buffer_size, buffer.n_envs
        flat = buffer.next_observations.reshape(n_steps * n_envs, -1)
        rnd.update_obs_stats(flat)
        with th.no_grad():
            norm_obs = rnd.normalize_obs(th.as_tensor(flat, device=self.device))
            # chunks keep the activations in cache: ~2.5x faster than one 100k-row pass on CPU
            chunks = th.split(norm_obs, _RND_CHUNK)
            targets = [rnd.embed_target(chunk) for chunk in chunks]
            raw_t = th.cat([rnd.prediction_error(chunk, target) for chunk, target in zip(chunks, targets)])
            raw = raw_t.cpu().numpy().reshape(n_steps, n_envs)
        buffer.rnd_target = th.cat(targets)  # time-major rows; the predictor's minibatches gather from it
        filtered = np.empty(raw.shape, dtype=np.float64)  # non-episodic discounted forward filter per env
        running = self._rnd_return_filter
        assert running is not None  # sized in _setup_model
        for t in range(n_steps):
            running = running * cfg.gamma_int + raw[t]
            filtered[t] = running
        self._rnd_return_filter = running
        rnd.update_return_stats(filtered)
        buffer.rewards_int[:] = raw / rnd.intrinsic_reward_std
        buffer.rnd_obs[:] = norm_obs.cpu().numpy().reshape(n_steps, n_envs, -1)
        buffer.compute_intrinsic_returns_and_advantage(last_values_int, cfg.gamma_int, cfg.ext_coef, cfg.int_coef)
        self._log("rnd/intrinsic_reward_mean", float(buffer.rewards_int.mean()))
        self._log("rnd/prediction_error_mean", float(raw.mean()))

    # ------------------------------------------------------------------ training
    def train(self) -> None:
        """PPO epochs (plus RND terms when enabled), then the SIL updates."""
        if self.policy.rnd is None:
            super().train()
        else:
            self._train_ppo_rnd()
        for key, value in self.logger.name_to_value.items():
            if key.startswith("train/"):
                self.last_losses[key] = float(value)
        if self.sil_buffer is not None:
            self._train_sil()

    def _train_ppo_rnd(self) -> None:
        """``PPO.train`` (clipped surrogate, no value clipping, no KL stop) + intrinsic value + predictor losses."""
        cfg, rnd = self.algo_config, self.policy.rnd
        assert rnd is not None
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        # SB3 declares clip_range as float | Schedule; PPO._setup_model turns it into a Schedule
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        logs: dict[str, list[float]] = defaultdict(list)
        predictor_epochs = cfg.rnd_update_epochs or self.n_epochs
        for epoch in range(self.n_epochs):
            train_predictor = epoch < predictor_epochs
            for data in self.rollout_buffer.get(self.batch_size):
                actions = (
                    data.actions.long().flatten() if isinstance(self.action_space, spaces.Discrete) else data.actions
                )
                values, values_int, log_prob, entropy = self.policy.evaluate_actions_int(data.observations, actions)
                advantages = data.advantages
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                ratio = th.exp(log_prob - data.old_log_prob)
                policy_loss = -th.min(
                    advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                ).mean()
                value_loss = F.mse_loss(data.returns, values.flatten())
                value_loss_int = F.mse_loss(data.returns_int, values_int.flatten())
                entropy_loss = -th.mean(entropy) if entropy is not None else th.mean(log_prob)
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * (value_loss + value_loss_int)
                if train_predictor:  # outside the first rnd_update_epochs: no draw, no predictor grads (Adam skips it)
                    chosen = th.rand(len(data.indices), device=self.device) < cfg.rnd_update_proportion
                    if bool(chosen.any()):
                        rows = data.indices[chosen.cpu().numpy()]
                        rnd_loss = rnd.predictor_loss(*self.rollout_buffer.rnd_rows(rows))
                        loss = loss + rnd_loss
                        logs["rnd"].append(rnd_loss.item())
                    else:
                        logs["rnd"].append(0.0)

                self.policy.optimizer.zero_grad()
                loss.backward()
                # clip_grad_norm_ of the actor-critic's and (when it trains) the predictor's gradients, then
                # optimizer.step(): torch's numbers, over flat buffers
                self._clip_and_step()
                with th.no_grad():
                    log_ratio = log_prob - data.old_log_prob
                    logs["approx_kl"].append(float(th.mean((th.exp(log_ratio) - 1) - log_ratio)))
                logs["policy_gradient_loss"].append(policy_loss.item())
                logs["value_loss"].append(value_loss.item())
                logs["value_loss_int"].append(value_loss_int.item())
                logs["entropy_loss"].append(entropy_loss.item())
                logs["clip_fraction"].append(float(th.mean((th.abs(ratio - 1) > clip_range).float())))
            self._n_updates += 1
        for key, values_list in logs.items():
            if key != "rnd":
                self.logger.record(f"train/{key}", float(np.mean(values_list)))
        self._log("rnd/predictor_loss", float(np.mean(logs["rnd"])))
        self.logger.record("train/loss", loss.item())
        self.logger.record(
            "train/explained_variance",
            float(explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())),
        )
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

    def _train_sil(self) -> None:
        """Prioritised self-imitation steps through the policy optimiser (after the PPO epochs)."""
        cfg, replay = self.algo_config, self.sil_buffer
        assert replay is not None
        if replay.size < cfg.sil_min_buffer_size or cfg.sil_updates_per_iteration == 0:
            self._log("sil/valid_samples", 0)
            return
        self.policy.set_training_mode(True)
        discrete = isinstance(self.action_space, spaces.Discrete)
        logs: dict[str, list[float]] = defaultdict(list)
        for _ in range(cfg.sil_updates_per_iteration):
            batch = replay.sample(min(cfg.sil_batch_size, replay.size), cfg.sil_beta)
            obs = obs_as_tensor(batch.observations, self.device)
            actions = th.as_tensor(batch.actions, device=self.device)
            actions = actions.long().flatten() if discrete else actions
            values, log_prob, _ = self.policy.evaluate_actions(obs, actions)
            out = sil_losses(
                values,
                log_prob,
                th.as_tensor(batch.returns, device=self.device),
                th.as_tensor(batch.weights, device=self.device),
                cfg.sil_clip,
                cfg.sil_max_nlogp,
                cfg.sil_w_value,
            )
            self.policy.optimizer.zero_grad()
            (cfg.sil_loss_coef * out.total).backward()
            self._clip_and_step()  # clip_grad_norm_(params) and step: the predictor has no gradient here
            replay.update_priorities(batch.indices, out.clipped_advantages.cpu().numpy())
            logs["policy_loss"].append(out.policy.item())
            logs["value_loss"].append(out.value.item())
            logs["valid_samples"].append(out.n_valid)
            logs["clipped_advantage_mean"].append(float(out.clipped_advantages.mean()))
        for key, values_list in logs.items():
            self._log(f"sil/{key}", float(np.mean(values_list)))

    # ------------------------------------------------------------------ persistence
    def _harness_state(self) -> dict[str, np.ndarray]:
        # numpy's stubs pick the legacy=False overload for a bare call; the default (legacy=True) is this tuple
        np_state = cast("tuple[str, np.ndarray, int, int, float]", np.random.get_state())
        state = {
            "format_version": np.array(1),
            "rng_torch": th.get_rng_state().numpy(),
            "rng_numpy_keys": np_state[1],
            "rng_numpy_pos": np.array(np_state[2]),
            "rng_numpy_has_gauss": np.array(np_state[3]),
            "rng_numpy_gauss": np.array(np_state[4]),
        }
        if self.sil_buffer is not None:
            state.update({f"sil_{k}": v for k, v in self.sil_buffer.state_dict().items()})
        return state

    def _restore_harness_state(self, state: dict[str, np.ndarray], restore_rng: bool) -> None:
        if self.sil_buffer is not None and "sil_capacity" in state:
            self.sil_buffer.load_state_dict({k[4:]: v for k, v in state.items() if k.startswith("sil_")})
        if restore_rng:
            th.set_rng_state(th.from_numpy(state["rng_torch"].copy()))
            np.random.set_state(
                (
                    "MT19937",
                    state["rng_numpy_keys"],
                    int(state["rng_numpy_pos"]),
                    int(state["rng_numpy_has_gauss"]),
                    float(state["rng_numpy_gauss"]),
                )
            )

    # override: SB3's save takes str | Path | BufferedIOBase (this one: paths only, written atomically)
    def save(self, path: str | os.PathLike, exclude: Any = None, include: Any = None) -> None:  # type: ignore[override]
        """Atomically write everything needed to resume (see module docstring); ``.zip`` is appended if no suffix."""
        path = pathlib.Path(path)
        if path.suffix == "":
            path = path.with_name(path.name + ".zip")
        with atomic_path(path, suffix=".tmp.zip") as tmp:  # ends in .zip so SB3 appends nothing
            super().save(tmp, exclude=exclude, include=include)
            blob = io.BytesIO()
            np.savez(blob, allow_pickle=True, **self._harness_state())  # allow_pickle: numpy's default
            with zipfile.ZipFile(tmp, "a") as archive:
                archive.writestr(HARNESS_STATE_MEMBER, blob.getvalue())

    @classmethod
    def load(  # type: ignore[override]  # paths only, and the extra restore_rng argument
        cls,
        path: str | os.PathLike,
        env: VecEnv | None = None,
        device: th.device | str = "cpu",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        restore_rng: bool = True,
        **kwargs: Any,
    ) -> "PPORNDSIL":
        """SB3's ``load`` plus the SIL replay and, with ``restore_rng``, the global torch/numpy random states.

        For an exact resume pass the same env object with ``force_reset=False``; with a
        reset (the default) unfinished SIL episodes are dropped at the next ``learn``.
        """
        model = super().load(
            pathlib.Path(path),
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            **kwargs,
        )
        p = pathlib.Path(path)
        if not p.exists() and pathlib.Path(f"{p}.zip").exists():
            p = pathlib.Path(f"{p}.zip")
        with zipfile.ZipFile(p) as archive:
            if HARNESS_STATE_MEMBER in archive.namelist():
                with np.load(io.BytesIO(archive.read(HARNESS_STATE_MEMBER)), allow_pickle=False) as npz:
                    model._restore_harness_state({k: npz[k] for k in npz.files}, restore_rng)
        model._use_foreach_adam()
        return model


def set_compute_threads(n: int) -> None:
    """Give torch's intra-op pool and numba's parallel env kernels ``n`` threads each (process-wide).

    One count for both. Without it a 1-thread trainer still stepped its env on every core numba
    found, and two such trainings side by side on 2 cores ran 6-9x slower than with one thread each
    (their spinning threads waited on each other). Results do not depend on numba's count: the
    parallel kernels equal the serial ones (``tests/test_env.py``).
    """
    import numba

    th.set_num_threads(n)
    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


def build_model(
    env: VecEnv, cfg: AlgoConfig, seed: int, tensorboard_log: str | None = None, verbose: int = 0
) -> PPORNDSIL:
    """Validate ``cfg`` against ``env``, set the compute threads (:func:`set_compute_threads`) and build the model."""
    cfg.validate()
    rollout = cfg.n_steps * getattr(env, "num_envs", 1)
    if cfg.batch_size > rollout:
        raise ConfigError(
            f"algo.batch_size={cfg.batch_size} exceeds the rollout size n_steps * n_envs = "
            f"{cfg.n_steps} * {getattr(env, 'num_envs', 1)} = {rollout}; "
            "lower batch_size or raise n_steps / the env count"
        )
    set_compute_threads(cfg.torch_threads)
    return PPORNDSIL(
        ActorCriticRNDPolicy, env, algo_config=cfg, seed=seed, tensorboard_log=tensorboard_log, verbose=verbose
    )
