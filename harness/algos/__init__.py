"""Learning algorithms: PPO with random network distillation and self-imitation learning.

Public API:

- :class:`AlgoConfig` (``harness.algos.config``): validated hyper-parameters.
- :func:`build_model` / :class:`PPORNDSIL` (``harness.algos.ppo``): the SB3 algorithm.
- :func:`export_policy` / :func:`load_policy` (``harness.algos.export``): ship a policy.
- Building blocks: :class:`RND`, :class:`SILReplay`, :func:`sil_losses`,
  :func:`discounted_returns`, :class:`ActorCriticRNDPolicy`, :class:`HarnessRolloutBuffer`.
"""

from harness.algos.buffers import HarnessRolloutBuffer
from harness.algos.config import ACTIVATIONS, AlgoConfig
from harness.algos.export import export_policy, load_policy
from harness.algos.policy import ActorCriticRNDPolicy
from harness.algos.ppo import PPORNDSIL, build_model, policy_kwargs_from_config, set_compute_threads
from harness.algos.rnd import RND
from harness.algos.sil import SILReplay, discounted_returns, sil_losses

__all__ = [
    "ACTIVATIONS",
    "ActorCriticRNDPolicy",
    "AlgoConfig",
    "HarnessRolloutBuffer",
    "PPORNDSIL",
    "RND",
    "SILReplay",
    "build_model",
    "set_compute_threads",
    "discounted_returns",
    "export_policy",
    "load_policy",
    "policy_kwargs_from_config",
    "sil_losses",
]
