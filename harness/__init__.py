"""uav-harness: goal-conditioned RL for a fixed-wing UAV (Kim et al., Drones 2025) and beyond.

Importing the package registers the gymnasium id ``harness/UAVGoal-v0``
(``gymnasium.make("harness/UAVGoal-v0", dynamics="pointmass", mission=...)``).
"""

import gymnasium as _gym

__version__ = "0.1.0"

if "harness/UAVGoal-v0" not in _gym.registry:
    _gym.register(id="harness/UAVGoal-v0", entry_point="harness.envs.goal_env:UAVGoalEnv")
