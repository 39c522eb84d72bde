"""Evaluation: the paper's success rule on hand-made trajectories (through a stub backend),
batched vs one-at-a-time trials, errors, and the shipped policy's behaviour."""

import math
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest

from harness.config import ConfigError
from harness.dynamics import STATE_FIELDS, Divergence, DynamicsBackend
from harness.envs import Mission
from harness.envs.goal_env import make_env_config
from harness.evaluate import evaluate, run_case, summarize
from harness.policies import SB3Policy, ScriptedPolicy, make_policy, shipped_policy_path
from harness.scenarios import load_scenarios, select_cases


class ReplayBackend(DynamicsBackend):
    """A stub backend that flies a hand-made list of positions, one per agent step.

    It proves the backend plug-in point: the env and evaluation run unchanged on it.
    """

    name: ClassVar[str] = "replay"

    def __init__(self, path_m, aircraft=None, n=1, agent_dt_s=1.0):
        super().__init__(n, agent_dt_s)
        self.path = np.asarray(path_m, dtype=float)
        self.k = 0
        self.values = {f: np.zeros(n) for f in STATE_FIELDS}

    def _put(self):
        p = self.path[min(self.k, len(self.path) - 1)]
        self.values["north_m"][:], self.values["east_m"][:], self.values["altitude_m"][:] = p
        self.values["airspeed_mps"][:] = 250.0
        self.values["fuel_kg"][:] = 1000.0
        self.values["mass_kg"][:] = 10_000.0
        self.values["load_factor"][:] = 1.0

    def reset(self, index, initial):
        self.k = 0
        self._put()

    def step(self, thrust_n, bank_rad, load_factor):
        self.k += 1
        self._put()
        return np.zeros(self.n, np.int8)

    def get(self, name):
        return self.values[name]


G1, G2, FINAL = (40_000.0, 0.0, 5_000.0), (60_000.0, 10_000.0, 5_000.0), (80_000.0, 0.0, 5_000.0)
MISSION = Mission((G1, G2, FINAL), name="handmade")


def _line(*points, step_m=250.0):
    """Straight segments through ``points`` sampled every ``step_m``."""
    out = []
    for a, b in zip(points[:-1], points[1:]):
        a, b = np.array(a), np.array(b)
        n = max(1, int(np.linalg.norm(b - a) / step_m))
        out += [a + (b - a) * t for t in np.arange(n) / n]
    out.append(np.array(points[-1]))
    return np.array(out)


def _fly(path, backend_class=ReplayBackend):
    cfg = make_env_config(max_episode_steps=len(path) + 5)
    rows, _ = run_case(
        ScriptedPolicy(),
        MISSION,
        [0],
        cfg,
        scenario="handmade",
        case="x",
        backend=backend_class(path),
        record_trajectories=False,
    )
    return rows[0]


START = (20_000.0, 0.0, 5_000.0)


def test_success_when_reached_in_order():
    r = _fly(_line(START, G1, G2, FINAL))
    assert r["success"] and r["reached_mask"] == "111" and r["termination_reason"] == "success"
    assert r["subgoals_reached"] == 2


def test_out_of_order_visit_does_not_count():
    # Visit G2 first (G1 is active: nothing is reached), then G1 (reached), then fly straight
    # to the final goal, 10 km from G2 (active now, never reached): goals only count in order.
    r = _fly(_line(START, (30_000.0, 20_000.0, 5_000.0), G2, G1, FINAL))
    assert r["reached_mask"] == "100", r
    assert not r["final_reached"] and not r["success"] and r["termination_reason"] == "time_limit"


def test_missed_subgoal_fails_the_mission():
    r = _fly(_line(START, (40_000.0, 4_000.0, 5_000.0), G2, FINAL))  # passes G1 at 4 km: missed
    assert r["reached_mask"] == "011" and r["final_reached"] and not r["success"]


def test_final_reached_without_subgoals_fails():
    # both subgoals passed 4 km off (skipped), then the final goal reached: not a success
    r = _fly(_line(START, (40_000.0, 4_000.0, 5_000.0), (60_000.0, 14_000.0, 5_000.0), FINAL))
    assert r["reached_mask"] == "001" and r["final_reached"] and r["subgoals_reached"] == 0
    assert not r["success"] and r["termination_reason"] == "success"


class _OverloadAtStep3(ReplayBackend):
    """The replay, with the backend flagging an overload at the third step."""

    def step(self, thrust_n, bank_rad, load_factor):
        codes = super().step(thrust_n, bank_rad, load_factor)
        if self.k == 3:
            codes[:] = Divergence.OVERLOAD
        return codes


def test_trial_rows_name_the_backend_flag_that_ended_the_flight():
    assert _fly(_line(START, G1, G2, FINAL))["termination_detail"] == ""
    r = _fly(_line(START, G1, G2, FINAL), _OverloadAtStep3)
    assert (r["termination_reason"], r["termination_detail"], r["time_s"]) == ("diverged", "overload", 3.0)


def test_batched_evaluation_equals_one_at_a_time():
    cfg = make_env_config(max_episode_steps=2000)
    cases = select_cases(load_scenarios(), ["scenario2/c"])
    seeds = [5, 6, 7]
    pol = ScriptedPolicy()
    batched, _ = run_case(pol, cases[0][2], seeds, cfg, scenario="scenario2", case="c", record_trajectories=False)
    single = []
    for s in seeds:
        single += run_case(pol, cases[0][2], [s], cfg, scenario="scenario2", case="c", record_trajectories=False)[0]
    b = pd.DataFrame(batched).drop(columns="trial").sort_values("seed").reset_index(drop=True)
    o = pd.DataFrame(single).drop(columns="trial").sort_values("seed").reset_index(drop=True)
    pd.testing.assert_frame_equal(b, o)
    assert len(set(b["path_length_m"])) == 3, "seeds perturb the initial state"


def test_trial_count_and_names_are_validated():
    cfg = make_env_config()
    cases = select_cases(load_scenarios(), ["scenario1/a"])
    with pytest.raises(ConfigError, match="trials=0 must be an integer >= 1"):
        evaluate(ScriptedPolicy(), cases, 0, cfg)
    with pytest.raises(ConfigError, match="unknown scenario 'scenario9'"):
        select_cases(load_scenarios(), ["scenario9"])
    with pytest.raises(ConfigError, match="unknown case 'z' of 'scenario2'"):
        select_cases(load_scenarios(), ["scenario2/z"])
    with pytest.raises(ConfigError, match="policy file 'nope.zip' does not exist"):
        make_policy("nope.zip")


def test_incompatible_policy_file_is_rejected(tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="could not be loaded as an SB3 policy"):
        SB3Policy(bad)


def test_summary_has_wilson_intervals():
    cfg = make_env_config()
    t, _, _ = evaluate(
        ScriptedPolicy(), select_cases(load_scenarios(), ["scenario1/a"]), 4, cfg, record_trajectories=False
    )
    s = summarize(t)
    assert s.loc[0, "trials"] == 4 and s.loc[0, "successes"] == 4
    assert s.loc[0, "ci_low"] == pytest.approx(0.5101, abs=1e-4) and s.loc[0, "ci_high"] == pytest.approx(1.0)


def _fewest_successes(n: int, p: float, alpha: float = 0.01) -> int:
    """Largest k with P(X < k) <= alpha for X ~ Binomial(n, p): fewer successes than k means the rate fell below p."""
    cdf, k = 0.0, 0
    while k < n and cdf + math.comb(n, k) * p**k * (1 - p) ** (n - k) <= alpha:
        cdf += math.comb(n, k) * p**k * (1 - p) ** (n - k)
        k += 1
    return k


def test_fewest_successes_threshold():
    assert _fewest_successes(8, 0.963) == 6  # P(X <= 5) = 0.3 %, P(X <= 6) = 3.3 %
    assert _fewest_successes(8, 0.5) == 1 and _fewest_successes(8, 0.0) == 0


@pytest.mark.skipif(not shipped_policy_path().is_file(), reason="no shipped policy in this checkout")
def test_shipped_policy_completes_a_scenario1_mission():
    """Behavioural regression test of the shipped policy (fast: 8 trials of one mission).

    The card's measured Wilson lower bound for scenario1/a (100/100 trials, ci_low 0.963) sets
    the bar: 8 trials of a policy that good give fewer than 6 successes with probability < 1 %.
    """
    pol = make_policy("shipped")
    measured = {(r["scenario"], r["case"]): r for r in pol.card["measured"]["per_case"] if r["backend"] == "pointmass"}
    need = _fewest_successes(8, measured[("scenario1", "a")]["ci_low"])
    assert need >= 6, f"the card's scenario1/a lower bound {measured[('scenario1', 'a')]} sets too low a bar"
    cfg = make_env_config(obs_mode=pol.card["obs_mode"], max_episode_steps=2000)
    rows, _ = run_case(
        pol,
        load_scenarios()["scenario1"]["a"],
        list(range(8)),
        cfg,
        scenario="scenario1",
        case="a",
        record_trajectories=False,
    )
    wins = sum(r["success"] for r in rows)
    assert wins >= need, f"{wins}/8 successes, need {need}: {[r['termination_reason'] for r in rows]}"
    for r in rows:
        assert r["success"] == (r["reached_mask"] == "1" * (r["n_subgoals"] + 1))
        if r["success"]:
            assert r["termination_reason"] == "success"


def test_progress_prints_missions_done_and_an_eta_per_batch(capsys):
    """Issue 11 item 1: long JSBSim evaluations say how far they are and how long is left."""
    from harness.evaluate import progress_eta

    assert progress_eta(128, 320, 120.0) == "128/320 missions done, 2.0 min elapsed, ETA 3.0 min"
    cases = select_cases(load_scenarios(), ["scenario1/a"])
    evaluate(
        ScriptedPolicy(),
        cases,
        3,
        make_env_config(max_episode_steps=30),
        record_trajectories=False,
        progress=True,
        batch_size=2,
    )
    err = capsys.readouterr().err
    assert "batch 1/2" in err and "2/3 missions done" in err and "3/3 missions done" in err and "ETA 0.0 min" in err
