"""Termination reasons: one enum for every backend, ground on both backends, fuel on the right step."""

from __future__ import annotations

import numpy as np
import pytest

from harness.envs import GoalCore, Mission, StartState, UAVGoalEnv, encode_action, make_env_config
from harness.envs.actions import DOWN, HOLD, N_ACTIONS, decode_action, decode_actions
from harness.reasons import ENDED_LABELS, LABELS, Reason, mission_success, normalize_label

HOLD_ALL = encode_action(HOLD, HOLD, HOLD)
PUSH = encode_action(HOLD, HOLD, DOWN)  # load factor one step down, thrust and bank held


def test_reason_labels_are_the_shared_six():
    assert ENDED_LABELS == ("success", "ground", "out_of_bounds", "fuel", "time_limit", "diverged", "missed_subgoal")
    assert LABELS[0] == "" and Reason.GROUND.label == "ground"


def test_mission_success_rule():
    assert mission_success([True, True, True])
    assert not mission_success([True, False, True]), "a skipped subgoal is a failure even with the final goal"
    assert not mission_success([True, True, False])
    assert not mission_success([])


def test_legacy_labels_map_to_the_enum():
    assert [
        normalize_label(x)
        for x in (
            "goal_reached",
            "fuel_empty",
            "diverged_ground",
            "diverged_airspeed",
            "out_of_bounds",
            "time_limit",
            "success",
        )
    ] == ["success", "fuel", "ground", "diverged", "out_of_bounds", "time_limit", "success"]


def test_action_layout_round_trip():
    assert N_ACTIONS == 27 and HOLD_ALL == 13
    a = np.arange(N_ACTIONS)
    choices = decode_actions(a)
    assert choices.shape == (27, 3) and set(np.unique(choices)) == {0, 1, 2}
    assert [tuple(c) for c in choices] == [decode_action(int(i)) for i in a]
    np.testing.assert_array_equal(encode_action(choices[:, 0], choices[:, 1], choices[:, 2]), a)
    assert decode_action(encode_action(2, 0, 1)) == (2, 0, 1)


def _crash(dynamics: str, steps: int = 60) -> tuple[dict, float, int]:
    """Start level at 800 m, push the load factor down to 0 g and hold: the aircraft dives into the ground."""
    mission = Mission(((150_000.0, 0.0, 5_000.0),), start=StartState(altitude_m=800.0))
    cfg = make_env_config(dynamics=dynamics, max_episode_steps=steps)
    core = GoalCore(cfg, n=1)
    core.reset_indices(np.arange(1), [mission])
    act3 = np.zeros((1, 3), np.int64)
    for k in range(steps):
        act3[0] = decode_action(PUSH if k < 4 else HOLD_ALL)
        core.step(act3)
        if core.terminated[0] or core.truncated[0]:
            break
    info = core.episode_info(0)
    core.backend.close()
    return info, float(core.reward[0]), k


def test_ground_is_ground_on_the_point_mass():
    info, reward, k = _crash("pointmass")
    assert info["termination_reason"] == "ground", info
    assert info["termination_detail"] == "ground"
    assert reward == pytest.approx(-10.0 - 0.01)
    assert 5 < k < 40


@pytest.mark.jsbsim
def test_same_crash_same_reason_on_both_backends():
    pm, pm_r, pm_k = _crash("pointmass")
    js, js_r, js_k = _crash("jsbsim")
    assert (pm["termination_reason"], js["termination_reason"]) == ("ground", "ground"), (pm, js)
    assert pm_r == js_r == pytest.approx(-10.0 - 0.01)
    assert abs(pm_k - js_k) <= 3, f"the twins hit the ground at steps {pm_k} (point mass) and {js_k} (JSBSim)"


def _fuel_end_step(fuel_kg: float, **backend_options) -> tuple[int, str]:
    env = UAVGoalEnv(
        mission=[(150_000.0, 0.0, 5_000.0)], config={"initial_fuel_kg": fuel_kg, "backend_options": backend_options}
    )
    env.reset(seed=0)
    for k in range(100):
        _, _, te, tr, info = env.step(HOLD_ALL)
        if te or tr:
            return k, info["termination_reason"]
    raise AssertionError("fuel never ran out")


@pytest.mark.parametrize("fuel_kg", [2.0, 2.3, 2.6, 2.9])
def test_fuel_out_ends_the_episode_on_the_step_it_runs_out(fuel_kg):
    # the reference integrates with 100 substeps per step, so it sees the tank run dry within 0.01 s
    step_rk4, reason = _fuel_end_step(fuel_kg)
    step_fine, _ = _fuel_end_step(fuel_kg, substep_s=0.01)
    assert reason == "fuel"
    assert step_rk4 == step_fine, f"fuel {fuel_kg} kg: ended at step {step_rk4}, the tank ran dry at {step_fine}"
