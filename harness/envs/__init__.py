"""The goal-conditioned UAV env (single and batched), its config, missions and observations.

Importing this package registers the gymnasium id ``harness/UAVGoal-v0``.
"""

from harness import register_envs
from harness.envs.actions import N_ACTIONS, decode_action, encode_action
from harness.envs.config import EnvConfig, RewardConfig
from harness.envs.core import REASONS, GoalCore
from harness.envs.goal_env import UAVGoalEnv, make_env_config
from harness.envs.missions import FixedMission, Mission, MissionSampler, StartState, UniformGoalSampler, WorldBox
from harness.envs.vec_env import UAVGoalVecEnv

register_envs()

__all__ = [
    "EnvConfig",
    "RewardConfig",
    "REASONS",
    "GoalCore",
    "N_ACTIONS",
    "decode_action",
    "encode_action",
    "UAVGoalEnv",
    "make_env_config",
    "FixedMission",
    "Mission",
    "MissionSampler",
    "StartState",
    "UniformGoalSampler",
    "WorldBox",
    "UAVGoalVecEnv",
]
