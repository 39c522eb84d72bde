"""``uav-harness missions``: the JSON object on the scenario file (keys and values), the missions it
shows for a curriculum stage and a random preset (the same ones training and evaluation use),
the top-view plot and its bad-input errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness.cli import main
from harness.config import data_dir
from harness.curriculum import StageSampler
from harness.envs.goal_env import make_env_config
from harness.envs.missions import StartState
from harness.missiongeom import final_to_start_m, turns_deg
from harness.missionsets import preset_missions, stage_missions
from harness.scenarios import draw_random_cases, load_scenarios, random_preset
from harness.train import load_train_config

PAPER = str(data_dir("curriculum") / "paper.toml")


def _json(capsys, argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_on_the_scenario_file(capsys):
    out = _json(capsys, ["missions", "--json"])
    scen = load_scenarios()
    labels = [f"{s}/{c}" for s, cases in scen.items() for c in cases]
    assert out["n_missions"] == len(labels) == 11
    assert sorted(out["cases"]) == sorted(labels)
    for label in labels:
        s, c = label.split("/")
        m = scen[s][c]
        assert out["cases"][label]["turns_deg"] == pytest.approx(turns_deg(m, StartState()))
        assert out["cases"][label]["final_to_start_m"] == pytest.approx(final_to_start_m(m, StartState()))
    assert out["cases"]["scenario2/a"]["turns_deg"] == pytest.approx([44.2, 135.0, 54.8], abs=0.1)
    # first turn left: scenario1/a, scenario2/b, scenario2/c, scenario2_gentle/b, /c -> 5 of 11
    assert out["left_first_turn_fraction"] == pytest.approx(5 / 11)
    # turns change sign: scenario1/a, /b, /c, scenario2/c, /d -> 5 of 11 (all have >= 2 turns)
    assert out["reversal_fraction"] == pytest.approx(5 / 11) and out["missions_with_two_turns"] == 11
    maxima = [max(abs(t) for t in [v["start_turn_deg"], *v["turns_deg"]]) for v in out["cases"].values()]
    assert out["max_turn_deg"]["p50"] == pytest.approx(np.percentile(maxima, 50))
    assert set(out["max_turn_deg"]) == {"p10", "p50", "p90"}


def test_table_shows_signed_turns(capsys):
    assert main(["missions"]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if ln.startswith("scenario2/c "))
    assert "-120 +125 +110 +85" in line


def test_stage_missions_are_drawn_by_the_training_sampler(capsys):
    missions, start = stage_missions(PAPER, "stage2_step3", 50, 7)
    cfg = load_train_config(PAPER)
    env = make_env_config(cfg.env)
    sampler = StageSampler(cfg.curriculum.stages[-1], cfg.curriculum.candidates, start=env.start, world=env.world)
    rng = np.random.default_rng(7)
    for _, m in missions:
        assert m.goals_m == sampler.sample(rng).goals_m
    out = _json(
        capsys, ["missions", "--config", PAPER, "--stage", "stage2_step3", "--n", "50", "--seed", "7", "--json"]
    )
    assert out["n_missions"] == 50 and "cases" not in out
    assert out["missions_with_two_turns"] == 50  # 4 goals: 3 subgoal turns each
    lefts = np.mean([turns_deg(m, start)[0] < 0 for _, m in missions])
    assert out["left_first_turn_fraction"] == pytest.approx(lefts)


def test_preset_missions_are_the_evaluated_ones(capsys):
    got = preset_missions("hard", 6, 3, [2, 4])
    env = make_env_config()
    want = draw_random_cases(random_preset("hard"), [2, 4], 6, 3, env.start, env.world)
    assert [lbl for lbl, _ in got] == [f"{s}/{c}" for s, c, _ in want]
    assert [m.goals_m for _, m in got] == [m.goals_m for _, _, m in want]
    out = _json(capsys, ["missions", "--preset", "hard", "--subgoals", "2", "4", "--n", "6", "--seed", "3", "--json"])
    assert out["n_missions"] == 12 and out["n_goals"] == {"3": 6, "5": 6}


def test_plot_writes_png(tmp_path, capsys):
    few, many = tmp_path / "cases.png", tmp_path / "sub" / "many.png"
    assert main(["missions", "--plot", str(few)]) == 0
    assert main(["missions", "--preset", "hard", "--n", "20", "--plot", str(many), "--json"]) == 0
    for p in (few, many):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


@pytest.mark.parametrize(
    "argv, phrase",
    [
        (["missions", "--stage", "stage9"], "is not a stage of"),
        (["missions", "--stage", "stage1", "--preset", "hard"], "choose one"),
        (["missions", "--preset", "nope"], "unknown random-mission preset 'nope'"),
        (
            ["missions", "--preset", "hard", "--n", "0"],
            "--n: 0 is not allowed: missions to draw must be an integer >= 1",
        ),
    ],
)
def test_bad_input_is_one_line(argv, phrase, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert phrase in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
