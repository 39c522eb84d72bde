"""A batched SB3 ``VecEnv``: N aircraft stepped by one backend call and one numba kernel.

Semantics are those of N copies of :class:`~harness.envs.goal_env.UAVGoalEnv` inside
SB3's ``DummyVecEnv`` (tested in ``tests/test_env.py``):

* autoreset: when env i ends, ``infos[i]["terminal_observation"]`` holds its last
  observation, ``infos[i]["TimeLimit.truncated"]`` is True for a time limit, and the
  returned observation is the first of its next episode (SB3's autoreset mode);
* env i draws its missions (and, with ``[env.randomize]`` on, each episode's wind, turbulence
  and twin factors, after the mission) from its own generator seeded ``seed + i`` (SB3's
  convention), so it replays exactly what a single env seeded ``seed + i`` would fly.

Speed: building N info dicts every step would cost more than the physics, so
``infos[i]`` is a full dict (the single env's info keys plus the two above) only on the
step env i's episode ends; otherwise it is a shared, read-only empty mapping. Per-step
diagnostics of all envs are available as arrays on ``core`` (``active``, ``steps``,
``reason``, ...).
"""

from __future__ import annotations

import types
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

from harness.config import ConfigError
from harness.envs.actions import N_ACTIONS, decode_actions
from harness.envs.config import EnvConfig
from harness.envs.core import GoalCore
from harness.envs.goal_env import make_env_config
from harness.envs.missions import Mission, MissionSampler, UniformGoalSampler, as_sampler
from harness.envs.observation import observation_bounds

_EMPTY_INFO: types.MappingProxyType[str, Any] = types.MappingProxyType({})


def _bad_actions(a: np.ndarray | None, n: int, space: gym.Space) -> str:
    """Why an action batch is unusable (float, NaN, bool or object entries, or the wrong count)."""
    if a is None:
        return "step_wait() called without step_async(actions); call step(actions)"
    want = f"{n} integers 0..{N_ACTIONS - 1}" if space.shape == () else f"{n} rows of three integers 0..2"
    sample = np.ravel(a)[:4].tolist()
    return (
        f"actions {sample}{'...' if a.size > 4 else ''} (dtype {a.dtype}, {a.size} values) are not valid for "
        f"{space}; pass {want}, e.g. np.asarray(actions, dtype=np.int64) after rounding"
    )


class UAVGoalVecEnv(VecEnv):
    """N goal-conditioned UAV envs in one batch (see module docstring for the contract)."""

    def __init__(
        self,
        num_envs: int,
        mission: Mission | MissionSampler | list | None = None,
        config: EnvConfig | dict | None = None,
        *,
        seed: int | None = None,
        backend=None,
        **overrides: Any,
    ) -> None:
        self.config = make_env_config(config, **overrides)
        self.sampler = as_sampler(mission, self.config.world) if mission is not None else UniformGoalSampler()
        self.core = GoalCore(self.config, n=num_envs, backend=backend)
        low, high = observation_bounds(self.config.obs_mode)
        obs_space = gym.spaces.Box(low, high, dtype=np.float32)
        act_space = (
            gym.spaces.Discrete(N_ACTIONS)
            if self.config.action_mode == "discrete"
            else gym.spaces.MultiDiscrete([3, 3, 3])
        )
        self.render_mode = None
        super().__init__(num_envs, obs_space, act_space)
        self._seed = seed
        self._rngs: list[np.random.Generator] = []
        self._actions: np.ndarray | None = None
        self._act3 = np.zeros((num_envs, 3), np.int64)

    # -- SB3 VecEnv API ------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def set_sampler(self, sampler: MissionSampler) -> None:
        """Draw the missions of all *future* episodes from ``sampler`` (curriculum stages)."""
        self.sampler = sampler

    def set_max_episode_steps(self, steps: int) -> None:
        """Change the time limit (applies to running episodes too)."""
        self.core.set_max_episode_steps(steps)

    def rng_states(self) -> list[dict]:
        """Bit-generator states of the per-env mission generators (for checkpoints)."""
        return [dict(r.bit_generator.state) for r in self._rngs]  # a fresh dict each call; stubs say Mapping

    def set_rng_states(self, states: list[dict]) -> None:
        """Restore :meth:`rng_states`; the next :meth:`reset` continues these streams."""
        if len(states) != self.num_envs:
            raise ValueError(f"{len(states)} generator states for {self.num_envs} envs")
        self._rngs = [seeding.np_random(0)[0] for _ in states]
        for r, st in zip(self._rngs, states):
            r.bit_generator.state = st
        self._seed = None

    def reset(self) -> np.ndarray:
        """Start new episodes in all envs.

        After :meth:`seed` the generators restart from ``seed + i``; otherwise they continue
        their streams (or start unseeded on the first reset), as SB3's VecEnvs do.
        """
        seed = self._seed
        if seed is not None or not self._rngs:
            self._rngs = [seeding.np_random(None if seed is None else seed + i)[0] for i in range(self.num_envs)]
        self._seed = None  # like SB3: a seed applies to the next reset only
        idx = np.arange(self.num_envs)
        self.core.reset_indices(idx, [self.sampler.sample(r) for r in self._rngs], rngs=self._rngs)
        return self.core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        a = self._actions
        n = self.num_envs
        per_env = 1 if self.config.action_mode == "discrete" else 3
        if a is None or not np.issubdtype(a.dtype, np.integer) or a.size != n * per_env:
            raise ConfigError(_bad_actions(a, n, self.action_space))
        if self.config.action_mode == "discrete":
            a = a.reshape(n)
            if a.min() < 0 or a.max() >= N_ACTIONS:
                bad = a[(a < 0) | (a >= N_ACTIONS)][0]
                raise ConfigError(
                    f"action {int(bad)} is not in Discrete({N_ACTIONS}); pass integers 0..{N_ACTIONS - 1}"
                )
            decode_actions(a, out=self._act3)
        else:
            a = a.reshape(n, 3)
            if a.min() < 0 or a.max() > 2:
                raise ConfigError(f"actions {a.tolist()!r} are not in MultiDiscrete([3, 3, 3]); use 0, 1 or 2")
            self._act3[:] = a
        core = self.core
        core.step(self._act3)
        obs = core.obs.copy()
        rewards = core.reward.astype(np.float32)
        dones = core.terminated | core.truncated
        infos: list[Any] = [_EMPTY_INFO] * n
        done_idx = np.flatnonzero(dones)
        if len(done_idx):
            timeouts = (core.truncated[done_idx] & ~core.terminated[done_idx]).tolist()
            for i, info, timeout in zip(done_idx.tolist(), core.episode_infos(done_idx), timeouts):
                info["terminal_observation"] = obs[i].copy()
                info["TimeLimit.truncated"] = timeout
                infos[i] = info
            if not self._rngs:
                self._rngs = [seeding.np_random(None)[0] for _ in range(n)]
            rngs = [self._rngs[i] for i in done_idx]  # mission first, then (randomisation on) the episode's draws
            core.reset_indices(done_idx, [self.sampler.sample(r) for r in rngs], rngs=rngs)
            obs[done_idx] = core.obs[done_idx]
        return obs, rewards, dones, infos

    def close(self) -> None:
        self.core.backend.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        # one batched call serves every requested index (the batch shares its methods)
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)
