"""Hyper-parameters of PPO + RND + SIL as one typed, validated, frozen dataclass.

Build from a TOML table with ``harness.config.from_mapping(AlgoConfig, table)``; that
checks types, rejects unknown keys and calls :meth:`AlgoConfig.validate`.

How the defaults were chosen for the UAV task (Discrete(27) actions, ~30-dim observations,
episodes of 100-1000 steps ending with +20 goal / -10 out of box / -5 fuel, -0.01 a step,
256-1024 batched envs on a 2-core CPU):

- ``reward_scale = 0.05`` maps the +20 goal reward to +1.0 (and -10 / -5 / -0.01 to
  -0.5 / -0.25 / -0.0005). Discounted returns then lie in about [-0.5, 1], so SIL's
  clipped advantage ``clip(R - V, 0, sil_clip=1)`` is only saturated where the critic
  thinks a state is doomed (V < 0), and extrinsic advantages have the same order of
  magnitude as RND's normalised intrinsic ones (RND itself clips extrinsic rewards to
  [-1, 1] per step). Unscaled (+20) returns would saturate the clip on every sample.
- ``gamma = 0.995``: an effective horizon of ~200 steps suits episodes of 100-1000 steps;
  a goal 300 steps away still carries 0.22 of its value, against a step-penalty sum of
  -0.1 at most.
- ``n_steps = 128``, ``batch_size = 4096``, ``n_epochs = 4``: 32k-131k transitions per
  rollout with 256-1024 envs; big minibatches and 4 epochs (as in RND/CleanRL) keep the
  update cheap enough for >= 20k env-steps/s on 2 cores with a 128x128 MLP.
- RND: CleanRL ``ppo_rnd_envpool`` values (update proportion 0.25, gamma_int 0.99,
  ext/int coefficients 2/1, learning rate 1e-4, observation clip 5); the networks are
  small (64x64 -> 64) because the input is a 30-dim vector, not an image. The predictor
  trains in every PPO epoch (``rnd_update_epochs = 0``) as there; ``curriculum/full_fast.toml``
  trains it in the first epoch only, which removes most of RND's cost in the update.
- SIL: reference PPO+SIL values (alpha 0.6, beta 0.1, w_value 0.01, clip 1, loss scale
  0.1, 10 updates per iteration, grad-norm clip shared with PPO at 0.5); buffer 1e5
  transitions (~100-1000 successful episodes), batch 512, ``max_nlogp = 5`` as in the
  discrete-action (A2C) reference.
- ``torch_threads = 1``: on the shared 2-core machine two intra-op threads were up to
  10x *slower* than one as soon as another process held a core (OpenMP threads wait
  for each other); one thread reached ~22-30k env-steps per CPU-second for the full
  algorithm with 256-1024 envs, leaving the second core to the env or other work.
  Try 2 on a dedicated machine.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from harness.config import ConfigError

#: Activation names accepted by :attr:`AlgoConfig.activation` (torch.nn class names).
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


#: Most ``torch_threads`` allowed: torch and numba start that many threads per process; the largest
#: machines have a few hundred cores, and a config made on one must still load on a small one.
MAX_TORCH_THREADS = 256


@dataclass(frozen=True)
class AlgoConfig:
    """PPO + RND + SIL hyper-parameters; every field has a unit or range in its comment."""

    # ---- PPO (stable-baselines3 names and meanings) ----
    learning_rate: float = 3e-4  #: Adam step size of actor and critics (constant), also used by SIL
    n_steps: int = 128  #: env steps per env per rollout (rollout = n_steps * n_envs transitions)
    batch_size: int = 4096  #: PPO minibatch size in transitions; must be <= n_steps * n_envs
    n_epochs: int = 4  #: passes of PPO over each rollout
    gamma: float = 0.995  #: discount of the extrinsic return (PPO critic and SIL Monte-Carlo returns)
    gae_lambda: float = 0.95  #: GAE lambda, for both the extrinsic and the intrinsic advantage
    clip_range: float = 0.2  #: PPO ratio clip epsilon
    ent_coef: float = 0.01  #: entropy bonus coefficient in the PPO loss
    vf_coef: float = 0.5  #: value-loss coefficient in the PPO loss (applies to both value heads)
    max_grad_norm: float = 0.5  #: global grad-norm clip of every update (PPO, SIL, RND predictor)
    net_arch: tuple[int, ...] = (128, 128)  #: hidden layer widths, used for both the policy and value MLPs
    activation: str = "tanh"  #: hidden activation of policy/value MLPs: one of ACTIVATIONS
    reward_scale: float = 0.05  #: factor on env rewards before the critic and SIL see them (+20 -> +1)
    # Faster CPU forms (``harness.algos.numerics``): the same functions within a few ulp (the sampler: the same
    # distribution), not bit-identical to torch's, so the same seed trains another run; off (torch's own) by default.
    #: the action distribution normalised by log-softmax (torch's ``z - logsumexp(z)`` can be slow for confident ones)
    fast_categorical: bool = False
    #: the tanh activation's forward by numpy: one thread, so it pays only where numpy's tanh beats torch's at the
    #: thread count in use (README, Performance: slower at 2 threads on an AVX2 host)
    fast_tanh: bool = False
    #: the tanh activation's forward by a vectorised rational approximation (Eigen's float tanh, within 5 ulp) on
    #: the calling thread; at most one of fast_tanh and rational_tanh
    rational_tanh: bool = False
    #: training rollouts draw their (Discrete) actions by the inverse CDF of one uniform a row instead of torch's
    #: multinomial (one exponential per action): the same distribution, another use of the random stream
    inverse_cdf_sampling: bool = False

    # ---- Random network distillation ----
    rnd: bool = True  #: add the RND exploration bonus (second, intrinsic value head)
    rnd_net_arch: tuple[int, ...] = (64, 64)  #: hidden widths of RND target and predictor MLPs
    rnd_output_dim: int = 64  #: embedding size of RND target/predictor outputs
    rnd_learning_rate: float = 1e-4  #: Adam step size of the RND predictor
    rnd_update_proportion: float = 0.25  #: fraction of each PPO minibatch the predictor trains on, (0, 1]
    rnd_update_epochs: int = 0  #: PPO epochs (the first k) in which the predictor trains; 0 = all n_epochs
    gamma_int: float = 0.99  #: discount of the (non-episodic) intrinsic return
    ext_coef: float = 2.0  #: weight of the extrinsic advantage in the combined advantage
    int_coef: float = 1.0  #: weight of the intrinsic advantage in the combined advantage
    rnd_obs_warmup_steps: int = 32  #: random-action vector-env steps that initialise the RND obs normaliser (0: none)
    rnd_obs_clip: float = 5.0  #: normalised RND inputs are clipped to [-rnd_obs_clip, rnd_obs_clip]

    # ---- Self-imitation learning ----
    sil: bool = True  #: add self-imitation updates after the PPO epochs
    sil_buffer_size: int = 100_000  #: SIL replay capacity in transitions (FIFO)
    sil_batch_size: int = 512  #: transitions per SIL update
    sil_updates_per_iteration: int = 10  #: SIL gradient steps after each PPO update
    sil_clip: float = 1.0  #: SIL advantage clip: policy weight is clip(R - V, 0, sil_clip), in scaled-reward units
    sil_w_value: float = 0.01  #: weight of the SIL value loss (beta of the paper)
    sil_alpha: float = 0.6  #: prioritisation exponent on clip(R - V, 0, sil_clip)
    sil_beta: float = 0.1  #: importance-weight exponent of prioritised sampling
    sil_max_nlogp: float = 5.0  #: cap on the value of -log pi(a|s) in the SIL policy loss (gradient kept)
    sil_loss_coef: float = 0.1  #: scale of the whole SIL loss
    sil_min_buffer_size: int = 256  #: SIL updates start once the replay holds this many transitions

    # ---- Runtime ----
    torch_threads: int = 1  #: torch intra-op threads and numba env-kernel threads (process-wide), set by build_model
    device: str = "cpu"  #: torch device: "cpu", "cuda", "cuda:N" or "auto"

    def validate(self) -> None:
        """Raise :class:`~harness.config.ConfigError` naming the first bad value and its fix."""

        def need(cond: bool, name: str, allowed: str, fix: str) -> None:
            if not cond:
                raise ConfigError(f"algo.{name}={getattr(self, name)!r} is not allowed: must be {allowed}; {fix}")

        for name in (
            "learning_rate",
            "rnd_learning_rate",
            "clip_range",
            "max_grad_norm",
            "reward_scale",
            "sil_clip",
            "rnd_obs_clip",
            "sil_max_nlogp",
        ):
            need(getattr(self, name) > 0, name, "> 0", f"set a positive {name}")
        for name in ("n_steps", "n_epochs", "rnd_output_dim", "sil_buffer_size", "sil_batch_size", "torch_threads"):
            need(getattr(self, name) >= 1, name, "an integer >= 1", f"set {name} to 1 or more")
        need(
            self.torch_threads <= MAX_TORCH_THREADS,
            "torch_threads",
            f"an integer in [1, {MAX_TORCH_THREADS}]",
            f"set it to at most this machine's {os.cpu_count() or 1} cores, e.g. 1 or 2 (more threads than cores "
            f"only slow training; a typo such as 100000 would exhaust memory in numba's thread pool)",
        )
        need(
            self.batch_size >= 2,
            "batch_size",
            "an integer >= 2",
            "use e.g. 4096 (advantages are normalised per minibatch)",
        )
        for name in ("gamma", "gamma_int"):
            need(0 < getattr(self, name) < 1, name, "in (0, 1)", "use e.g. 0.99")
        need(0 <= self.gae_lambda <= 1, "gae_lambda", "in [0, 1]", "use e.g. 0.95")
        for name in (
            "ent_coef",
            "vf_coef",
            "ext_coef",
            "int_coef",
            "sil_w_value",
            "sil_alpha",
            "sil_beta",
            "sil_loss_coef",
        ):
            need(getattr(self, name) >= 0, name, ">= 0", f"set {name} to 0 or a positive weight")
        need(self.sil_beta <= 1, "sil_beta", "in [0, 1]", "use e.g. 0.1")
        for name in ("fast_tanh", "rational_tanh"):
            need(
                not getattr(self, name) or self.activation == "tanh",
                name,
                f"false unless activation = 'tanh' (it is {self.activation!r})",
                f"set {name} = false or activation = 'tanh'",
            )
        need(
            not (self.fast_tanh and self.rational_tanh),
            "rational_tanh",
            "false while fast_tanh = true (one tanh form at a time)",
            "set fast_tanh = false or rational_tanh = false",
        )
        need(0 < self.rnd_update_proportion <= 1, "rnd_update_proportion", "in (0, 1]", "use e.g. 0.25")
        need(
            0 <= self.rnd_update_epochs <= self.n_epochs,
            "rnd_update_epochs",
            f"in [0, n_epochs={self.n_epochs}] (0 = every epoch)",
            "use 0, or e.g. 1 to train the predictor in the first epoch only",
        )
        need(self.rnd_obs_warmup_steps >= 0, "rnd_obs_warmup_steps", ">= 0", "use 0 to skip the warm-up")
        need(
            self.sil_updates_per_iteration >= 0, "sil_updates_per_iteration", ">= 0", "use 0 to store but never replay"
        )
        need(
            1 <= self.sil_min_buffer_size <= self.sil_buffer_size,
            "sil_min_buffer_size",
            f"in [1, sil_buffer_size={self.sil_buffer_size}]",
            "lower it or raise sil_buffer_size",
        )
        for name in ("net_arch", "rnd_net_arch"):
            arch = getattr(self, name)
            need(
                len(arch) >= 1 and all(isinstance(w, int) and w >= 1 for w in arch),
                name,
                "a non-empty list of positive layer widths",
                "write e.g. [128, 128]",
            )
        need(self.activation in ACTIVATIONS, "activation", f"one of {list(ACTIVATIONS)}", "pick one of those names")
        need(
            self.device == "auto" or self.device.split(":")[0] in ("cpu", "cuda", "mps"),
            "device",
            '"cpu", "cuda", "cuda:N", "mps" or "auto"',
            'use "cpu" for MLP policies',
        )
