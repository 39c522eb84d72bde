"""Missions scaled to an airframe (harness.missionscale): the f16 is unchanged, the c172p flies the same
missions mapped by its [missions] table, inside its own world box, and the scripted pilot completes them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.config import ConfigError, load_aircraft
from harness.curriculum import StageSampler
from harness.envs.goal_env import make_env_config
from harness.missionscale import MissionScale, ScaledSampler, mission_scale, scale_cases, scale_env_config
from harness.scenarios import load_scenarios, select_cases

C172 = load_aircraft("c172p")


def test_f16_is_the_identity():
    cfg = make_env_config()
    assert mission_scale("f16").is_identity
    assert scale_env_config(cfg) is cfg
    cases = select_cases(load_scenarios(), None)
    assert [m for _, _, m in scale_cases(cases, "f16")] == [m for _, _, m in cases]


def test_c172p_env_config_maps_start_world_radii_and_fuel():
    sc = mission_scale(C172)
    s = sc.distance_scale
    ref = make_env_config(aircraft="c172p")
    cfg = scale_env_config(ref)
    assert cfg.start.airspeed_mps == C172.missions["airspeed_mps"]
    assert cfg.start.altitude_m == C172.missions["altitude_m"], (
        "the reference start altitude lands on [missions] altitude_m"
    )
    assert (cfg.start.north_m, cfg.start.east_m) == pytest.approx((s * ref.start.north_m, s * ref.start.east_m))
    for key in ("goal_radius_m", "miss_radius_m", "miss_margin_m"):
        assert getattr(cfg, key) == pytest.approx(s * getattr(ref, key)), key
    assert cfg.world.altitude_min_m == ref.world.altitude_min_m == 0.0, "the ground stays the floor"
    assert cfg.world.north_max_m == pytest.approx(s * ref.world.north_max_m)
    assert cfg.initial_fuel_kg == C172.missions["initial_fuel_kg"] <= C172.pointmass.fuel_capacity_kg
    assert cfg.obs_mode == ref.obs_mode and cfg.max_episode_steps == ref.max_episode_steps


def test_c172p_scenarios_are_the_reference_ones_scaled_uniformly():
    sc = mission_scale(C172)
    ref_cfg = make_env_config()
    cfg = scale_env_config(make_env_config(aircraft="c172p"))
    cases = select_cases(load_scenarios(), None)
    scaled = scale_cases(cases, C172)
    assert [(a, b) for a, b, _ in scaled] == [(a, b) for a, b, _ in cases]
    for (_, _, m), (_, _, ms) in zip(cases, scaled):
        ms.check_inside(cfg.world)
        assert ms.n_goals == m.n_goals
        prev, prev_s = ref_cfg.start, cfg.start
        p0, q0 = (prev.north_m, prev.east_m, prev.altitude_m), (prev_s.north_m, prev_s.east_m, prev_s.altitude_m)
        for g, gs in zip(m.goals_m, ms.goals_m):
            d, ds = np.subtract(g, p0), np.subtract(gs, q0)
            assert np.allclose(ds, sc.distance_scale * d), "altitude_scale = distance_scale: a uniform scaling"
            assert math.atan2(ds[2], math.hypot(ds[0], ds[1])) == pytest.approx(
                math.atan2(d[2], math.hypot(d[0], d[1]))
            )
        assert 1_000.0 < min(g[2] for g in ms.goals_m) and max(g[2] for g in ms.goals_m) < 3_000.0


def test_scaled_sampler_maps_the_inner_draws():
    from harness.train import load_train_config

    cur = load_train_config("curriculum/c172p.toml").curriculum
    inner = StageSampler(cur.stages[-1], cur.candidates)
    sampler = ScaledSampler(inner, mission_scale(C172))
    a, b = sampler.sample(np.random.default_rng(3)), inner.sample(np.random.default_rng(3))
    assert a.goals_m == mission_scale(C172).mission(b).goals_m
    assert sampler.stage is inner.stage, "attributes of the inner sampler stay visible"


def test_bad_scale_is_a_config_error():
    with pytest.raises(ConfigError, match="distance_scale"):
        from harness.config import from_mapping

        from_mapping(MissionScale, {"distance_scale": 0.0})


def test_scripted_pilot_flies_the_c172p_scenarios_on_the_point_mass():
    from harness.evaluate import evaluate
    from harness.policies import make_policy

    cfg = scale_env_config(make_env_config(aircraft="c172p", max_episode_steps=2000))
    cases = scale_cases(select_cases(load_scenarios(), ["scenario1", "scenario2"]), "c172p")
    trials, _, _ = evaluate(make_policy("scripted"), cases, 2, cfg, record_trajectories=False)
    assert trials["success"].all(), trials.loc[
        ~trials["success"], ["scenario", "case", "termination_reason"]
    ].to_string()
