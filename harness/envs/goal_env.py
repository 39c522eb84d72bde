"""The goal-conditioned fixed-wing UAV env (``harness/UAVGoal-v0``)."""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from harness.config import from_mapping
from harness.dynamics.base import STATE_FIELDS
from harness.envs.actions import N_ACTIONS, decode_action
from harness.envs.config import EnvConfig
from harness.envs.core import GoalCore
from harness.envs.missions import Mission, MissionSampler, UniformGoalSampler, as_sampler
from harness.envs.observation import observation_bounds


def make_env_config(config: EnvConfig | dict | None = None, **overrides: Any) -> EnvConfig:
    """An :class:`EnvConfig` from a config, a dict (validated) and keyword overrides."""
    if config is None:
        base: dict = {}
    elif isinstance(config, EnvConfig):
        base = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    else:
        base = dict(config)
    base.update({k: v for k, v in overrides.items() if v is not None})
    return from_mapping(EnvConfig, base)


def action_to_choices(action: Any, action_mode: str) -> np.ndarray:
    """Validate one action and return its (thrust, bank, load-factor) choices in {0, 1, 2}."""
    if action_mode == "discrete":
        a = np.asarray(action)
        if a.shape not in ((), (1,)) or not np.issubdtype(a.dtype, np.integer) or not 0 <= int(a) < N_ACTIONS:
            raise ValueError(
                f"action {action!r} is not in Discrete({N_ACTIONS}); pass an integer 0..{N_ACTIONS - 1} "
                f"(index = 9*thrust + 3*bank + load_factor, each 0 decrease / 1 hold / 2 increase)"
            )
        return np.array(decode_action(int(a)), dtype=np.int64)
    a = np.asarray(action)
    if a.shape != (3,) or not np.issubdtype(a.dtype, np.integer) or a.min() < 0 or a.max() > 2:
        raise ValueError(
            f"action {action!r} is not in MultiDiscrete([3, 3, 3]); pass three integers in {{0, 1, 2}} "
            f"for (thrust, bank, load_factor): 0 decrease / 1 hold / 2 increase"
        )
    return a.astype(np.int64)


class UAVGoalEnv(gym.Env):
    """Fly a fixed-wing UAV through a sequence of goals revealed one at a time.

    ## Description
    The paper's (Kim et al., Drones 2025) goal-conditioned UAV task. The aircraft flies in
    a 100 x 200 x 30 km box (``north_m`` 0-200 km, ``east_m`` -50..50 km, ``altitude_m``
    0-30 km above sea level) from a fixed start (20 km north, centred, 5 km altitude,
    250 m/s, heading north). A mission is an ordered list of goals; only the active one is
    observed. Any dynamics backend (``dynamics="pointmass"`` or ``"jsbsim"``) flies the
    same task through the same interface.

    ## Action Space
    ``Discrete(27)`` (default) or ``MultiDiscrete([3, 3, 3])`` with
    ``action_mode="multidiscrete"``. Each of thrust, bank angle and load factor is
    decreased (0), held (1) or increased (2) by one increment per step (paper 3.4); the
    Discrete index is ``9*thrust + 3*bank + load_factor`` (:mod:`harness.envs.actions`). Increments and limits come from
    the aircraft file (``[commands]``; f16: 6,313 N, 10 deg, 0.25 g per 1 s step; thrust
    0-63.1 kN, bank +-60 deg, load factor 0-4 g).

    ## Observation Space
    ``Box`` float32 of 26 (``obs_mode="paper"``) or 30 (``"full"``, default) values; the
    exact table (index, meaning, unit, range) and the ECV interpretation are in
    :mod:`harness.envs.observation`. No absolute position is observed.

    ## Rewards (paper 3.5)
    +20 on reaching the active goal (subgoal or final; within 2 km), -10 on leaving the
    world box or hitting the ground, -5 on running out of fuel, -0.01 every step.
    Leaving the flight envelope (reported by the backend) costs -10 like leaving the box.

    ## Starting State
    ``EnvConfig.start`` (or the mission's own start), trimmed for level flight with
    ``initial_fuel_kg`` of fuel; held commands start at bank 0, load factor 1 and the
    trim thrust.

    ## Episode End
    Terminated (reasons of :class:`harness.reasons.Reason`): final goal reached
    (``success``), ground hit (``ground``, on every backend), out of the box elsewhere
    (``out_of_bounds``), fuel ran out during the step (``fuel``), any other backend
    divergence (``diverged``; ``info["termination_detail"]`` names the limit).
    Truncated: ``max_episode_steps`` reached (``time_limit``). A subgoal that is flown past
    (closest approach within 6 km, then 2 km farther) is given up: the next goal becomes
    active, no reward, and the mission can no longer succeed, but the flight goes on
    (paper Figure 16). ``info`` carries ``termination_reason``, ``termination_detail``, ``subgoals_reached`` (bool
    per subgoal), ``final_reached``, ``is_success``, ``active_goal``,
    ``distance_to_goal_m`` and episode totals.

    ## Arguments
    ``mission``: a :class:`Mission`, a list of ``(north_m, east_m, altitude_m)`` waypoints,
    or a sampler with ``sample(rng) -> Mission`` (default: one goal 35-50 km ahead);
    ``config`` (:class:`EnvConfig` or dict) and keyword overrides ``dynamics``,
    ``aircraft``, ``obs_mode``, ``action_mode``, ``max_episode_steps``.
    ``reset(options={"mission": ...})`` flies a given mission for that episode.

    ## Changing goals in flight
    ``set_goals(goals, keep_reached=True)``, ``append_goal(goal)`` and ``replace_next(goal)``
    retask the aircraft mid-episode (the paper's real-time subgoals) and return the new
    observation; through wrappers call ``env.unwrapped.set_goals(...)``. Goals are validated
    like a mission (numeric, inside the world box, not below the ground).

    ## Version History
    * v0: first version.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        mission: Mission | MissionSampler | list | None = None,
        config: EnvConfig | dict | None = None,
        *,
        dynamics: str | None = None,
        aircraft: str | None = None,
        obs_mode: str | None = None,
        action_mode: str | None = None,
        max_episode_steps: int | None = None,
        backend=None,
    ) -> None:
        self.config = make_env_config(
            config,
            dynamics=dynamics,
            aircraft=aircraft,
            obs_mode=obs_mode,
            action_mode=action_mode,
            max_episode_steps=max_episode_steps,
        )
        self.sampler = as_sampler(mission, self.config.world) if mission is not None else UniformGoalSampler()
        self.core = GoalCore(self.config, n=1, backend=backend)
        low, high = observation_bounds(self.config.obs_mode)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.action_space = (
            gym.spaces.Discrete(N_ACTIONS)
            if self.config.action_mode == "discrete"
            else gym.spaces.MultiDiscrete([3, 3, 3])
        )
        self._act = np.zeros((1, 3), np.int64)
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        mission = (options or {}).get("mission")
        if mission is None:
            mission = self.sampler.sample(self.np_random)
        elif not isinstance(mission, Mission):
            mission = as_sampler(mission).sample(self.np_random)
        self.core.reset_indices([0], [mission], rngs=[self.np_random])
        self._needs_reset = False
        info = self.core.episode_info(0)
        return self.core.obs[0].copy(), info

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset() first")
        self._act[0] = action_to_choices(action, self.config.action_mode)
        core = self.core
        core.step(self._act)
        terminated, truncated = bool(core.terminated[0]), bool(core.truncated[0])
        self._needs_reset = terminated or truncated
        return core.obs[0].copy(), float(core.reward[0]), terminated, truncated, core.episode_info(0)

    @property
    def mission(self) -> Mission | None:
        return self.core.missions[0]

    def flight_state(self) -> dict[str, float]:
        """Named SI state of the aircraft plus held commands (for pilots, logging, plots)."""
        b = self.core.backend
        out = {k: float(b.get(k)[0]) for k in STATE_FIELDS if k != "mass_kg"}
        out.update(
            cmd_thrust_n=float(self.core.cmd_t[0]),
            cmd_bank_rad=float(self.core.cmd_b[0]),
            cmd_load_factor=float(self.core.cmd_n[0]),
        )
        return out

    # -- goals changed in flight (see GoalCore.set_goals) ---------------------------------------
    def set_goals(self, goals: Sequence[Sequence[float]], keep_reached: bool = True) -> np.ndarray:
        """Replace the goals mid-episode; returns the new observation (it shows the new active goal).

        ``keep_reached=True`` keeps the goals before the active one and replaces the rest with
        ``goals``; ``False`` makes ``goals`` the whole mission. Raises ``ConfigError`` for a
        goal outside the world box or a non-numeric value, ``RuntimeError`` outside an episode.
        """
        self._check_running("set_goals")
        self.core.set_goals(0, goals, keep_reached=keep_reached)
        return self.core.obs[0].copy()

    def append_goal(self, goal: Sequence[float]) -> np.ndarray:
        """Add ``goal`` after the final goal (it becomes the final goal); returns the observation."""
        self._check_running("append_goal")
        self.core.append_goal(0, goal)
        return self.core.obs[0].copy()

    def replace_next(self, goal: Sequence[float]) -> np.ndarray:
        """Replace the goal being flown to by ``goal``; returns the new observation."""
        self._check_running("replace_next")
        self.core.replace_next(0, goal)
        return self.core.obs[0].copy()

    def _check_running(self, what: str) -> None:
        if self._needs_reset:
            raise RuntimeError(
                f"{what}() called outside an episode (before reset() or after it ended); call reset() first"
            )

    def close(self) -> None:
        self.core.backend.close()
