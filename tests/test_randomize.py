"""Per-episode domain randomisation (``[env.randomize]``, harness/randomize.py) on the point-mass env."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

from harness.config import REPO_ROOT, ConfigError, load_aircraft
from harness.disturbance import TURBULENCE_LEVELS, Disturbance
from harness.dynamics.pointmass import PointMassBackend
from harness.envs.config import EnvConfig
from harness.envs.goal_env import UAVGoalEnv, make_env_config
from harness.envs.missions import Mission
from harness.envs.vec_env import UAVGoalVecEnv
from harness.randomize import EPISODE_PARAMETER_COLUMNS, Randomization
from tests.calm_baseline import FIXTURE, calm_trajectory, digest

AC = load_aircraft("f16")
FAR = Mission(((150_000.0, 0.0, 5_000.0),))  # never reached in these short runs: episodes end by time limit

#: The robust training's ranges (curriculum/full_robust.toml), written out so a change there is deliberate.
ROBUST = Randomization(
    enabled=True,
    wind_mps=(0.0, 15.0),
    wind_from_deg=(0.0, 360.0),
    turbulence=("none", "light", "moderate"),
    turbulence_probabilities=(0.4, 0.3, 0.3),
    bank_time_constant_scale=(0.7, 1.3),
    load_factor_time_constant_scale=(0.7, 1.3),
    cd0_scale=(0.8, 1.2),
    induced_drag_scale=(0.8, 1.2),
    thrust_scale=(0.8, 1.2),
)


def _fly(venv: UAVGoalVecEnv, steps: int, seed: int = 99) -> tuple[np.ndarray, list]:
    """Seeded random actions for ``steps``: (steps, n, obs_dim + 2) obs|reward|done, and the ended infos."""
    rng = np.random.default_rng(seed)
    rows, ended = [], []
    for _ in range(steps):
        obs, r, d, infos = venv.step(rng.integers(0, 27, size=venv.num_envs))
        rows.append(np.concatenate([obs, r[:, None], d[:, None]], axis=1).astype(np.float64))
        ended += [infos[i] for i in np.flatnonzero(d)]
    return np.array(rows), ended


def test_off_is_bit_identical_to_the_calm_baseline():
    """Off (with ranges filled in): the calm fixture trajectory bit for bit, no extra kernel, no extra info keys."""
    off = dataclasses.replace(ROBUST, enabled=False)
    cfg = EnvConfig(randomize=off)
    assert cfg.backend_kwargs() == {}
    ref = np.load(FIXTURE)
    assert digest(calm_trajectory(6, 300, config=cfg)) == str(ref["small_sha256"]), "off changed the calm flight"
    assert digest(calm_trajectory(600, 60, config=cfg)) == str(ref["big_sha256"]), "off changed the parallel kernel"
    venv = UAVGoalVecEnv(4, mission=FAR, config=cfg, seed=0, max_episode_steps=20)
    assert venv.core.backend._ext is None and venv.core.episode_parameters is None
    venv.reset()
    _, ended = _fly(venv, 25)
    assert ended and not set(EPISODE_PARAMETER_COLUMNS) & set(ended[0]), "off must not add info keys"


def test_draws_follow_the_configured_ranges_and_distribution():
    """4096 aircraft reset once: every value in range, uniform (KS) / categorical (4 sigma), applied to the kernel."""
    n = 4096
    venv = UAVGoalVecEnv(n, mission=FAR, config=EnvConfig(twin="lagged", randomize=ROBUST), seed=3)
    venv.reset()
    p = venv.core.episode_parameters
    ks_limit = 1.63 / math.sqrt(n)  # Kolmogorov-Smirnov, 1 % level
    for name, (lo, hi) in [("wind_mps", ROBUST.wind_mps), ("wind_from_deg", ROBUST.wind_from_deg)] + [
        (f, getattr(ROBUST, f)) for f in EPISODE_PARAMETER_COLUMNS[3:]
    ]:
        x = np.sort(getattr(p, name))
        assert lo <= x[0] and x[-1] <= hi, f"{name} outside [{lo}, {hi}]"
        ks = np.max(np.abs((np.arange(1, n + 1) / n) - (x - lo) / (hi - lo)))
        assert ks < ks_limit, f"{name}: KS distance {ks:.4f} from uniform [{lo}, {hi}] (limit {ks_limit:.4f})"
    levels = np.array(TURBULENCE_LEVELS)[p.turbulence]
    for lv, prob in zip(ROBUST.turbulence, ROBUST.turbulence_probabilities):
        share = float(np.mean(levels == lv))
        assert abs(share - prob) < 4 * math.sqrt(prob * (1 - prob) / n), f"{lv}: {share:.3f} drawn, {prob} configured"
    assert set(levels) == set(ROBUST.turbulence)
    # independent per aircraft and per quantity: no two columns correlated
    cols = np.array([getattr(p, f) for f in EPISODE_PARAMETER_COLUMNS if f != "turbulence"])
    corr = np.corrcoef(cols) - np.eye(len(cols))
    assert np.abs(corr).max() < 0.06
    # what the kernel flies is what was drawn
    ext = venv.core.backend._ext
    tw = ext.twin
    np.testing.assert_array_equal(ext._wind[:, 2], p.wind_mps)
    np.testing.assert_allclose(ext._wind[:, 0], -np.cos(np.radians(p.wind_from_deg)), atol=1e-12)
    np.testing.assert_array_equal(ext._level, p.turbulence)
    np.testing.assert_array_equal(ext._tw[:, 0], tw.bank_time_constant_s * p.bank_time_constant_scale)
    np.testing.assert_array_equal(ext._tw[:, 1], tw.load_factor_time_constant_s * p.load_factor_time_constant_scale)
    pm = AC.pointmass
    np.testing.assert_array_equal(ext._pa[:, 2], pm.cd0 * p.cd0_scale)
    np.testing.assert_array_equal(ext._pa[:, 3], pm.induced_drag_k * p.induced_drag_scale)
    np.testing.assert_array_equal(ext._pa[:, 4], pm.thrust_max_sl_n * p.thrust_scale)


def test_each_episode_draws_anew_and_info_reports_the_ended_episode():
    """Autoresets redraw; the episode-end info carries the values the ended episode flew with."""
    venv = UAVGoalVecEnv(8, mission=FAR, config=EnvConfig(twin="lagged", randomize=ROBUST), seed=1)
    venv.set_max_episode_steps(5)
    venv.reset()
    rng = np.random.default_rng(0)
    flown = [venv.core.episode_parameter_rows(np.arange(8))]
    for _ in range(5):
        _, _, dones, infos = venv.step(rng.integers(0, 27, size=8))
    assert dones.all()
    for i in range(8):
        assert {k: infos[i][k] for k in EPISODE_PARAMETER_COLUMNS} == flown[0][i]
    after = venv.core.episode_parameter_rows(np.arange(8))
    assert all(after[i]["wind_mps"] != flown[0][i]["wind_mps"] for i in range(8)), "a reset kept the old draw"
    # the single env reports its draw from reset on
    env = UAVGoalEnv(mission=FAR, config=EnvConfig(twin="lagged", randomize=ROBUST))
    _, info = env.reset(seed=4)
    assert set(EPISODE_PARAMETER_COLUMNS) <= set(info) and info["turbulence"] in ROBUST.turbulence


def test_same_seed_same_draws_and_flights():
    """Seeded: identical draws and trajectories (turbulence reseeded per episode included); env i == single env."""
    cfg = EnvConfig(twin="lagged", randomize=ROBUST, max_episode_steps=30)

    def run(seed, config=cfg):
        venv = UAVGoalVecEnv(6, mission=FAR, config=config, seed=seed)
        venv.reset()
        first = np.array([getattr(venv.core.episode_parameters, f).copy() for f in EPISODE_PARAMETER_COLUMNS])
        traj, ended = _fly(venv, 70)
        return first, traj, ended

    a, b, c = run(5), run(5), run(6)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), "same seed, different draws or flight"
    assert [e["wind_from_deg"] for e in a[2]] == [e["wind_from_deg"] for e in b[2]]
    assert not np.array_equal(a[0], c[0]) and not np.array_equal(a[1], c[1])
    # the gusts come from the env's seed (each episode reseeds the stream), not from [env.disturbance].seed ...
    assert np.array_equal(run(5, dataclasses.replace(cfg, disturbance=Disturbance(seed=123)))[1], a[1])
    # ... unless reseed_turbulence = false: then the disturbance's streams run on
    kept = dataclasses.replace(cfg, randomize=dataclasses.replace(ROBUST, reseed_turbulence=False))
    assert not np.array_equal(run(5, kept)[1], a[1])
    # env 2 of the batch seeded 5 draws what a single env seeded 7 draws (SB3's seed + i)
    env = UAVGoalEnv(mission=FAR, config=cfg)
    _, info = env.reset(seed=7)
    assert [info[f] for f in EPISODE_PARAMETER_COLUMNS if f != "turbulence"] == [
        a[0][k, 2] for k, f in enumerate(EPISODE_PARAMETER_COLUMNS) if f != "turbulence"
    ]


def test_zero_width_ranges_equal_the_fixed_setting_env():
    """Zero-width ranges fly bit for bit what the fixed [env.disturbance] + scaled aircraft file fly."""
    n = 6
    wind = Disturbance(wind_mps=12.0, wind_from_deg=230.0, turbulence="moderate", seed=5)
    fixed_cfg = EnvConfig(twin="lagged", disturbance=wind, max_episode_steps=40)
    scales = dict(
        bank_time_constant_scale=1.3, load_factor_time_constant_scale=0.75, cd0_scale=1.2, induced_drag_scale=0.9
    )
    scales["thrust_scale"] = 0.85
    pm = AC.pointmass
    twin = dict(pm.twin)
    twin["bank_time_constant_s"] = twin["bank_time_constant_s"] * scales["bank_time_constant_scale"]
    twin["load_factor_time_constant_s"] = (
        twin["load_factor_time_constant_s"] * scales["load_factor_time_constant_scale"]
    )
    scaled_pm = dataclasses.replace(
        pm,
        twin=twin,
        cd0=pm.cd0 * scales["cd0_scale"],
        induced_drag_k=pm.induced_drag_k * scales["induced_drag_scale"],
        thrust_max_sl_n=pm.thrust_max_sl_n * scales["thrust_scale"],
    )
    scaled_ac = dataclasses.replace(AC, pointmass=scaled_pm)
    fixed_backend = PointMassBackend(scaled_ac, n=n, disturbance=wind, twin="lagged")
    fixed = UAVGoalVecEnv(n, mission=FAR, config=fixed_cfg, seed=2, backend=fixed_backend)
    zero = Randomization(
        enabled=True,
        wind_mps=(12.0, 12.0),
        wind_from_deg=(230.0, 230.0),
        turbulence=("moderate",),
        reseed_turbulence=False,
        **{k: (v, v) for k, v in scales.items()},
    )
    rand = UAVGoalVecEnv(
        n, mission=FAR, seed=2, config=dataclasses.replace(fixed_cfg, disturbance=Disturbance(seed=5), randomize=zero)
    )
    a, b = fixed.reset(), rand.reset()
    assert np.array_equal(a, b)
    fa, ea = _fly(fixed, 100)  # 100 steps, time limit 40: two autoresets per aircraft
    fb, eb = _fly(rand, 100)
    assert len(ea) == len(eb) == 2 * n
    assert np.array_equal(fa, fb), f"max |diff| {np.abs(fa - fb).max():.3e}"
    for f in ("north_m", "east_m", "airspeed_mps", "gust_down_mps", "bank_rad", "load_factor", "thrust_n"):
        assert np.array_equal(fixed.core.backend.get(f), rand.core.backend.get(f)), f
    assert all(e["wind_mps"] == 12.0 and e["turbulence"] == "moderate" and e["cd0_scale"] == 1.2 for e in eb)


@pytest.mark.parametrize(
    "env, match",
    [
        ({"randomize": {"enabled": True, "wind_mps": [10.0, 5.0]}}, "wind_mps"),
        (
            {"randomize": {"enabled": True, "turbulence": ["light", "gale"], "turbulence_probabilities": [0.5, 0.5]}},
            "turbulence",
        ),
        ({"randomize": {"enabled": True, "turbulence": ["light"], "turbulence_probabilities": [0.5]}}, "summing to 1"),
        ({"randomize": {"enabled": True, "cd0_scale": [0.0, 1.2]}}, "cd0_scale"),
        ({"randomize": {"enabled": True, "bank_time_constant_scale": [0.7, 1.3]}}, "twin='lagged'"),
        ({"randomize": {"enabled": True}, "disturbance": {"wind_mps": 5.0}}, "both set the wind"),
        ({"randomize": {"enabled": True}, "dynamics": "jsbsim"}, "point mass only"),
        ({"randomize": {"enabled": True, "wind": [0, 1]}}, "unknown key"),
    ],
)
def test_bad_randomize_tables_are_one_line_config_errors(env, match):
    with pytest.raises(ConfigError, match=match) as e:
        make_env_config(env)
    assert "\n" not in str(e.value)


def test_full_robust_config_trains_and_logs_the_draws(tmp_path):
    """curriculum/full_robust.toml at budget 0.001 (tiny networks, 8 aircraft): trains, logs the draws per episode."""
    from harness.train import EPISODE_COLUMNS, Trainer, load_train_config

    cfg = load_train_config(REPO_ROOT / "curriculum" / "full_robust.toml", seed=0, budget="0.001")
    env = make_env_config(cfg.env)
    assert env.twin == "lagged" and env.randomize == ROBUST
    full = load_train_config(REPO_ROOT / "curriculum" / "full.toml", seed=0, budget="0.001")
    assert cfg.curriculum == full.curriculum and cfg.algo == full.algo, "full_robust must train full.toml's curriculum"
    assert {k: v for k, v in cfg.env.items() if k not in ("twin", "randomize")} == full.env
    tiny_algo = dataclasses.replace(
        cfg.algo, n_steps=32, batch_size=128, n_epochs=1, net_arch=(16, 16), rnd_net_arch=(16,), rnd_output_dim=8
    )
    tiny_algo = dataclasses.replace(tiny_algo, sil_batch_size=32, sil_min_buffer_size=16, rnd_obs_warmup_steps=2)
    stages = tuple(dataclasses.replace(s, max_episode_steps=40) for s in cfg.curriculum.stages)
    cfg = dataclasses.replace(
        cfg, n_envs=8, algo=tiny_algo, curriculum=dataclasses.replace(cfg.curriculum, stages=stages)
    )
    run = tmp_path / "run"
    final = Trainer.create(cfg, run, progress=False).run()
    assert final.is_file()
    with open(run / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == EPISODE_COLUMNS + list(EPISODE_PARAMETER_COLUMNS)
    assert len(rows) >= sum(s.episodes for s in stages)
    wind = np.array([float(r["wind_mps"]) for r in rows])
    assert 0.0 <= wind.min() and wind.max() <= 15.0 and len(set(wind)) == len(wind)
    assert {r["turbulence"] for r in rows} == {"none", "light", "moderate"}
    thrust = np.array([float(r["thrust_scale"]) for r in rows])
    assert 0.8 <= thrust.min() and thrust.max() <= 1.2
    from harness.reporting.io import load_episodes

    assert len(load_episodes(run)) == len(rows)
