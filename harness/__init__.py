"""uav-harness: goal-conditioned RL for a fixed-wing UAV (Kim et al., Drones 2025) and beyond.

The gymnasium id ``harness/UAVGoal-v0``
(``gymnasium.make("harness/UAVGoal-v0", dynamics="pointmass", mission=...)``) is registered
by ``import harness.envs``, and by ``import harness`` when gymnasium is already imported
(``import gymnasium as gym, harness``). Importing the package alone loads nothing heavy, so
the report layer (``harness.reporting``) runs without gymnasium or torch.
"""

import sys

__version__ = "0.1.0"

#: The gymnasium id of :class:`harness.envs.goal_env.UAVGoalEnv`.
ENV_ID = "harness/UAVGoal-v0"


def register_envs() -> None:
    """Register :data:`ENV_ID` with gymnasium (idempotent; ``harness.envs`` calls it on import)."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="harness.envs.goal_env:UAVGoalEnv")


if "gymnasium" in sys.modules:  # already paid for: register now, so `import gymnasium, harness` is enough
    register_envs()
