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
        "15_curriculum_gates",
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


#: cells of make_sweep_folder given a resolved config and a hand-made training log below
GATED, BUDGET, RUNNING = (
    "obs_mode-full_curriculum-paper_seed-0",
    "obs_mode-full_curriculum-baseline_seed-0",
    "obs_mode-full_curriculum-paper_seed-1",
)


def _resolved_config(promotion: str, stages: list[tuple[str, int, float]]) -> str:
    """The curriculum part of a cell's config.resolved.toml (caps as written there: already budget-scaled)."""
    text = f'budget = "0.4"\nbudget_scale = 0.4\n\n[curriculum]\npromotion = "{promotion}"\n'
    text += "success_threshold = 0.8\nsuccess_window = 10\n"
    for name, cap, threshold in stages:
        text += f'\n[[curriculum.stages]]\nname = "{name}"\nepisodes = {cap}\nsuccess_threshold = {threshold}\n'
    return text


def _log(cell: str, rows: list[tuple[int, bool]]) -> pd.DataFrame:
    """A cell's episodes in logging order: (stage_index, success); row i ends at env step 100 (i + 1), 0.5 (i + 1) s."""
    n = len(rows)
    obs, cur, seed = "full", cell.split("curriculum-")[1].split("_")[0], int(cell[-1])
    return pd.DataFrame(
        {
            "cell": cell,
            "env.obs_mode": obs,
            "curriculum": cur,
            "seed": seed,
            "episode": np.arange(n),
            "timesteps": 100 * np.arange(1, n + 1),
            "wall_s": 0.5 * np.arange(1, n + 1),
            "stage": [["stage1", "stage2_step1"][k] for k, _ in rows],
            "stage_index": [k for k, _ in rows],
            "success": [ok for _, ok in rows],
            "subgoals_reached": 1,
            "n_goals": 1,
            "return": 1.0,
            "length": 100,
            "termination_reason": "goal_reached",
        }
    )


def test_curriculum_gates_page_counts_each_stage_and_names_how_it_ended(tmp_path):
    sweep = make_sweep_folder(tmp_path)
    configs = {
        # stage 1 gated at 80 % over 10 episodes (cap 50); stage 2 needs 90 % (its own threshold), cap 40
        GATED: _resolved_config("success", [("stage1", 50, 0.0), ("stage2_step1", 40, 0.9)]),
        BUDGET: _resolved_config("budget", [("stage1", 30, 0.0)]),
        RUNNING: _resolved_config("success", [("stage1", 50, 0.0), ("stage2_step1", 40, 0.9)]),
    }
    for cell, text in configs.items():
        (sweep / "cells" / cell).mkdir(parents=True)
        (sweep / "cells" / cell / "config.resolved.toml").write_text(text)
    # GATED, stage 1: 20 failures, then successes: the 28th episode makes 8 of the last 10 (80 %): gate passed.
    # 3 stage-1 missions still in flight finish after stage 2's first episode (logged, not counted).
    # Stage 2 alternates (50 %, under its 90 %) and runs its whole cap of 40 episodes.
    gated = [(0, i >= 20) for i in range(28)] + [(1, False)] + [(0, True)] * 3 + [(1, i % 2 == 0) for i in range(39)]
    budget = [(0, True)] * 30  # every episode succeeds, but promotion by budget runs the cap
    running = [(0, True)] * 12 + [(1, True)] * 5  # gate after 10 episodes (2 in flight), stage 2 has begun
    eps = pd.read_parquet(sweep / "episodes.parquet")
    eps = pd.concat(
        [eps[~eps["cell"].isin(configs)], _log(GATED, gated), _log(BUDGET, budget), _log(RUNNING, running)],
        ignore_index=True,
    )
    eps.to_parquet(sweep / "episodes.parquet", index=False)
    cells = pd.read_csv(sweep / "cells.csv")
    cells["train"] = np.where(cells["cell"] == RUNNING, "running", "done")
    cells.to_csv(sweep / "cells.csv", index=False)

    summary = build_sweep_report(sweep, tmp_path / "rep")
    page = next(r for r in summary.figures if r.name == "15_curriculum_gates")
    assert page.missing is None and page.png.stat().st_size > 10_000
    g = pd.read_csv(tmp_path / "rep" / "15_curriculum_gates.csv")
    assert list(g.columns[:4]) == ["cell", "env.obs_mode", "curriculum", "seed"]
    got = {
        (r.cell, r.stage): (
            r.episodes,
            r.episodes_logged,
            r.cap_episodes,
            r.steps_in_stage,
            r.steps_at_end,
            r.wall_s_at_end,
            r.window_episodes,
            r.outcome,
        )
        for r in g.itertuples()
    }
    assert got[(GATED, "stage1")] == (28, 31, 50, 2800, 2800, 14.0, 10, "passed gate")
    assert got[(GATED, "stage2_step1")] == (40, 40, 40, 4300, 7100, 35.5, 10, "cap")
    assert got[(BUDGET, "stage1")] == (30, 30, 30, 3000, 3000, 15.0, 10, "budget")
    assert got[(RUNNING, "stage1")] == (10, 12, 50, 1000, 1000, 5.0, 10, "passed gate")
    assert got[(RUNNING, "stage2_step1")] == (5, 5, 40, 700, 1700, 8.5, 5, "running")
    by = g.set_index(["cell", "stage"])
    assert by.loc[(GATED, "stage1"), "success_rate_last_window"] == pytest.approx(0.8)  # the gate's own window
    assert by.loc[(GATED, "stage2_step1"), "success_rate_last_window"] == pytest.approx(0.5)
    assert by.loc[(GATED, "stage1"), "threshold"] == 0.8 and by.loc[(GATED, "stage2_step1"), "threshold"] == 0.9
    assert np.isnan(by.loc[(BUDGET, "stage1"), "threshold"])  # not gated
    other = g[~g["cell"].isin(configs)]  # no config.resolved.toml: every logged episode, no cap, outcome unknown
    assert len(other) == 5 and (other["episodes"] == 200).all() and other["cap_episodes"].isna().all()
    assert set(other["outcome"]) == {"unknown"} and (other["steps_at_end"] == 19_900).all()

    # no cell has finished training: merge writes an empty episodes.parquet; the page says so instead
    pd.DataFrame(columns=["cell", "env.obs_mode", "curriculum", "seed"]).to_parquet(sweep / "episodes.parquet")
    summary = build_sweep_report(sweep, tmp_path / "rep")
    page = next(r for r in summary.figures if r.name == "15_curriculum_gates")
    assert page.csv is None and "no training episodes" in page.missing
    assert not (tmp_path / "rep" / "15_curriculum_gates.csv").exists()  # the earlier report's CSV is gone


def test_curriculum_gates_replay_the_trainers_promotion_rule():
    """stage_end finds the episode where harness.curriculum.CurriculumState.record ends the stage."""
    from dataclasses import replace

    import tomllib

    from harness.config import from_mapping
    from harness.curriculum import CurriculumConfig, CurriculumState
    from harness.reporting.sweep import StageRule, stage_end

    with open(Path(__file__).parents[1] / "curriculum" / "full.toml", "rb") as f:
        base = from_mapping(CurriculumConfig, tomllib.load(f)["curriculum"])
    defaults = {k: v.default for k, v in CurriculumConfig.__dataclass_fields__.items()}
    assert (defaults["promotion"], defaults["success_threshold"], defaults["success_window"]) == ("budget", 0.9, 1000)
    rng = np.random.default_rng(0)
    for promotion, window, threshold, cap, p in itertools.product(
        ["success", "budget"], [5, 40], [0.6, 0.95], [30, 400], [0.5, 0.8, 0.97]
    ):
        stage = replace(base.stages[0], episodes=cap, success_threshold=0.0)
        cfg = replace(base, stages=(stage,), promotion=promotion, success_window=window, success_threshold=threshold)
        ok = rng.random(500) < p
        st = CurriculumState(cfg)
        expect = next((i for i, s in enumerate(ok) if st.record(bool(s))), None)
        assert stage_end(ok, StageRule("stage1", cap, threshold, promotion, window)) == expect


def test_failure_reasons_count_the_final_policy_once():
    """A stage-1 policy's failures and a second evaluation of the same trials stay out of "why cells fail"."""
    from harness.reporting.sweep import reasons_table

    base = {"cell": "c0", "seed": 0, "backend": "pointmass", "scenario": "scenario2"}
    results = pd.DataFrame(
        [
            base | {"evaluation": "tables", "policy_stage": "final", "case": "a", "trials": 100},
            base | {"evaluation": "steps", "policy_stage": "stage1", "case": "a", "trials": 100},
            base | {"evaluation": "steps", "policy_stage": "final", "case": "a", "trials": 100},
        ]
    )
    reasons = pd.DataFrame(
        [
            base | {"evaluation": "tables", "policy_stage": "final", "reason": "diverged", "failures": 3},
            base | {"evaluation": "steps", "policy_stage": "stage1", "reason": "ground", "failures": 60},
            base | {"evaluation": "steps", "policy_stage": "final", "reason": "diverged", "failures": 3},
        ]
    )
    why = reasons_table(reasons, results, ["seed"])
    assert why[["reason", "failures", "trials"]].values.tolist() == [["diverged", 3, 100]]
    assert why["fraction"].tolist() == [pytest.approx(0.03)]
