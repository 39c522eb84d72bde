"""Test missions: the mission geometry (turns, legs) on hand-made missions, the redrawn scenario 2
against the paper's difficulty rules (issue 9), and the scripted pilot flying every redrawn case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.config import data_dir
from harness.envs.goal_env import make_env_config
from harness.envs.missions import Mission, StartState
from harness.evaluate import evaluate
from harness.missiongeom import (
    final_to_start_m,
    leg_lengths_m,
    max_turn_deg,
    mission_geometry,
    start_turn_deg,
    turn_sign_changes,
    turns_deg,
    wrap_deg,
)
from harness.policies import make_policy
from harness.scenarios import load_scenarios, select_cases
from harness.train import load_train_config

START = StartState()  # (20 km, 0, 5 km) heading north: the start of every test mission


# -- geometry on hand-made missions ----------------------------------------------------------------


def test_turns_of_a_square_are_right_angles():
    # north 10 km, then east, south, west: three right turns of 90 deg, back at the start
    sq = Mission(
        (
            (30_000.0, 0.0, 5_000.0),
            (30_000.0, 10_000.0, 5_000.0),
            (20_000.0, 10_000.0, 5_000.0),
            (20_000.0, 0.0, 5_000.0),
        )
    )
    assert turns_deg(sq, START) == pytest.approx([90.0, 90.0, 90.0])
    assert start_turn_deg(sq, START) == pytest.approx(0.0)
    assert leg_lengths_m(sq, START) == pytest.approx([10_000.0] * 4)
    assert final_to_start_m(sq, START) == pytest.approx(0.0, abs=1e-9)
    mirrored = Mission(tuple((n, -e, h) for n, e, h in sq.goals_m))
    assert turns_deg(mirrored, START) == pytest.approx([-90.0, -90.0, -90.0]), "east is to the right: mirror = left"


def test_start_turn_uses_the_start_heading_and_legs_are_3d():
    m = Mission(((20_000.0, 10_000.0, 5_000.0), (20_000.0, 20_000.0, 5_000.0 + 10_000.0 * math.tan(0.3))))
    east_heading = StartState(heading_deg=90.0)
    assert start_turn_deg(m, START) == pytest.approx(90.0)  # heading north, goal due east: right 90
    assert start_turn_deg(m, east_heading) == pytest.approx(0.0)
    assert turns_deg(m, START) == pytest.approx([0.0])  # a climb does not turn
    assert leg_lengths_m(m, START)[1] == pytest.approx(10_000.0 / math.cos(0.3))
    # turn back on itself (u-turn) and the 180/-180 wrap
    back = Mission(((30_000.0, 0.0, 5_000.0), (25_000.0, 1.0, 5_000.0)))
    assert abs(turns_deg(back, START)[0]) == pytest.approx(180.0, abs=0.02)
    assert wrap_deg(190.0) == pytest.approx(-170.0) and wrap_deg(-180.0) == pytest.approx(180.0)
    assert max_turn_deg(m, START) == pytest.approx(90.0)


def test_turn_sign_changes_counts_reversals():
    assert turn_sign_changes([30.0, 40.0, 20.0]) == 0
    assert turn_sign_changes([30.0, -40.0, 20.0]) == 2
    assert turn_sign_changes([100.0, -10.0, -95.0], min_abs_deg=90.0) == 1


# -- the paper's difficulty rules for scenario 2 (issue 9) ----------------------------------------


def rule_violations(case: str, mission: Mission, start: StartState = START) -> list[str]:
    """Every way ``mission`` breaks the rule of scenario-2 case ``case`` (empty list: it complies).

    a: every subgoal turn right, one >= 120 deg; b: every turn left, one <= -120 deg; c: a turn
    >= 90 deg one way followed later by one >= 90 deg the other way, the first big one to the
    left; d: the same with the first big one to the right; all cases: final goal within 10 km
    of the start, legs 10-45 km, goal altitudes 3-9 km.
    """
    g = mission_geometry(mission, start)
    turns, out = g.turns_deg, []
    if case in ("a", "b"):
        sign = 1.0 if case == "a" else -1.0
        if not all(sign * t > 0 for t in turns):
            out.append(f"case {case}: not every turn goes {'right' if sign > 0 else 'left'}: {turns}")
        if not any(sign * t >= 120.0 for t in turns):
            out.append(f"case {case}: no turn of 120 deg or more: {turns}")
    else:
        first_sign = -1.0 if case == "c" else 1.0
        big = [k for k, t in enumerate(turns) if first_sign * t >= 90.0]
        if not (big and any(-first_sign * t >= 90.0 for t in turns[big[0] + 1 :])):
            out.append(f"case {case}: no turn >= 90 deg one way followed by one >= 90 deg the other way: {turns}")
    if g.final_to_start_m > 10_000.0:
        out.append(f"case {case}: final goal {g.final_to_start_m:.0f} m from the start (> 10 km)")
    bad_legs = [x for x in g.leg_lengths_m if not 10_000.0 <= x <= 45_000.0]
    if bad_legs:
        out.append(f"case {case}: legs outside 10-45 km: {bad_legs}")
    if not (3_000.0 <= g.altitude_min_m and g.altitude_max_m <= 9_000.0):
        out.append(f"case {case}: altitudes outside 3-9 km: {g.altitude_min_m}-{g.altitude_max_m}")
    return out


SCENARIOS = load_scenarios()


@pytest.mark.parametrize("case", ["a", "b", "c", "d"])
def test_redrawn_scenario2_meets_the_paper_difficulty(case):
    mission = SCENARIOS["scenario2"][case]
    assert rule_violations(case, mission) == []


def test_rules_reject_missions_that_break_them():
    gentle = SCENARIOS["scenario2_gentle"]
    # today's easier round trips break the rule they were once drawn for (no 120-deg turn, no reversal)
    assert any("120 deg" in v for v in rule_violations("a", gentle["a"]))
    assert any("other way" in v for v in rule_violations("c", gentle["c"]))
    assert any("other way" in v for v in rule_violations("d", gentle["d"]))
    # a redrawn case with its turns mirrored is no longer case a; a final goal moved away is not a round trip
    a = SCENARIOS["scenario2"]["a"]
    assert any("right" in v for v in rule_violations("a", SCENARIOS["scenario2"]["b"]))
    far = Mission(a.goals_m[:-1] + ((40_000.0, 5_000.0, 5_000.0),))
    assert any("from the start" in v for v in rule_violations("a", far))
    low = Mission(a.goals_m[:-1] + ((26_200.0, 600.0, 2_000.0),))
    assert any("altitudes" in v for v in rule_violations("a", low))


def test_b_and_d_mirror_a_and_c():
    s2 = SCENARIOS["scenario2"]
    for left, right in (("a", "b"), ("c", "d")):
        mirrored = np.asarray(s2[left].goals_m) * [1.0, -1.0, 1.0]
        np.testing.assert_allclose(np.asarray(s2[right].goals_m), mirrored)


def test_gentle_round_trips_keep_the_old_missions():
    """scenario2_gentle is scenario 2 as it was before the redraw (issue 9): same goals, same turns."""
    g = SCENARIOS["scenario2_gentle"]
    assert g["a"].goals_m[0] == (55_000.0, 0.0, 5_000.0) and len(g["c"].goals_m) == 5
    assert [round(t) for t in turns_deg(g["a"], START)] == [53, 88, 88]
    assert [round(t) for t in turns_deg(g["c"], START)] == [-49, -92, -80, -42]


def test_no_test_goal_lies_in_a_stage1_candidate_region():
    """Test goals are places training never put a goal (centre +- noise of every stage-1 candidate)."""
    cand = load_train_config(data_dir("curriculum") / "paper.toml").curriculum.candidates
    half = np.array([cand.noise_north_m, cand.noise_east_m, cand.noise_altitude_m])
    for scen, cases in SCENARIOS.items():
        for case, m in cases.items():
            for g in np.asarray(m.goals_m):
                inside = np.all(np.abs(cand.centres(START) - g) <= half, axis=1)
                assert not inside.any(), f"{scen}/{case} goal {g.tolist()} lies in a stage-1 candidate region"


def test_scripted_pilot_flies_every_redrawn_case():
    """The redrawn missions are flyable: the scripted pilot makes >= 95 % of 40 trials of each case."""
    cfg = make_env_config(max_episode_steps=2000)
    trials, _, _ = evaluate(
        make_policy("scripted"), select_cases(SCENARIOS, ["scenario2"]), 40, cfg, record_trajectories=False
    )
    rate = trials.groupby("case")["success"].mean()
    assert sorted(rate.index) == ["a", "b", "c", "d"]
    assert (rate >= 0.95).all(), rate.to_dict()
