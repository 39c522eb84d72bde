"""``bench train``: like-with-like measurements and the per-section profile (tiny config, a few seconds)."""

from __future__ import annotations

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
    # RND and SIL are on in the tiny config (SIL's update may have nothing to replay yet)
    assert all(us[s] > 0 for s in SECTIONS if s != "sil_update") and us["sil_update"] >= 0
    plain = res["plain_ppo_t1"]["profile_us_per_step"]
    assert plain["rnd_rollout"] == plain["sil_store"] == plain["sil_update"] == 0
    assert plain["env_step"] > 0 and plain["ppo_update"] > 0 and plain["policy_inference"] > 0
    assert res["harness_vs_best_plain_ppo"] == pytest.approx(
        res["best_harness_steps_per_s"] / res["best_plain_ppo_steps_per_s"]
    )
    assert res["harness_at_config_threads_vs_best_plain_ppo"] == pytest.approx(res["harness_vs_best_plain_ppo"])
    assert "trainer / best plain PPO" in format_bench_train(res)
