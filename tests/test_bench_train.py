"""``bench train``: like-with-like measurements and the per-section profile (tiny config, a few seconds)."""

from __future__ import annotations

import dataclasses

import pytest

from harness.bench_train import SECTIONS, SectionTimer, bench_train, format_bench_train
from tests.tiny_config import write_tiny_config


class _Clock:
    """A fake clock that the work below advances: the timer's arithmetic, without real sleeps."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class _Work:
    def __init__(self, clock: _Clock) -> None:
        self.clock = clock

    def outer(self) -> None:
        self.clock.t += 2.0
        self.inner()
        self.clock.t += 1.0

    def inner(self) -> None:
        self.clock.t += 3.0


def test_section_timer_charges_nested_calls_to_their_own_section():
    clock = _Clock()
    t, w = SectionTimer(clock=clock, cpu_clock=clock), _Work(clock)
    t.wrap(w, "inner", "sil_update")
    t.wrap(w, "outer", "ppo_update")
    w.outer()
    w.inner()
    assert t.wall_s["sil_update"] == 6.0 and t.cpu_s["sil_update"] == 6.0
    assert t.wall_s["ppo_update"] == 3.0  # exclusive of the nested SIL call
    t.reset()
    assert sum(t.wall_s.values()) == 0


def test_bench_train_measures_plain_ppo_and_the_trainer_on_the_same_env(tmp_path):
    cfg = write_tiny_config(tmp_path, n_envs=16, n_steps=16, episodes=None)
    res = bench_train(seconds=0.2, plain_envs=2, threads=(1,), config=cfg)
    for name in ("reference", "plain_ppo_t1", "harness_t1"):
        assert res[name]["steps_per_s"] > 0 and res[name]["steps"] > 0
    assert res["plain_ppo_t1"]["torch_threads"] == 1 and res["n_envs"] == 16 and res["n_steps"] == 16
    prof = res["harness_t1"]["profile_fraction"]
    assert set(prof) == {*SECTIONS, "other"} and sum(prof.values()) == pytest.approx(1.0, abs=1e-3)
    us = res["harness_t1"]["profile_us_per_step"]
    # RND and SIL are on in the tiny config; the SIL replay is filled after the warm-up, so SIL updates run
    assert all(us[s] > 0 for s in SECTIONS)
    # the measurements take turns: one iteration each per round, so all have the same count
    assert len({res[n]["iterations"] for n in ("reference", "plain_ppo_t1", "harness_t1")}) == 1
    assert res["harness_t1"]["steps"] == res["harness_t1"]["iterations"] * 16 * 16
    assert res["harness_vs_best_plain_ppo_per_cpu_s"] == pytest.approx(
        res["harness_t1"]["steps_per_cpu_s"] / res["plain_ppo_t1"]["steps_per_cpu_s"]
    )
    plain = res["plain_ppo_t1"]["profile_us_per_step"]
    assert plain["rnd_rollout"] == plain["sil_store"] == plain["sil_update"] == 0
    assert plain["env_step"] > 0 and plain["ppo_update"] > 0 and plain["policy_inference"] > 0
    assert res["harness_vs_best_plain_ppo"] == pytest.approx(
        res["best_harness_steps_per_s"] / res["best_plain_ppo_steps_per_s"]
    )
    assert res["harness_at_config_threads_vs_best_plain_ppo"] == pytest.approx(res["harness_vs_best_plain_ppo"])
    assert "trainer / best plain PPO" in format_bench_train(res)


def test_bench_train_components_time_the_trainer_with_rnd_and_sil_switched_off_and_alone(tmp_path):
    cfg = write_tiny_config(tmp_path, n_envs=16, n_steps=16, episodes=None)
    res = bench_train(seconds=0.1, plain_envs=2, threads=(1,), config=cfg, components=True)
    prof = {n: res[n]["profile_us_per_step"] for n in ("harness_off_t1", "harness_rnd_t1", "harness_sil_t1")}
    # each variant runs only its own parts: the profile shows which sections it has
    assert prof["harness_off_t1"]["rnd_rollout"] == prof["harness_off_t1"]["sil_update"] == 0
    assert prof["harness_rnd_t1"]["rnd_rollout"] > 0 and prof["harness_rnd_t1"]["sil_update"] == 0
    assert prof["harness_sil_t1"]["rnd_rollout"] == 0 and prof["harness_sil_t1"]["sil_update"] > 0
    us = {n: 1e6 / res[n]["steps_per_s"] for n in res if isinstance(res[n], dict) and "steps_per_s" in res[n]}
    parts = res["component_us_per_step"]
    assert res["component_threads"] == 1
    assert parts["implementation"] == pytest.approx(us["harness_off_t1"] - us["plain_ppo_t1"])
    assert parts["rnd"] == pytest.approx(us["harness_rnd_t1"] - us["harness_off_t1"])
    assert parts["sil"] == pytest.approx(us["harness_sil_t1"] - us["harness_off_t1"])
    assert parts["rnd_and_sil"] == pytest.approx(us["harness_t1"] - us["harness_off_t1"])
    assert parts["plain_ppo"] == pytest.approx(us["plain_ppo_t1"])
    assert "us per env step at 1 threads" in format_bench_train(res)
    # the same parts in arithmetic (harness.algos.cost), and the measured time per multiply-accumulate
    macs = res["linear_macs_per_step"]
    assert macs["method"] > 0 and 0 < macs["ceiling_vs_plain_ppo"] < 1
    assert res["component_ns_per_kmac"]["ppo"] == pytest.approx(1e6 * us["harness_off_t1"] / macs["plain_ppo"])
    assert res["component_ns_per_kmac"]["method"] == pytest.approx(1e6 * parts["rnd_and_sil"] / macs["method"])
    assert res["ceiling_at_ppo_cost_per_mac"] == pytest.approx(
        macs["ceiling_vs_plain_ppo"] * us["plain_ppo_t1"] / us["harness_off_t1"]
    )
    assert "MACs per env step" in format_bench_train(res)
    assert "harness_off_t1" not in bench_train(seconds=0.05, plain_envs=2, threads=(1,), config=cfg)


# -- bench learn --config: to the end of a curriculum ---------------------------------------------------------------


def _easy_gated_config(tmp_path, threshold: float = 0.3, window: int = 10):
    """The tiny config with goals 3 km straight ahead and promotion by success: both stages pass their gate fast."""
    path = write_tiny_config(tmp_path, n_envs=8, episodes=(400, 400))
    stage2 = "max_episode_steps = 80\nleg_length_m = [2500.0, 3000.0]\nturn_deg = [0.0, 10.0]\n"
    text = path.read_text().replace("max_episode_steps = 80\n", stage2)
    text += (
        f'[curriculum]\npromotion = "success"\nsuccess_threshold = {threshold}\nsuccess_window = {window}\n'
        "[curriculum.candidates]\noffsets_m = [[3000.0, 0.0, 0.0]]\nnoise_north_m = 0.0\nnoise_east_m = 0.0\n"
        "noise_altitude_m = 0.0\n"
    )
    path.write_text(text)
    return path


def test_bench_learn_curriculum_reports_each_promotion_and_the_end(tmp_path, capsys):
    import json

    from harness import cli

    cfg = _easy_gated_config(tmp_path)
    run = tmp_path / "run"
    assert cli.main(["bench", "learn", "--config", str(cfg), "--seed", "3", "--out", str(run), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert (run / "final_policy.zip").is_file()  # --out keeps an ordinary run folder
    assert res["seed"] == 3 and res["n_envs"] == 8 and res["torch_threads"] == 1 and res["cpu_count"] >= 1
    assert isinstance(res["cpu_simd"], list) and res["torch_cpu_capability"]  # which kernels made the numbers
    assert res["config"] == str(cfg) and res["promotion"] == "success"
    proms = res["promotions"]
    assert [p["stage"] for p in proms] == ["stage1", "stage2_step1"] and [p["stage_index"] for p in proms] == [0, 1]
    assert all(p["success_gate_met"] and not p["budget_spent"] for p in proms)
    assert all(p["recent_success_rate"] >= 0.3 for p in proms)
    assert 0 < proms[0]["timesteps"] < proms[1]["timesteps"] <= res["timesteps"]
    assert 0 < proms[0]["wall_s"] <= proms[1]["wall_s"] <= res["wall_s"]
    assert proms[0]["episodes"] == proms[0]["episodes_in_stage"] < proms[1]["episodes"]
    assert res["reached"] is True
    assert res["timesteps_to_end"] == proms[-1]["timesteps"] and res["wall_to_end_s"] == proms[-1]["wall_s"]
    assert res["cpu_s"] > 0 and res["cpu_per_wall"] > 0
    # the episode log agrees: the promotion is stage 1's last counted episode, after a window at the gate
    import pandas as pd

    stage1 = pd.read_csv(run / "episodes.csv").query("stage == 'stage1'").iloc[: proms[0]["episodes_in_stage"]]
    assert stage1["timesteps"].iloc[-1] == proms[0]["timesteps"]
    assert stage1["success"].iloc[-10:].mean() == pytest.approx(proms[0]["recent_success_rate"])


def test_bench_learn_curriculum_ends_not_reached_when_a_budget_runs_out(tmp_path):
    from harness.bench_train import bench_learn_curriculum

    cfg = write_tiny_config(tmp_path, n_envs=8, episodes=(16, 8))  # budget promotion, goals out of reach
    res = bench_learn_curriculum(cfg, seed=0)
    assert [p["budget_spent"] for p in res["promotions"]] == [True, True]
    assert not any(p["success_gate_met"] for p in res["promotions"])
    assert res["reached"] is False and res["run_dir"] is None
    assert res["promotions"][1]["episodes"] == 24 and res["timesteps_to_end"] == res["promotions"][1]["timesteps"]


def test_fill_sil_replay_fills_the_trainer_replay_to_capacity():
    from harness.algos import AlgoConfig, build_model
    from harness.bench_train import _fill_sil_replay
    from tests.toy_envs import GoalLineVecEnv

    cfg = AlgoConfig(n_steps=8, batch_size=32, n_epochs=1, net_arch=(8,), rnd=False, sil_buffer_size=100)
    cfg = dataclasses.replace(cfg, sil_min_buffer_size=1)
    model = build_model(GoalLineVecEnv(4, size=10, max_steps=50, obs_dim=6, n_actions=3), cfg, seed=0)
    model.learn(32)
    _fill_sil_replay(model)
    assert model.sil_buffer is not None and model.sil_buffer.size == 100
