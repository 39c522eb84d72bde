"""Tiny batched goal-reaching VecEnv for the algorithm tests (no UAV code involved).

GoalLineVecEnv
    Description: n agents on a line of ``size`` cells, each with a goal cell; one numpy
    step moves all of them (no per-env Python loop except for the ``infos`` of the envs
    that finish, as a batched UAV env would do).
    Action Space: ``Discrete(n_actions)``, move ``a % 3 - 1`` cells; or, with
    ``multi_discrete``, ``MultiDiscrete([3, 2])``: move ``(a0 - 1) * (1 + a1)`` cells.
    Observation Space: Box(-1, 1, (obs_dim,)), float32: index 0 position / size,
    1 goal / size, 2 (goal - position) / size, 3 step / max_steps, then
    ``sin(k * position)`` padding up to ``obs_dim``.
    Rewards: -0.01 each step, +20 on reaching the goal, -10 on leaving the line (the UAV
    task's +20 / -10 / -0.01 structure).
    Starting State: position uniform in [1, size - 2], goal uniform among the other cells.
    Episode End: terminated at the goal or off the line; truncated after ``max_steps``
    (``infos[i]["TimeLimit.truncated"]``); auto-reset with
    ``infos[i]["terminal_observation"]`` as in SB3.
    Arguments: n_envs, size, max_steps, obs_dim, n_actions, multi_discrete.
    Seeding: SB3 convention, ``seed(s)`` applies at the next ``reset()``; auto-resets
    continue the env's own generator.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv


class GoalLineVecEnv(VecEnv):
    """Batched sparse-reward goal reaching on a line (see module docstring)."""

    def __init__(
        self,
        n_envs: int = 8,
        size: int = 6,
        max_steps: int = 20,
        obs_dim: int = 4,
        n_actions: int = 3,
        multi_discrete: bool = False,
    ):
        assert obs_dim >= 4
        self.size, self.max_steps, self.obs_dim, self.multi_discrete = size, max_steps, obs_dim, multi_discrete
        self.render_mode = None
        action_space = spaces.MultiDiscrete([3, 2]) if multi_discrete else spaces.Discrete(n_actions)
        super().__init__(n_envs, spaces.Box(-1.0, 1.0, (obs_dim,), np.float32), action_space)
        self._rng = np.random.default_rng(0)
        self.pos = np.zeros(n_envs, dtype=np.int64)
        self.goal = np.zeros(n_envs, dtype=np.int64)
        self.t = np.zeros(n_envs, dtype=np.int64)
        self._actions = np.zeros(n_envs, dtype=np.int64)
        self._k = np.arange(1, obs_dim - 3, dtype=np.float32)

    def _reset_envs(self, idx: np.ndarray) -> None:
        self.pos[idx] = self._rng.integers(1, self.size - 1, size=idx.size)
        shift = self._rng.integers(1, self.size, size=idx.size)
        self.goal[idx] = (self.pos[idx] + shift) % self.size
        self.t[idx] = 0

    def _obs(self) -> np.ndarray:
        obs = np.empty((self.num_envs, self.obs_dim), dtype=np.float32)
        obs[:, 0] = self.pos / self.size
        obs[:, 1] = self.goal / self.size
        obs[:, 2] = (self.goal - self.pos) / self.size
        obs[:, 3] = self.t / self.max_steps
        obs[:, 4:] = np.sin(self._k[None, :] * self.pos[:, None])
        return np.clip(obs, -1.0, 1.0)

    def reset(self) -> np.ndarray:
        if self._seeds[0] is not None:
            self._rng = np.random.default_rng(self._seeds[0])
        self._reset_seeds()
        self._reset_envs(np.arange(self.num_envs))
        return self._obs()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        a = self._actions
        move = (a[:, 0] - 1) * (1 + a[:, 1]) if self.multi_discrete else a.reshape(-1) % 3 - 1
        self.pos += move
        self.t += 1
        reached = self.pos == self.goal
        off = (self.pos < 0) | (self.pos >= self.size)
        rewards = (-0.01 + 20.0 * reached - 10.0 * off).astype(np.float32)
        terminated = reached | off
        truncated = (self.t >= self.max_steps) & ~terminated
        dones = terminated | truncated
        obs = self._obs()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        finished = np.flatnonzero(dones)
        for i in finished:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i])
        if finished.size:
            self._reset_envs(finished)
            obs[finished] = self._obs()[finished]
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * self.num_envs

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs)] * self.num_envs

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs
