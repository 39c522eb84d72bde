"""``reproduce``'s printed tables from synthetic result folders (no training): one Table-1 row per
policy label with the paper's rows beside, per-seed rows, random-mission tables with the scripted
pilot beside, the folder filter by scenario file, and its new options' errors."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from harness.cli import main
from harness.reproduce import print_tables, random_missions_per_count, result_folders

RATES = {"scenario1": 1.0, "scenario2": 0.5}


def _trials(policy: str, seed: int, n: int = 4, stage: str = "final", ok_s2: float = 0.5) -> pd.DataFrame:
    """n trials per case of scenario1 a-c and scenario2 a-d, plus 10 hard random missions with 1-2 subgoals."""
    rows = []
    cases = [("scenario1", c) for c in "abc"] + [("scenario2", c) for c in "abcd"]
    for scen, case in cases:
        for t in range(n):
            ok = t < (n if scen == "scenario1" else int(round(ok_s2 * n)))
            rows.append(dict(scenario=scen, case=case, n_subgoals=3, success=ok, max_turn_deg=100.0, trial=t))
    for j in range(10):
        k = 1 + j % 2
        rows.append(
            dict(
                scenario="random_hard",
                case=f"n{k}_{j}",
                n_subgoals=k,
                success=j % 3 != 0,
                max_turn_deg=17.0 * j,
                trial=0,
            )
        )
    df = pd.DataFrame(rows)
    df["reached_mask"] = ["1" * (k + 1) if s else "0" * (k + 1) for k, s in zip(df["n_subgoals"], df["success"])]
    df = df.assign(
        backend="pointmass",
        aircraft="f16",
        policy=policy,
        policy_stage=stage,
        seed=1000 * seed,
        subgoals_reached=0,
        final_reached=df["success"],
        time_s=1.0,
        path_length_m=1.0,
        fuel_used_kg=1.0,
        termination_reason=np.where(df["success"], "success", "ground"),
    )
    df["return"] = 0.0
    return df


def _folder(root, name, df, train_seed, sha="abc"):
    f = root / name
    f.mkdir(parents=True)
    df.to_parquet(f / "trials.parquet", index=False)
    (f / "meta.json").write_text(json.dumps({"train_seed": train_seed, "request": {"scenarios_sha256": sha}}))
    return f


def test_table1_has_one_row_per_label_and_seed(tmp_path):
    folders = [
        _folder(tmp_path, "full_curriculum_s0", _trials("full:curriculum", 0, ok_s2=1.0), 0),
        _folder(tmp_path, "full_curriculum_s1", _trials("full:curriculum", 1, ok_s2=0.5), 1),
        _folder(tmp_path, "paperobs_curriculum_s0", _trials("paperobs:curriculum", 0, ok_s2=0.25), 0),
        _folder(tmp_path, "paperobs_baseline_s0", _trials("paperobs:baseline", 0, ok_s2=0.0), 0),
        _folder(tmp_path, "scripted", _trials("scripted", 0, ok_s2=1.0), None),
        _folder(tmp_path, "old", _trials("curriculum", 0), 0, sha="other"),
    ]
    shown = result_folders(tmp_path, "abc")
    assert [f.name for f in shown] == sorted(f.name for f in folders[:5])
    text = print_tables(shown)
    t1 = text.split("\n\n")[0].splitlines()
    rows = [ln.split("  ")[0] for ln in t1[2:]]
    assert rows == [
        "paper: Goal-Conditioned Only",
        "paper: Our Method",
        "this project: full:curriculum",
        "this project: paperobs:curriculum",
        "this project: paperobs:baseline",
        "this project: scripted",
    ]
    full = next(ln for ln in t1 if ln.startswith("this project: full:curriculum"))
    assert "100.0" in full and " 75.0 " in full and "n=16" in full  # seeds pooled: 8 + 4 of 16 on scenario2 c, d
    seed_lines = [ln for ln in text.splitlines() if " seed " in ln and ln.startswith(("full", "paperobs"))]
    assert [ln.split("  ")[0] for ln in seed_lines] == [
        "full:curriculum seed 0",
        "full:curriculum seed 1",
        "paperobs:curriculum seed 0",
        "paperobs:baseline seed 0",
    ]
    assert "full:curriculum (2 seeds)" in text
    # random missions: by subgoal count and by max-turn bin, the scripted pilot beside the policies
    sub = text[text.index("Random missions 'hard': success (%) [Wilson 95% CI] by subgoals") :].splitlines()
    assert sub[1].split()[1:] == ["full:curriculum", "paperobs:baseline", "paperobs:curriculum", "scripted"]
    assert sub[2].split()[0] == "1" and "n=10" in sub[2]  # 5 missions x 2 seeds of full:curriculum
    assert "by max turn (deg)" in text and "150-180" in text


def test_random_missions_scale_with_trials():
    assert random_missions_per_count(100) == 300 and random_missions_per_count(30) == 90
    assert random_missions_per_count(1) == 10


@pytest.mark.parametrize(
    "argv, phrase",
    [
        (["reproduce", "--label", "a/b"], "--label 'a/b'"),
        (["reproduce", "--config", "nope.toml"], "config file 'nope.toml' does not exist"),
        (["reproduce", "--baseline-config", "nope.toml"], "config file 'nope.toml' does not exist"),
    ],
)
def test_bad_options_fail_before_training(argv, phrase, capsys, tmp_path):
    assert main(argv + ["--runs-dir", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 2
    assert phrase in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
