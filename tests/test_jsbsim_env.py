"""The goal-conditioned env on the JSBSim backend: gymnasium contract, seeding, scripted missions."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from harness.envs import UAVGoalEnv
from harness.pilots import ScriptedPilot
from harness.scenarios import load_scenarios

pytestmark = pytest.mark.jsbsim


def test_check_env_passes_on_jsbsim():
    env = UAVGoalEnv(dynamics="jsbsim")
    check_env(env, skip_render_check=True)
    env.close()


def _rollout(seed: int, steps: int = 60) -> tuple[np.ndarray, np.ndarray]:
    env = UAVGoalEnv(dynamics="jsbsim")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(5)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, r, te, tr, _ = env.step(int(rng.integers(27)))
        observations.append(obs)
        rewards.append(r)
        if te or tr:
            obs, _ = env.reset()
    env.close()
    return np.array(observations), np.array(rewards)


def test_same_seed_same_trajectory():
    (oa, ra), (ob, rb) = _rollout(3), _rollout(3)
    np.testing.assert_array_equal(oa, ob, err_msg="same seed and actions on JSBSim: observations differ")
    np.testing.assert_array_equal(ra, rb, err_msg="same seed and actions on JSBSim: rewards differ")


@pytest.mark.parametrize("case", ["scenario1/a", "scenario2/a"])
def test_scripted_pilot_flies_mission_on_jsbsim(case):
    scen, _, name = case.partition("/")
    mission = load_scenarios()[scen][name]
    env = UAVGoalEnv(mission=mission, dynamics="jsbsim", max_episode_steps=1500)
    env.reset(seed=0)
    pilot = ScriptedPilot()
    while True:
        _, _, te, tr, info = env.step(int(pilot.act(env.core)[0]))
        if te or tr:
            break
    env.close()
    assert info["termination_reason"] == "success", f"{case}: ended with {info['termination_reason']!r}"
    assert info["is_success"], (
        f"{case}: subgoals reached {info['subgoals_reached'].tolist()}, final {info['final_reached']}"
    )
