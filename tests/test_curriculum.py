"""The paper curriculum as data: stage-1 candidates with noise, stage-2 sequences bending home."""

import math

import numpy as np
import pytest

from harness.config import ConfigError
from harness.curriculum import CurriculumState, StageSampler
from harness.envs import StartState
from harness.train import load_train_config

PAPER = "curriculum/paper.toml"


def _cfg():
    return load_train_config(PAPER, budget="paper")


def test_paper_schedule_matches_the_paper():
    cur = _cfg().curriculum
    assert [s.name for s in cur.stages] == ["stage1", "stage2_step1", "stage2_step2", "stage2_step3"]
    assert [s.episodes for s in cur.stages] == [100_000, 50_000, 30_000, 20_000]  # paper 5.2
    assert [s.n_goals for s in cur.stages] == [1, 2, 3, 4]  # paper 4.2: 2, then 3, then 4 goals
    offs = np.array(cur.candidates.offsets_m)
    assert len(offs) == 6 and (offs[:, 1] < 0).sum() == 3 and (offs[:, 1] > 0).sum() == 3  # 3 left, 3 right
    assert (offs[:, 2] > 0).any() and (offs[:, 2] < 0).any()  # spread up and down


def test_quick_budget_and_baseline_config():
    quick = load_train_config(PAPER, budget="quick").curriculum
    assert [s.episodes for s in quick.stages] == [10_000, 5_000, 3_000, 2_000]
    base = load_train_config("curriculum/baseline.toml", budget="paper")
    assert [s.name for s in base.curriculum.stages] == ["stage1"]
    assert base.algo == _cfg().algo and base.env == _cfg().env, "baseline = same algorithm, stage 1 only"
    with pytest.raises(ConfigError, match="--budget 'huge' is not allowed: use one of"):
        load_train_config(PAPER, budget="huge")


def test_stage1_goals_fall_in_their_candidate_regions():
    cur = _cfg().curriculum
    start = StartState()
    s = StageSampler(cur.stages[0], cur.candidates, start=start)
    centres = cur.candidates.centres(start)
    rng = np.random.default_rng(0)
    hits = np.zeros(len(centres), int)
    c = cur.candidates
    for _ in range(3000):
        m = s.sample(rng)
        assert m.n_goals == 1
        g = np.array(m.goals_m[0])
        d = np.abs(centres - g)
        inside = (d[:, 0] <= c.noise_north_m) & (d[:, 1] <= c.noise_east_m) & (d[:, 2] <= c.noise_altitude_m)
        assert inside.sum() == 1, f"goal {g} must lie in exactly one candidate's noise box"
        hits[np.argmax(inside)] += 1
    # every candidate is used, roughly uniformly (1/6 each)
    assert hits.min() > 400, hits
    # the noise really spreads goals: the spread within a region approaches the uniform std w/sqrt(3)
    m = [np.array(s.sample(rng).goals_m[0]) for _ in range(3000)]
    box = np.array([c.noise_north_m, c.noise_east_m, c.noise_altitude_m])
    near0 = np.array([g for g in m if np.all(np.abs(g - centres[0]) <= box)])
    assert near0[:, 0].std() == pytest.approx(c.noise_north_m / math.sqrt(3), rel=0.15)


def _turns(start: StartState, m) -> np.ndarray:
    """Signed turns (rad, + = right) at each subgoal between the incoming and outgoing legs."""
    pts = np.vstack([[start.north_m, start.east_m], np.array(m.goals_m)[:, :2]])
    legs = np.diff(pts, axis=0)
    return np.angle(np.exp(1j * np.diff(np.arctan2(legs[:, 1], legs[:, 0]))))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_stage2_sequences_have_the_length_and_the_turns(k):
    cur = _cfg().curriculum
    stage = cur.stages[k]
    start = StartState()
    s = StageSampler(stage, cur.candidates, start=start)
    rng = np.random.default_rng(k)
    p0 = np.array([start.north_m, start.east_m])
    returns = []
    for _ in range(300):
        m = s.sample(rng)
        assert m.n_goals == stage.n_goals
        pts = np.vstack([p0, np.array(m.goals_m)[:, :2]])
        lengths = np.hypot(*np.diff(pts, axis=0)[1:].T)
        assert np.all(lengths >= stage.leg_length_m[0] - 1) and np.all(lengths <= stage.leg_length_m[1] + 1)
        turns = _turns(start, m)
        lo, hi = np.radians(stage.turn_deg)
        assert np.all(np.abs(turns) >= lo - 1e-9) and np.all(np.abs(turns) <= hi + 1e-9)
        changes = int((np.diff(np.sign(turns)) != 0).sum())
        assert changes <= 1, "the turn direction changes at most once"
        if changes == 0:
            dist = np.hypot(*(pts[1:] - p0).T)
            returns.append(dist[-1] < dist[:-1].max())
    if k == 3:  # 4-goal loops (no reversal) end on the way back: nearer the start than the farthest goal
        assert np.mean(returns) > 0.9, np.mean(returns)


@pytest.mark.parametrize("config", [PAPER, "curriculum/full.toml"])
def test_stage2_turn_direction_is_unbiased_and_reversals_match_the_config(config):
    """Issue 9: over 10,000 missions, left first turns 45-55 %, reversal fraction within 5 points."""
    cur = load_train_config(config, budget="paper").curriculum
    start = StartState()
    for stage in cur.stages[-1:]:  # the last stage: the most turns (the earlier ones share the code path)
        s = StageSampler(stage, cur.candidates, start=start)
        rng = np.random.default_rng(7)
        left = rev = multi = 0
        n = 10_000
        for _ in range(n):
            turns = _turns(start, s.sample(rng))
            left += turns[0] < 0
            if len(turns) >= 2:
                multi += 1
                rev += bool((np.sign(turns) != np.sign(turns[0])).any())
        assert 0.45 <= left / n <= 0.55, (stage.name, left / n)
        assert abs(rev / multi - stage.reversal_fraction) <= 0.05, (stage.name, rev / multi)


def test_legacy_toward_start_rule_is_the_biased_one():
    """The pre-fix rule (kept for old runs) turns left on ~92 % of first turns: what issue 9 found."""
    from dataclasses import replace

    cur = _cfg().curriculum
    stage = replace(cur.stages[2], turn_direction="toward_start")
    s = StageSampler(stage, cur.candidates)
    rng = np.random.default_rng(0)
    left = np.mean([_turns(StartState(), s.sample(rng))[0] < 0 for _ in range(2000)])
    assert left > 0.8


def test_full_curriculum_stages_cover_the_test_distribution():
    cur = load_train_config("curriculum/full.toml", budget="paper").curriculum
    last = cur.stages[-1]
    s = StageSampler(last, cur.candidates)
    rng = np.random.default_rng(3)
    ms = [s.sample(rng) for _ in range(3000)]
    counts = {m.n_goals for m in ms}
    assert counts == set(range(last.n_goals, last.n_goals_max + 1)), counts
    alts = np.concatenate([np.array(m.goals_m)[1:, 2] for m in ms if m.n_goals > 1])
    assert alts.min() >= last.altitude_band_m[0] and alts.max() <= last.altitude_band_m[1]
    assert alts.min() < 3000 and alts.max() > 9000, "goals span the whole altitude band"
    big = np.concatenate([np.abs(_turns(StartState(), m)) for m in ms if m.n_goals > 1])
    assert (big > np.radians(150)).mean() > 0.1, "turns up to 180 deg are trained"


def test_sharp_turn_fraction_adds_turns_near_180_and_leaves_other_configs_unchanged():
    """Issue 9 (curriculum/full_sharp.toml): a quarter of the turns from 150-180 deg more than
    doubles the share above 150 deg; without the option the sampler draws exactly as before
    (the 50th mission of full.toml's last stage, rng seed 11, as sampled before the option existed)."""
    start = StartState()

    def share_above_150(config: str) -> float:
        cur = load_train_config(config, budget="paper").curriculum
        s = StageSampler(cur.stages[-1], cur.candidates, start=start)
        rng = np.random.default_rng(3)
        t = np.concatenate([np.abs(_turns(start, s.sample(rng)))[1:] for _ in range(3000)])
        return float((t > np.radians(150)).mean())

    plain, sharp = share_above_150("curriculum/full.toml"), share_above_150("curriculum/full_sharp.toml")
    assert 0.15 <= plain <= 0.26, plain  # 1/6 drawn, a bit more kept (sharp turns stay inside the box)
    assert sharp >= plain + 0.15, (plain, sharp)  # + 0.25 x (1 - 1/6) drawn
    cur = load_train_config("curriculum/full.toml", budget="paper").curriculum
    s = StageSampler(cur.stages[-1], cur.candidates)
    rng = np.random.default_rng(11)
    ms = [s.sample(rng) for _ in range(50)]
    assert sum(m.n_goals for m in ms) == 201
    assert ms[-1].goals_m[-1] == pytest.approx((86902.66164786395, -38639.33051206641, 4023.5284946473694), abs=1e-6)


def test_bad_stage_values_are_one_line_errors():
    from dataclasses import replace

    stage = _cfg().curriculum.stages[1]
    for kw, phrase in [
        ({"reversal_fraction": 1.5}, "reversal_fraction=1.5 must be in"),
        ({"n_goals_max": 1}, "n_goals_max=1 must be 0"),
        ({"turn_direction": "up"}, "turn_direction='up'"),
        ({"altitude_band_m": (9000.0, 3000.0)}, "altitude_band_m="),
        ({"sharp_turn_fraction": -0.1}, "sharp_turn_fraction=-0.1 must be in"),
        ({"sharp_turn_deg": (170.0, 150.0)}, "sharp_turn_deg="),
    ]:
        with pytest.raises(ConfigError, match=phrase):
            replace(stage, **kw).validate()


def test_budget_promotion_and_success_promotion():
    cfg = load_train_config(PAPER, budget="0.0001").curriculum  # 10, 5, 3, 2 episodes
    st = CurriculumState(cfg)
    done = [st.record(True) for _ in range(10)]
    assert done == [False] * 9 + [True]
    st.advance()
    assert st.stage.name == "stage2_step1" and st.episodes_in_stage == 0
    from dataclasses import replace

    fast = CurriculumState(replace(cfg.scaled(10_000), promotion="success", success_window=20, success_threshold=0.9))
    out = [fast.record(i % 10 != 0) for i in range(40)]  # 90 % success
    assert out.index(True) == 19, "promoted as soon as the 20-episode window reaches 90 %"


def test_curriculum_state_roundtrip_and_mismatch():
    cfg = _cfg().curriculum
    st = CurriculumState(cfg)
    for _ in range(5):
        st.record(True)
    d = st.state_dict()
    st2 = CurriculumState(cfg)
    st2.load_state_dict(d)
    assert st2.state_dict() == d
    other = load_train_config("curriculum/baseline.toml", budget="paper").curriculum
    with pytest.raises(ConfigError, match="differ from the config"):
        CurriculumState(other).load_state_dict(d)


def test_a_stage_can_set_its_own_promotion_threshold():
    from dataclasses import replace

    cfg = load_train_config("curriculum/full.toml", budget="paper").curriculum
    cfg = replace(cfg, success_window=20, stages=tuple(replace(s, episodes=1000) for s in cfg.stages))
    st = CurriculumState(cfg)
    assert [st.record(i != 3) for i in range(20)][-1], "stage 1 promotes at the curriculum's 95 % (19/20)"
    while st.stage_index < len(cfg.stages) - 1:
        st.advance()
    assert cfg.stages[-1].success_threshold == 0.97
    out = [st.record(i % 20 != 0) for i in range(60)]  # every 20-episode window: 19/20 = 95 %, below 0.97
    assert not any(out)
    assert [st.record(True) for _ in range(20)][-1], "100 % over the window reaches 0.97"


def test_recent_success_rate_is_the_window_mean_through_wraps_stage_changes_and_resume():
    from dataclasses import replace

    cfg = replace(load_train_config(PAPER, budget="paper").curriculum, promotion="success", success_window=7)
    st = CurriculumState(cfg)
    seen: list[bool] = []  # this stage's outcomes
    for i, ok in enumerate(np.random.default_rng(0).random(60) < 0.4):
        st.record(bool(ok))
        seen.append(bool(ok))
        assert st.recent_success_rate() == float(np.mean(seen[-7:]))  # the same float as the window's mean
        if i == 30:
            st.advance()  # a new stage starts with an empty window
            assert st.recent_success_rate() == 0.0
            seen = []
    resumed = CurriculumState(cfg)
    resumed.load_state_dict(st.state_dict())
    assert resumed.recent_success_rate() == st.recent_success_rate()
    resumed.record(True)
    assert resumed.recent_success_rate() == float(np.mean([*list(st.recent)[1:], True]))
