"""Actor-critic policy with an optional intrinsic value head and RND networks.

:class:`ActorCriticRNDPolicy` is SB3's ``ActorCriticPolicy`` plus, when ``rnd_net_arch`` is
given,

- ``value_net_int``: a second linear value head on the critic's latent (intrinsic value);
- ``rnd``: the :class:`~harness.algos.rnd.RND` target/predictor pair and normalisers;
- a second optimiser parameter group (``name="rnd"``) holding the predictor, with its own
  learning rate; the frozen target is in no group.

Everything therefore lives in ``policy.state_dict()`` and ``policy.optimizer``, the two
objects SB3 saves, so ``stable_baselines3.PPO.load`` can read a :class:`PPORNDSIL` file.
Without ``rnd_net_arch`` it builds exactly what ``ActorCriticPolicy`` builds (same
parameters, same random draws).
"""

from __future__ import annotations

from functools import partial
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    Distribution,
    MultiCategoricalDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.type_aliases import Schedule
from torch import nn
from torch.distributions import Distribution as TorchDistribution

from harness.algos.numerics import FastCategorical, sample_inverse_cdf
from harness.algos.rnd import RND


class ActorCriticRNDPolicy(ActorCriticPolicy):
    """ActorCriticPolicy with an optional intrinsic value head and RND module.

    :param rnd_net_arch: hidden widths of RND target/predictor; ``None`` disables RND.
    :param rnd_output_dim: RND embedding size.
    :param rnd_learning_rate: Adam step size of the predictor (fixed, not scheduled).
    :param rnd_obs_clip: clip of the normalised RND inputs.
    :param fast_categorical: categorical action distributions as
        :class:`~harness.algos.numerics.FastCategorical` (log-softmax normalisation).
    :param inverse_cdf_sampling: :meth:`forward_rollout` draws ``Discrete`` actions by
        :func:`~harness.algos.numerics.sample_inverse_cdf` (``predict`` keeps SB3's sampling).
    Other arguments: see ``ActorCriticPolicy``.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        *args: Any,
        rnd_net_arch: tuple[int, ...] | None = None,
        rnd_output_dim: int = 64,
        rnd_learning_rate: float = 1e-4,
        rnd_obs_clip: float = 5.0,
        fast_categorical: bool = False,
        inverse_cdf_sampling: bool = False,
        **kwargs: Any,
    ):
        self.fast_categorical = bool(fast_categorical)
        self.inverse_cdf_sampling = bool(inverse_cdf_sampling)
        self.rnd_net_arch = tuple(rnd_net_arch) if rnd_net_arch is not None else None
        self.rnd_output_dim = rnd_output_dim
        self.rnd_learning_rate = rnd_learning_rate
        self.rnd_obs_clip = rnd_obs_clip
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        self.rnd: RND | None = None
        self.value_net_int: nn.Linear | None = None
        if self.rnd_net_arch is None:
            return
        if not isinstance(self.observation_space, spaces.Box):
            raise TypeError(f"RND needs a Box observation space, got {self.observation_space}; set rnd = false")
        self.value_net_int = nn.Linear(self.mlp_extractor.latent_dim_vf, 1)
        if self.ortho_init:
            self.value_net_int.apply(partial(self.init_weights, gain=1))
        self.rnd = RND(
            get_flattened_obs_dim(self.observation_space), self.rnd_net_arch, self.rnd_output_dim, self.rnd_obs_clip
        )
        groups: list[dict[str, Any]] = [
            {"params": self.actor_critic_parameters()},
            {"params": list(self.rnd.predictor.parameters()), "lr": self.rnd_learning_rate, "name": "rnd"},
        ]
        # SB3 types optimizer_class as type[Optimizer], whose __init__ takes no lr; every torch optimiser does
        self.optimizer = self.optimizer_class(groups, lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> Distribution:
        """SB3's action distribution, built without torch's argument checks: the same numbers, less time.

        With checks (torch's default), every distribution built and every ``log_prob`` tests its
        logits for NaN and the actions for being in range, over the whole batch: ~0.8 ms of a
        4096-row PPO minibatch's ~15 ms on one thread (27 actions). Unchecked, a NaN policy still
        fails loudly when it samples (``torch.multinomial`` raises). Only the distribution objects
        built here are affected; torch's global default is restored at once.
        """
        if self.fast_categorical and isinstance(
            self.action_dist, (CategoricalDistribution, MultiCategoricalDistribution)
        ):
            return self._fast_categorical(self.action_net(latent_pi))
        checked = TorchDistribution._validate_args
        TorchDistribution.set_default_validate_args(False)  # the checks in the constructors
        try:
            dist = super()._get_action_dist_from_latent(latent_pi)
        finally:
            TorchDistribution.set_default_validate_args(checked)
        inner = getattr(dist, "distribution", None)  # Categorical, or a list of them (MultiCategorical)
        for d in inner if isinstance(inner, list) else [inner]:
            if isinstance(d, TorchDistribution):
                d._validate_args = False  # the checks in log_prob and entropy
        return dist

    def _fast_categorical(self, logits: th.Tensor) -> Distribution:
        """SB3's (multi-)categorical distribution object holding :class:`FastCategorical` s of ``logits``."""
        dist = self.action_dist
        if isinstance(dist, MultiCategoricalDistribution):
            dist.distribution = [FastCategorical(z) for z in th.split(logits, list(dist.action_dims), dim=1)]
        else:
            assert isinstance(dist, CategoricalDistribution)
            dist.distribution = FastCategorical(logits)
        return dist

    def actor_critic_parameters(self) -> list[nn.Parameter]:
        """Parameters of the actor, the critics and the features extractor (not RND's)."""
        return [p for name, p in self.named_parameters() if not name.startswith("rnd.")]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            rnd_net_arch=self.rnd_net_arch,
            rnd_output_dim=self.rnd_output_dim,
            rnd_learning_rate=self.rnd_learning_rate,
            rnd_obs_clip=self.rnd_obs_clip,
        )
        if self.fast_categorical:  # only then, as policy_kwargs_from_config
            data.update(fast_categorical=True)
        if self.inverse_cdf_sampling:
            data.update(inverse_cdf_sampling=True)
        return data

    def _latents(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        features = self.extract_features(obs)
        if self.share_features_extractor:
            return self.mlp_extractor(features)
        pi_features, vf_features = features
        return self.mlp_extractor.forward_actor(pi_features), self.mlp_extractor.forward_critic(vf_features)

    def forward_rollout(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None, th.Tensor]:
        """Sampled actions, extrinsic values, intrinsic values (None without RND), log-probs.

        Without RND and ``inverse_cdf_sampling`` this is exactly ``forward`` (same random draws).
        """
        inverse_cdf = self.inverse_cdf_sampling and isinstance(self.action_dist, CategoricalDistribution)
        if self.value_net_int is None and not inverse_cdf:
            actions, values, log_prob = self.forward(obs)
            return actions, values, None, log_prob
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._get_action_dist_from_latent(latent_pi)
        if inverse_cdf:
            assert isinstance(distribution, CategoricalDistribution)  # as self.action_dist
            actions = sample_inverse_cdf(distribution.distribution.probs)
        else:
            actions = distribution.get_actions()
        log_prob = distribution.log_prob(actions)
        # as SB3's forward: gymnasium types Space.shape as Optional; Discrete/MultiDiscrete have one
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        values_int = self.value_net_int(latent_vf) if self.value_net_int is not None else None
        return actions, self.value_net(latent_vf), values_int, log_prob

    def evaluate_actions_int(
        self, obs: th.Tensor, actions: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor | None]:
        """Like ``evaluate_actions`` but also returns the intrinsic values: (v_ext, v_int, log_prob, entropy)."""
        assert self.value_net_int is not None, "evaluate_actions_int needs rnd_net_arch"
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._get_action_dist_from_latent(latent_pi)
        return (
            self.value_net(latent_vf),
            self.value_net_int(latent_vf),
            distribution.log_prob(actions),
            distribution.entropy(),
        )

    def predict_values_int(self, obs: th.Tensor) -> th.Tensor:
        """Intrinsic value estimates, shape (N, 1)."""
        assert self.value_net_int is not None, "predict_values_int needs rnd_net_arch"
        features = BasePolicy.extract_features(self, obs, self.vf_features_extractor)
        return self.value_net_int(self.mlp_extractor.forward_critic(features))
