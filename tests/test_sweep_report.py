"""``report --sweep``: ablation pages drawn from a sweep folder's tables only (hand-made tables, no training)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.commands.report import add_arguments as add_report_arguments
from harness.commands.report import run as run_report
from harness.reasons import SUBGOAL_MISSED
from harness.reporting import SchemaError
from harness.reporting.sweep import build_sweep_report

#: successes out of 10 trials per case, by (obs_mode, curriculum, seed): full + paper is best, seeds differ
RATES = {
    ("paper", "baseline"): (1, 3),
    ("paper", "paper"): (2, 8),
    ("full", "baseline"): (9, 9),
    ("full", "paper"): (10, 7),
}


def make_sweep_folder(root: Path) -> Path:
    out = root / "sw"
    (out / "cells").mkdir(parents=True)
    axes = [
        {"key": "env.obs_mode", "values": ["paper", "full"]},
        {"key": "curriculum", "values": ["baseline", "paper"]},
        {"key": "seed", "values": [0, 1]},
    ]
    cells, rows, eps, states = [], [], [], []
    for obs, cur, seed in itertools.product(["paper", "full"], ["baseline", "paper"], [0, 1]):
        cid = f"obs_mode-{obs}_curriculum-{cur}_seed-{seed}"
        ax = {"env.obs_mode": obs, "curriculum": cur, "seed": seed}
        cells.append({"id": cid, "axes": ax, "config": cur, "seed": seed, "budget": "paper", "evaluations": ["t"]})
        k = RATES[(obs, cur)][seed]
        for scen, case, n_sub in [("scenario2", "a", 3), ("scenario2", "b", 3), ("random", "n1_0", 1)]:
            rows.append(
                {
                    "sweep": "sw",
                    "cell": cid,
                    **ax,
                    "config": cur,
                    "evaluation": "t",
                    "backend": "pointmass",
                    "policy_stage": "final",
                    "scenario": scen,
                    "case": case,
                    "n_subgoals": n_sub,
                    "trials": 10,
                    "successes": k,
                    "success_rate": k / 10,
                    "ci_low": 0.0,
                    "ci_high": 1.0,
                    "train_wall_s": 100.0,
                    "train_timesteps": 1000,
                    "train_episodes": 50,
                    "eval_wall_s": 1.0,
                }
            )
        n = 200
        eps.append(
            pd.DataFrame(
                {
                    "cell": cid,
                    "env.obs_mode": obs,
                    "curriculum": cur,
                    "seed": seed,
                    "episode": np.arange(n),
                    "timesteps": np.arange(n) * 100,
                    "wall_s": np.arange(n) * 0.1,
                    "stage": "stage1",
                    "stage_index": 0,
                    "success": np.arange(n) % 10 < k,
                    "subgoals_reached": 1,
                    "n_goals": 1,
                    "return": 1.0,
                    "length": 100,
                    "termination_reason": "goal_reached",
                }
            )
        )
        states.append(
            {
                "cell": cid,
                **ax,
                "state": "done",
                "timesteps": 20000,
                "train_wall_s": 100.0,
                "evals_done": 1,
                "evals_total": 1,
                "error": "",
            }
        )
    (out / "sweep.json").write_text(
        json.dumps({"name": "sw", "description": "test", "axes": axes, "cells": cells, "evaluations": []})
    )
    pd.DataFrame(rows).to_parquet(out / "results.parquet", index=False)
    pd.concat(eps, ignore_index=True).to_parquet(out / "episodes.parquet", index=False)
    pd.DataFrame(states).to_csv(out / "cells.csv", index=False)
    # failures: per cell, half of scenario 2's failed trials hit the ground, half skipped a subgoal; random: fuel
    why = []
    for row in rows:
        fails = row["trials"] - row["successes"]
        split = [("ground", fails // 2), (SUBGOAL_MISSED, fails - fails // 2)] if row["scenario"] == "scenario2" else []
        for reason, n in split or [("fuel", fails)]:
            if n:
                why.append(
                    {k: row[k] for k in ("sweep", "cell", "env.obs_mode", "curriculum", "seed")}
                    | {
                        "evaluation": "t",
                        "backend": "pointmass",
                        "policy_stage": "final",
                        "scenario": row["scenario"],
                        "reason": reason,
                        "failures": n,
                        "trials": 10,
                    }
                )
    # one row per (cell, scenario, reason), as merge_results writes it
    w = pd.DataFrame(why).groupby([c for c in why[0] if c not in ("failures", "trials")], as_index=False)
    w.agg(failures=("failures", "sum"), trials=("trials", "sum")).to_parquet(out / "reasons.parquet", index=False)
    return out


def test_sweep_pages_pool_per_axis_value_and_show_the_seed_spread(tmp_path):
    sweep = make_sweep_folder(tmp_path)
    summary = build_sweep_report(sweep, tmp_path / "rep")
    names = [r.name for r in summary.figures]
    assert names == [
        "10_sweep_title",
        "11_success_by_env.obs_mode",
        "11_success_by_curriculum",
        "12_success_by_combination",
        "13_learning_curves",
        "14_failure_reasons",
    ]
    assert all(r.png.stat().st_size > 10_000 for r in summary.figures) and summary.pdf.is_file()
    obs = pd.read_csv(tmp_path / "rep" / "11_success_by_env.obs_mode.csv")
    s2 = obs[obs["column"] == "scenario2 a-b"].set_index("env.obs_mode")
    # obs_mode=full pools (9 + 9 + 10 + 7) successes per case over 2 cases: 70 of 80 trials
    assert s2.loc["full", "successes"] == 70 and s2.loc["full", "trials"] == 80
    assert s2.loc["full", "success_rate"] == pytest.approx(70 / 80)
    assert s2.loc["full", "ci_low"] < 70 / 80 < s2.loc["full", "ci_high"]
    assert s2.loc["paper", "cell_rate_min"] == pytest.approx(0.1) and s2.loc["paper", "n_cells"] == 4
    assert set(obs["column"]) == {"scenario2 a-b", "random 1 sg"}  # cases a, b: the "complex" column
    combo = pd.read_csv(tmp_path / "rep" / "12_success_by_combination.csv")
    pick = (combo["column"] == "scenario2 a-b") & (combo["combination"] == "obs_mode=paper, curriculum=paper")
    r = combo[pick].iloc[0]
    assert (r["cell_rate_min"], r["cell_rate_max"], r["n_seeds"]) == (pytest.approx(0.2), pytest.approx(0.8), 2)
    curves = pd.read_csv(tmp_path / "rep" / "13_learning_curves.csv")
    assert curves["cell"].nunique() == 8 and curves.groupby("cell").size().max() <= 250
    last = curves.groupby("cell")["success_rate_rolling"].last()
    assert last["obs_mode-full_curriculum-paper_seed-0"] == pytest.approx(1.0)
    table = pd.read_csv(tmp_path / "rep" / "cells_success.csv").set_index("cell")
    assert list(table.columns[:5]) == ["env.obs_mode", "curriculum", "seed", "scenario2 a-b", "random 1 sg"]
    assert table.loc["obs_mode-paper_curriculum-paper_seed-1", "scenario2 a-b"] == 80.0  # 8 of 10 per case
    assert table.loc["obs_mode-paper_curriculum-paper_seed-1", "trials_scenario2 a-b"] == 20
    assert table.index[0] == "obs_mode-paper_curriculum-baseline_seed-0"  # sweep file order
    why = pd.read_csv(tmp_path / "rep" / "14_failure_reasons.csv", keep_default_na=False)
    # obs paper, curriculum paper, seed 0: 2 of 10 per case succeed, so scenario 2 (cases a, b) fails 16 of 20
    w = why[(why["cell"] == "obs_mode-paper_curriculum-paper_seed-0") & (why["scenario"] == "scenario2")]
    assert dict(zip(w["reason"], w["failures"])) == {"ground": 8, SUBGOAL_MISSED: 8}
    assert (w["trials"] == 20).all() and w["fraction"].sum() == pytest.approx(16 / 20)
    clean = why[(why["cell"] == "obs_mode-full_curriculum-paper_seed-0") & (why["scenario"] == "scenario2")]
    assert clean[["reason", "failures"]].values.tolist() == [["", 0]]  # no failed trial: still listed


def test_report_cli_with_sweep_and_its_errors(tmp_path, capsys):
    import argparse

    sweep = make_sweep_folder(tmp_path)
    parser = add_report_arguments(argparse.ArgumentParser())
    assert run_report(parser.parse_args(["--sweep", str(sweep), "--out", str(tmp_path / "r")])) == 0
    assert (tmp_path / "r" / "results.csv").is_file()
    assert run_report(parser.parse_args(["--sweep", str(sweep), str(sweep), "--out", str(tmp_path / "r")])) == 2
    assert "drop the RESULTS folders" in capsys.readouterr().err
    with pytest.raises(SchemaError, match="not a sweep folder"):
        build_sweep_report(tmp_path, tmp_path / "r2")
