"""The goal-conditioned env contract: gymnasium checker, seeding, paper 3.5 rewards, VecEnv semantics."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import harness.envs  # noqa: F401  (registers harness/UAVGoal-v0)
from harness.config import ConfigError
from harness.envs import Mission, StartState, UAVGoalEnv, UAVGoalVecEnv, UniformGoalSampler, encode_action
from harness.envs.observation import OBS_DIM
from harness.pilots import ScriptedPilot

HOLD = encode_action(1, 1, 1)
AHEAD = [(40_000.0, 0.0, 5_000.0)]  # 20 km straight ahead of the start at the start altitude


@pytest.mark.parametrize("obs_mode", ["paper", "full"])
def test_check_env_passes(obs_mode):
    env = gym.make("harness/UAVGoal-v0", obs_mode=obs_mode)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (OBS_DIM[obs_mode],)


def test_multidiscrete_action_mode():
    env = UAVGoalEnv(action_mode="multidiscrete")
    check_env(env, skip_render_check=True)
    assert isinstance(env.action_space, gym.spaces.MultiDiscrete) and env.action_space.nvec.tolist() == [3, 3, 3]
    # the same choices flown as MultiDiscrete and as their Discrete(27) index give the same flight
    disc = UAVGoalEnv()
    env.reset(seed=0)
    disc.reset(seed=0)
    inc = env.core.increments
    choices = [(2, 1, 1), (2, 2, 0), (0, 0, 2), (1, 2, 1), (1, 1, 0)]
    for t, b, n in choices:
        before = env.core.cmd_t[0], env.core.cmd_b[0], env.core.cmd_n[0]
        o_m, r_m, *_ = env.step(np.array([t, b, n]))
        o_d, r_d, *_ = disc.step(encode_action(t, b, n))
        np.testing.assert_array_equal(o_m, o_d, err_msg=f"choices {(t, b, n)}: observations differ")
        assert r_m == r_d
        # each held command moved one increment in the chosen direction (thrust/bank/load factor)
        after = env.core.cmd_t[0], env.core.cmd_b[0], env.core.cmd_n[0]
        for name, c, x0, x1, step in zip(("thrust", "bank", "load factor"), (t, b, n), before, after, inc):
            assert x1 - x0 == pytest.approx((c - 1) * step), f"{name}: choice {c} moved {x0} -> {x1}"
    with pytest.raises(ValueError, match="MultiDiscrete"):
        env.step(np.array([3, 1, 1]))


def _rollout(env, seed, n=200):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs]
    for _ in range(n):
        obs, r, te, tr, info = env.step(int(rng.integers(27)))
        out.append(obs)
        if te or tr:
            obs, _ = env.reset()
    return np.array(out)


def test_same_seed_same_episode():
    a = _rollout(UAVGoalEnv(), seed=7)
    b = _rollout(UAVGoalEnv(), seed=7)
    c = _rollout(UAVGoalEnv(), seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c), "a different seed must draw a different goal"


def test_goal_reward_and_termination():
    env = UAVGoalEnv(mission=AHEAD)
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        obs, r, te, tr, info = env.step(HOLD)
        total += r
        steps += 1
        if te or tr:
            break
    assert te and not tr
    assert info["termination_reason"] == "success" and info["is_success"]
    # 18 km to the 2 km sphere at ~250 m/s: about 72 steps; reward = 20 - 0.01 * steps
    assert r == pytest.approx(20.0 - 0.01)
    assert total == pytest.approx(20.0 - 0.01 * steps)
    assert 60 <= steps <= 80, f"expected ~72 steps to reach the goal, got {steps}"


def test_out_of_bounds_reward():
    # start 3 km from the northern edge heading north: leaves the box
    env = UAVGoalEnv(
        mission=[(20_000.0, 0.0, 5_000.0)], config={"start": {"north_m": 197_000.0, "altitude_m": 5_000.0}}
    )
    env.reset(seed=0)
    for _ in range(100):
        obs, r, te, tr, info = env.step(HOLD)
        if te or tr:
            break
    assert te and info["termination_reason"] == "out_of_bounds"
    assert r == pytest.approx(-10.0 - 0.01)


def test_fuel_empty_reward():
    env = UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], config={"initial_fuel_kg": 3.0})
    env.reset(seed=0)
    for _ in range(100):
        obs, r, te, tr, info = env.step(HOLD)
        if te or tr:
            break
    assert te and info["termination_reason"] == "fuel"
    assert r == pytest.approx(-5.0 - 0.01)


def test_start_fuel_fraction_starts_a_short_tank_read_over_the_full_one():
    """Training's short tanks: fuel drawn in [lo, hi] of initial_fuel_kg per aircraft, the observation's fuel over
    the full tank, fuel used counted from the start, the draws seeded; the default draws nothing."""
    fuel_obs = 29  # harness/envs/observation.py: fuel / a full tank
    cfg = {"obs_mode": "full", "initial_fuel_kg": 1000.0, "start_fuel_fraction": [0.2, 0.5]}
    venv = UAVGoalVecEnv(64, mission=[(150_000.0, 0.0, 5_000.0)], config=cfg, seed=7)
    obs = venv.reset()
    core = venv.core
    assert ((core.fuel_start >= 200.0) & (core.fuel_start <= 500.0)).all() and np.ptp(core.fuel_start) > 100.0
    np.testing.assert_allclose(obs[:, fuel_obs], core.fuel_start / 1000.0)
    again = UAVGoalVecEnv(64, mission=[(150_000.0, 0.0, 5_000.0)], config=cfg, seed=7)
    np.testing.assert_array_equal(again.reset(), obs)
    start = core.fuel_start.copy()
    for _ in range(5):
        obs, _, _, _ = venv.step(np.full(64, HOLD))
    burnt = start - core.backend.get("fuel_kg")
    assert (burnt > 0).all()
    info = core.episode_infos(np.arange(64))
    np.testing.assert_allclose([d["fuel_used_kg"] for d in info], burnt)
    np.testing.assert_allclose(obs[:, fuel_obs], core.backend.get("fuel_kg") / 1000.0)
    full = UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], config={"obs_mode": "full"})
    o, _ = full.reset(seed=0)
    assert o[fuel_obs] == 1.0


@pytest.mark.parametrize("fraction", [[0.0, 1.0], [0.5, 0.2], [0.5, 1.5], [0.5], "full"])
def test_start_fuel_fraction_is_validated(fraction):
    with pytest.raises(ConfigError, match="start_fuel_fraction="):
        UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], config={"start_fuel_fraction": fraction})


def test_fuel_price_adds_the_fuel_burnt_in_a_step_to_its_reward():
    """RewardConfig.fuel_per_kg: each step's reward carries price x kg burnt in it; 0 (the paper) adds nothing."""
    mission = [(150_000.0, 0.0, 5_000.0)]
    priced = UAVGoalVecEnv(3, mission=mission, config={"rewards": {"fuel_per_kg": -0.5}}, seed=1)
    plain = UAVGoalVecEnv(3, mission=mission, config={}, seed=1)
    priced.reset(), plain.reset()
    total = np.zeros(3)
    for _ in range(4):
        before = priced.core.backend.get("fuel_kg").copy()
        _, r, _, _ = priced.step(np.full(3, HOLD))
        _, r0, _, _ = plain.step(np.full(3, HOLD))
        burnt = before - priced.core.backend.get("fuel_kg")
        assert (burnt > 0).all()
        np.testing.assert_allclose(r, r0 - 0.5 * burnt)
        np.testing.assert_array_equal(r0, np.full(3, -0.01, np.float32))
        total += r
    np.testing.assert_allclose(priced.core.ep_return, total, rtol=1e-6)
    with pytest.raises(ConfigError, match="rewards.fuel_per_kg=0.1"):
        UAVGoalEnv(mission=mission, config={"rewards": {"fuel_per_kg": 0.1}})


def test_time_limit_is_truncation_not_termination():
    env = UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], max_episode_steps=10)
    env.reset(seed=0)
    for k in range(10):
        obs, r, te, tr, info = env.step(HOLD)
    assert tr and not te and info["termination_reason"] == "time_limit"
    assert r == pytest.approx(-0.01)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(HOLD)


def test_divergence_ends_episode_with_reason():
    # idle thrust, full pull: the point mass loops, slows below the envelope and diverges
    env = UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)])
    env.reset(seed=0)
    up = encode_action(0, 1, 2)
    for _ in range(400):
        obs, r, te, tr, info = env.step(up)
        assert np.all(np.isfinite(obs))
        if te or tr:
            break
    assert te and info["termination_reason"] == "diverged", info["termination_reason"]
    assert info["termination_detail"] in ("airspeed", "flight_path"), info["termination_detail"]
    assert r == pytest.approx(-10.0 - 0.01)


def _pull_up(config: dict) -> tuple[list[dict], float, dict]:
    """Hold a wings-level pull-up (thrust held, n up) from the start until the episode ends (at most 400 s):
    the flight state after every step, the last reward and the last info."""
    env = UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], config=config)
    env.reset(seed=0)
    states = []
    for _ in range(400):
        _, r, te, tr, info = env.step(encode_action(0, 1, 2))
        states.append(env.flight_state())
        if te or tr:
            break
    return states, r, info


def test_airspeed_margin_ends_the_episode_as_a_stall_at_the_raised_floor():
    # the same pull-up as above: without a margin it flies on below 70 + 80 m/s; with an 80 m/s
    # training margin it ends there, a stall (diverged, airspeed, -10), the step the floor is crossed
    s0, _, _ = _pull_up({"airspeed_margin_mps": 0.0})
    s80, r80, info80 = _pull_up({"airspeed_margin_mps": 80.0})
    v0, v80 = [x["airspeed_mps"] for x in s0], [x["airspeed_mps"] for x in s80]
    floor = 70.0 + 80.0
    assert min(v0) < floor - 10.0  # the plain envelope lets it fly well below the raised floor
    assert info80["termination_reason"] == "diverged" and info80["termination_detail"] == "airspeed"
    assert r80 == pytest.approx(-10.0 - 0.01)
    assert v80[-1] < floor <= min(v80[:-1])  # ended the first step below the floor, not before
    assert v80 == v0[: len(v80)]  # the margin changes the ending only, not the flight


def test_flight_path_margin_ends_the_episode_at_the_lowered_ceiling():
    # the same pull-up: without a margin the flight path climbs well past 45 deg; with a 35 deg training
    # margin (f16 limit 80 deg) it ends the first step above 45 deg (diverged, flight_path, -10)
    s0, _, _ = _pull_up({"flight_path_margin_deg": 0.0})
    s35, r35, info35 = _pull_up({"flight_path_margin_deg": 35.0})
    g0, g35 = ([abs(math.degrees(x["flight_path_rad"])) for x in st] for st in (s0, s35))
    assert max(g0) > 55.0  # the plain envelope lets it pull up well past the lowered ceiling
    assert info35["termination_reason"] == "diverged" and info35["termination_detail"] == "flight_path"
    assert r35 == pytest.approx(-10.0 - 0.01)
    assert g35[-1] > 45.0 >= max(g35[:-1])  # ended the first step above the ceiling, not before
    assert g35 == g0[: len(g35)]  # the margin changes the ending only, not the flight


@pytest.mark.parametrize(("margin", "match"), [(-1.0, "flight_path_margin_deg=-1.0"), (85.0, "leaves no flight-path")])
def test_flight_path_margin_is_validated(margin, match):
    with pytest.raises(ConfigError, match=match):
        UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], config={"flight_path_margin_deg": margin})


def test_airspeed_margin_is_validated():
    with pytest.raises(ConfigError, match="airspeed_margin_mps=-5"):
        UAVGoalEnv(mission=[(150_000.0, 0.0, 5_000.0)], config={"airspeed_margin_mps": -5.0})


def test_subgoals_revealed_one_at_a_time_and_reward_each():
    mission = [(35_000.0, 0.0, 5_000.0), (55_000.0, 0.0, 5_000.0)]
    env = UAVGoalEnv(mission=mission)
    obs0, info = env.reset(seed=0)
    assert info["active_goal"] == 0
    rewards = []
    while True:
        obs, r, te, tr, info = env.step(HOLD)
        rewards.append(r)
        if info["active_goal"] == 1 and len([x for x in rewards if x > 1]) == 1:
            # right after the subgoal: the observed distance is now to the second goal
            assert info["distance_to_goal_m"] == pytest.approx(55_000.0 - env.flight_state()["north_m"], rel=0.01)
        if te or tr:
            break
    assert [round(x) for x in rewards if x > 1] == [20, 20]
    assert info["is_success"] and info["subgoals_reached"].tolist() == [True]


def test_missed_subgoal_is_skipped_and_mission_fails():
    # subgoal 5 km to the side: flying straight passes it at 5 km (< 6 km miss radius)
    mission = [(40_000.0, 5_000.0, 5_000.0), (70_000.0, 0.0, 5_000.0)]
    env = UAVGoalEnv(mission=mission)
    env.reset(seed=0)
    skipped_at = None
    while True:
        obs, r, te, tr, info = env.step(HOLD)
        if info["active_goal"] == 1 and skipped_at is None:
            skipped_at = env.flight_state()["north_m"]
            assert r == pytest.approx(-0.01), "skipping a subgoal gives no reward"
        if te or tr:
            break
    # distance grows from the 5 km closest approach to 7 km about 4.9 km past the subgoal
    assert skipped_at is not None and 44_000 < skipped_at < 46_000
    assert info["termination_reason"] == "success"
    assert info["final_reached"] and not info["is_success"]
    assert info["subgoals_reached"].tolist() == [False]


def test_training_can_end_the_episode_at_a_missed_subgoal():
    """``end_on_missed_subgoal`` (curriculum/full.toml's training env): the step that gives the subgoal up
    (the same step as under the paper's rule) ends the episode as ``missed_subgoal``, with no extra reward;
    evaluation keeps the paper's rule (the default), whatever the training config said."""
    mission = [(40_000.0, 5_000.0, 5_000.0), (70_000.0, 0.0, 5_000.0)]
    env = UAVGoalEnv(mission=mission, config={"end_on_missed_subgoal": True})
    env.reset(seed=0)
    while True:
        obs, r, te, tr, info = env.step(HOLD)
        if te or tr:
            break
    assert te and info["termination_reason"] == "missed_subgoal"
    assert 44_000 < env.flight_state()["north_m"] < 46_000, "ends where the paper's rule gives the subgoal up"
    assert r == pytest.approx(-0.01) and not info["final_reached"] and not info["is_success"]


def test_full_curriculum_trains_with_missed_subgoals_ending_the_episode_and_evaluation_does_not():
    from harness.envs.config import EnvConfig
    from harness.train import load_train_config

    cfg = load_train_config("curriculum/full.toml", budget="paper")
    assert cfg.env["end_on_missed_subgoal"] is True
    assert EnvConfig().end_on_missed_subgoal is False, "evaluation's env (the defaults) keeps the paper's rule"
    assert EnvConfig().skip_missed_subgoals is True


def test_malformed_aircraft_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text('name = "broken"\ndescription = "x"\n[pointmass]\nmass_empty_kg = "heavy"\n')
    with pytest.raises(
        ConfigError, match=r"malformed aircraft file .*broken.toml.*mass_empty_kg='heavy' must be a number"
    ):
        from harness.config import load_aircraft

        load_aircraft(p)


@pytest.mark.parametrize("action", [27, -1, 3.5, "left"])
def test_action_out_of_range(action):
    env = UAVGoalEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action .* is not in Discrete\(27\); pass an integer 0..26"):
        env.step(action)


def test_vecenv_action_out_of_range():
    v = UAVGoalVecEnv(2, seed=0)
    v.reset()
    with pytest.raises(ValueError, match="not in Discrete"):
        v.step(np.array([0, 30]))


def test_batched_vecenv_equals_dummy_vecenv_of_single_envs():
    """Same seeds and actions: identical obs, rewards, dones and episode-end infos."""
    n, steps = 4, 400
    sampler = UniformGoalSampler(north_range_m=(28_000.0, 40_000.0))
    batched = UAVGoalVecEnv(n, mission=sampler, max_episode_steps=120)
    dummy = DummyVecEnv([lambda: UAVGoalEnv(mission=sampler, max_episode_steps=120) for _ in range(n)])
    batched.seed(11)
    dummy.seed(11)
    ob, od = batched.reset(), dummy.reset()
    np.testing.assert_array_equal(ob, od)
    rng = np.random.default_rng(0)
    pilot = ScriptedPilot()
    ends = 0
    for _ in range(steps):
        # half the envs follow the pilot (they reach goals), half act randomly (they crash)
        a = pilot.act(batched.core)
        a[n // 2 :] = rng.integers(0, 27, size=n - n // 2)
        ob, rb, db, ib = batched.step(a)
        od, rd, dd, id_ = dummy.step(a)
        np.testing.assert_array_equal(ob, od)
        np.testing.assert_array_equal(rb, rd)
        np.testing.assert_array_equal(db, dd)
        for i in np.flatnonzero(db):
            ends += 1
            assert ib[i].keys() == id_[i].keys()
            for key in ib[i]:
                np.testing.assert_array_equal(ib[i][key], id_[i][key], err_msg=key)
            np.testing.assert_array_equal(ib[i]["terminal_observation"], id_[i]["terminal_observation"])
    assert ends >= 8, "the comparison must cover several auto-resets"


def test_paper_observation_has_no_absolute_position():
    """Shifting aircraft and goal together leaves the paper observation unchanged."""
    m1 = Mission(((40_000.0, 0.0, 5_000.0),))
    m2 = Mission(((70_000.0, 10_000.0, 5_000.0),), start=StartState(north_m=50_000.0, east_m=10_000.0))
    e1, e2 = UAVGoalEnv(mission=m1, obs_mode="paper"), UAVGoalEnv(mission=m2, obs_mode="paper")
    o1, _ = e1.reset(seed=0)
    o2, _ = e2.reset(seed=0)
    np.testing.assert_allclose(o1, o2, atol=1e-6)


def test_observation_encoding_values():
    """ECV: goal dead ahead -> azimuth at the top of the half circle; distance two-hot sums to 1."""
    env = UAVGoalEnv(mission=[(36_000.0, 0.0, 5_000.0)], obs_mode="full")
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs[22:24], [0.0, 1.0], atol=1e-6)  # azimuth 0 -> theta = pi/2
    np.testing.assert_allclose(obs[24:26], [0.0, 1.0], atol=1e-6)  # elevation 0
    dist = obs[6:22]
    assert dist.sum() == pytest.approx(1.0)
    # 16 km = 1 km * 2^(8/2): exactly bin 8
    assert dist[8] == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(obs[0:2], [0.0, 1.0], atol=1e-6)  # wings level
    assert obs[29] == pytest.approx(1.0)  # full tank of the episode
    assert math.isclose(obs[27], 0.25)  # load factor 1 in [0, 4]


def test_parallel_kernel_equals_serial_kernel(obs_mode="extended"):
    """n >= 512 uses the prange build of the post-step kernel; it must give the serial build's results.

    (A refactor once made the parallel build drop every write made through a tuple argument:
    no episode ever ended for batches of 512+ aircraft, i.e. for training with 1024 envs.)
    """
    from harness.envs import core as core_mod

    n = 600
    par, ser = (UAVGoalVecEnv(n, seed=3, obs_mode=obs_mode, max_episode_steps=60) for _ in range(2))
    assert par.core._post is core_mod._post_parallel
    ser.core._post = core_mod._post_serial
    o1, o2 = par.reset(), ser.reset()
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(150):
        a = rng.integers(0, 27, n)
        o1, r1, d1, _ = par.step(a)
        o2, r2, d2, _ = ser.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        ends += int(d1.sum())
    for name in ("steps", "ep_return", "path_m", "active", "reached", "min_dist", "reason", "truncated"):
        np.testing.assert_array_equal(getattr(par.core, name), getattr(ser.core, name), err_msg=name)
    assert ends > n, "every aircraft ends at least one episode (the 60-step time limit included)"


def test_single_env_bound_kernel_equals_the_dispatcher_across_rebuilt_arguments():
    """The single env calls the post-step kernel's compiled overload directly (``GoalCore._post_step``); it must
    give the dispatcher's results, also after the kernel's tuple arguments are rebuilt: a mission with more
    goals reallocates the goal arrays (``_ep``) and ``set_max_episode_steps`` replaces ``_prm``."""
    one_goal = Mission(((40_000.0, 0.0, 5_000.0),))
    three_goals = Mission(((35_000.0, 0.0, 5_000.0), (50_000.0, 8_000.0, 6_000.0), (30_000.0, 6_000.0, 5_000.0)))
    fast, ref = UAVGoalEnv(max_episode_steps=400), UAVGoalEnv(max_episode_steps=400)
    core = ref.core
    ref.core._post_step = lambda s, code: core._post(s, code, core._ep, core._prm, core._out)  # type: ignore[method-assign]
    rng = np.random.default_rng(0)
    rebinds = []
    for k, mission in enumerate([one_goal, three_goals, one_goal, three_goals]):
        if k == 2:
            for env in (fast, ref):
                env.core.set_max_episode_steps(150)
        o1, _ = fast.reset(seed=k, options={"mission": mission})
        o2, _ = ref.reset(seed=k, options={"mission": mission})
        np.testing.assert_array_equal(o1, o2)
        for _ in range(400):
            a = int(rng.integers(0, 27))
            s1, s2 = fast.step(a), ref.step(a)
            np.testing.assert_array_equal(s1[0], s2[0])
            assert s1[1:4] == s2[1:4]
            assert s1[4]["active_goal"] == s2[4]["active_goal"]
            if s1[2] or s1[3]:
                break
        rebinds.append(fast.core._post_bound[0] is fast.core._ep)
    assert all(rebinds), "each episode ran on the kernel bound to the current tuples"
    assert fast.core.goals.shape[1] == 3  # the three-goal mission did reallocate the goal arrays


def test_ending_at_a_miss_without_the_give_up_rule_is_a_config_error():
    from harness.config import ConfigError

    with pytest.raises(ConfigError, match="end_on_missed_subgoal = true needs skip_missed_subgoals = true"):
        UAVGoalEnv(config={"skip_missed_subgoals": False, "end_on_missed_subgoal": True})
