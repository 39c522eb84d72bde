"""The numbers behind each report figure, as tidy DataFrames (no plotting here).

Each function takes validated trials/episodes tables (see :mod:`harness.reporting.io`) and
returns exactly the table the matching figure draws and the report saves as CSV. Rates
are fractions in [0, 1]; intervals are Wilson 95% (Newcombe's method for differences).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import tomllib

from harness.reasons import Reason, failure_reasons_of
from harness.results import is_random_scenario
from harness.stats import newcombe_interval, wilson_interval

#: Curriculum steps in training order (paper Figure 14); unknown stages sort after these.
STAGE_ORDER = ["stage1", "stage2_step1", "stage2_step2", "stage2_step3", "final"]
SCENARIO_ORDER = ["scenario1", "scenario2", "scenario2_gentle", "random"]
#: Preference when one policy must be chosen to illustrate a case (paper's method first).
POLICY_ORDER = ["curriculum", "baseline", "scripted"]
BACKEND_ORDER = ["pointmass", "jsbsim"]


def _rank(order: list[str], value: str) -> tuple[int, str]:
    return (order.index(value), "") if value in order else (len(order), str(value))


def stage_key(stage: str) -> tuple[int, str]:
    return _rank(STAGE_ORDER, stage)


def policy_role(policy: str) -> str:
    """The role of a policy label: ``curriculum`` for ``curriculum`` and for ``LABEL:curriculum``.

    ``reproduce --label LABEL`` names its policies ``LABEL:curriculum`` / ``LABEL:baseline`` so
    rows of different configs stay apart; the role maps them to the paper's methods.
    """
    return str(policy).rsplit(":", 1)[-1]


def policy_key(policy: str) -> tuple[Any, ...]:
    """Sort by role (paper's method first), then by label."""
    return (*_rank(POLICY_ORDER, policy_role(policy)), str(policy))


def backend_key(backend: str) -> tuple[int, str]:
    return _rank(BACKEND_ORDER, backend)


def case_key(scenario: str, case: str) -> tuple[Any, ...]:
    """Scenario order, then natural case order (``a`` < ``b``, ``n2`` < ``n10``)."""
    parts = tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", str(case)) if p)
    return (*_rank(SCENARIO_ORDER, scenario), parts)


def sort_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Sort rows by the report's canonical orders of policy, backend, stage, scenario/case."""
    keys = []
    if "policy" in df:
        keys.append(df["policy"].map(policy_key))
    if "policy_stage" in df:
        keys.append(df["policy_stage"].map(stage_key))
    if "scenario" in df and "case" in df:
        keys.append(pd.Series([case_key(s, c) for s, c in zip(df["scenario"], df["case"])], index=df.index))
    if "backend" in df:
        keys.append(df["backend"].map(backend_key))
    if not keys:
        return df.reset_index(drop=True)
    order = sorted(range(len(df)), key=lambda i: tuple(k.iloc[i] for k in keys))
    return df.iloc[order].reset_index(drop=True)


def load_paper_results(path: str | Path | None = None) -> dict[str, Any]:
    """The paper's published numbers (``curriculum/paper_results.toml``)."""
    if path is None:
        from harness.config import data_dir

        path = data_dir("curriculum") / "paper_results.toml"
    with open(path, "rb") as f:
        return tomllib.load(f)


def add_rates(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``success_rate``, ``ci_low``, ``ci_high`` from ``successes`` and ``trials`` columns."""
    out = df.copy()
    s, n = out["successes"].to_numpy(), out["trials"].to_numpy()
    out["success_rate"] = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    low, high = wilson_interval(s, n)
    out["ci_low"], out["ci_high"] = np.atleast_1d(low), np.atleast_1d(high)
    return out


def rate_table(trials: pd.DataFrame, by: list[str], flag: str = "success") -> pd.DataFrame:
    """Successes (sum of boolean column ``flag``), trials and Wilson CI per group ``by``."""
    g = trials.groupby(by, sort=False)[flag]
    out = pd.DataFrame({"successes": g.sum().astype(int), "trials": g.size().astype(int)}).reset_index()
    return sort_frame(add_rates(out))


def final_stage_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """Per policy, the trials of its latest curriculum step (``final`` when present)."""
    last = trials.groupby("policy")["policy_stage"].agg(lambda s: max(s.unique(), key=stage_key))
    return trials[trials["policy_stage"] == trials["policy"].map(last)].reset_index(drop=True)


def table1(final: pd.DataFrame, paper: dict[str, Any]) -> pd.DataFrame:
    """Paper Table 1 rows, then this project's rows per (policy, backend) and Table-1 column.

    Project rows pool the trials of all cases in a column's group (``[[table1.groups]]``
    in paper_results.toml). ``paper_success_rate`` is the published value of the paper
    method mapped to the policy's role (``project_policy``; :func:`policy_role`), NaN for
    reference policies.
    """
    t1 = paper["table1"]
    by_policy = {m["project_policy"]: m for m in t1["methods"]}
    refs = t1.get("reference_policies", {})
    rows = []
    for m in t1["methods"]:
        for g, pct in zip(t1["groups"], m["success_percent"]):
            rows.append(
                dict(
                    source="paper",
                    method=m["name"],
                    policy="",
                    policy_stage="",
                    backend="",
                    column=g["column"],
                    scenario=g["scenario"],
                    cases=",".join(g["cases"]),
                    successes=np.nan,
                    trials=np.nan,
                    success_rate=pct / 100.0,
                    ci_low=np.nan,
                    ci_high=np.nan,
                    paper_success_rate=pct / 100.0,
                )
            )
    for policy in sorted(final["policy"].unique(), key=policy_key):
        dp = final[final["policy"] == policy]
        role = policy_role(policy)
        method = by_policy[role]["name"] if role in by_policy else refs.get(role, "")
        for backend in sorted(dp["backend"].unique(), key=backend_key):
            df = dp[dp["backend"] == backend]
            for i, g in enumerate(t1["groups"]):
                sel = df[(df["scenario"] == g["scenario"]) & df["case"].isin(g["cases"])]
                s, n = int(sel["success"].sum()), len(sel)
                low, high = wilson_interval(s, n)
                rows.append(
                    dict(
                        source="project",
                        method=method,
                        policy=policy,
                        policy_stage=df["policy_stage"].iloc[0],
                        backend=backend,
                        column=g["column"],
                        scenario=g["scenario"],
                        cases=",".join(g["cases"]),
                        successes=s,
                        trials=n,
                        success_rate=s / n if n else np.nan,
                        ci_low=low,
                        ci_high=high,
                        paper_success_rate=(
                            by_policy[role]["success_percent"][i] / 100.0 if role in by_policy else np.nan
                        ),
                    )
                )
    return pd.DataFrame(rows)


#: Suffix of the case names under which :func:`success_by_case` pools a random preset's missions.
RANDOM_COUNT_SUFFIX = " subgoals"


def random_count_case(n_subgoals: int) -> str:
    """The case name under which :func:`success_by_case` pools a random preset's missions."""
    return f"{n_subgoals}{RANDOM_COUNT_SUFFIX}"


def success_by_case(final: pd.DataFrame) -> pd.DataFrame:
    """Success rate per (policy, policy_stage, scenario, case, backend).

    Random missions are drawn anew per mission (cases ``n3_017`` ...), so their trials are
    pooled per subgoal count: case ``"3 subgoals"`` (the per-case pages and the transfer gap
    then read per count, not per mission).
    """
    if len(final) and "n_subgoals" in final.columns:
        # presets (``random_<name>``) name one case per mission; the legacy ``random`` already per count
        rnd = final["scenario"].map(lambda sc: is_random_scenario(sc) and sc != "random").astype(bool)
        if rnd.any():
            final = final.copy()
            final.loc[rnd, "case"] = final.loc[rnd, "n_subgoals"].astype(int).map(random_count_case)
    return rate_table(final, ["policy", "policy_stage", "scenario", "case", "backend"])


def transfer_gap(by_case: pd.DataFrame, a: str = "jsbsim", b: str = "pointmass") -> pd.DataFrame:
    """Per (policy, scenario, case) with both backends: rate(a) - rate(b) and Newcombe 95% CI."""
    key = ["policy", "policy_stage", "scenario", "case"]
    left = by_case[by_case["backend"] == a].set_index(key)[["successes", "trials", "success_rate"]]
    right = by_case[by_case["backend"] == b].set_index(key)[["successes", "trials", "success_rate"]]
    j = left.add_prefix(f"{a}_").join(right.add_prefix(f"{b}_"), how="inner").reset_index()
    if j.empty:
        return pd.DataFrame(
            columns=key
            + [
                f"{a}_successes",
                f"{a}_trials",
                f"{a}_success_rate",
                f"{b}_successes",
                f"{b}_trials",
                f"{b}_success_rate",
                "gap",
                "gap_low",
                "gap_high",
            ]
        )
    d, lo, hi = newcombe_interval(j[f"{a}_successes"], j[f"{a}_trials"], j[f"{b}_successes"], j[f"{b}_trials"])
    j["gap"], j["gap_low"], j["gap_high"] = np.atleast_1d(d), np.atleast_1d(lo), np.atleast_1d(hi)
    return sort_frame(j)


def goal_label(k: int, n_goals: int) -> str:
    return "final goal" if k == n_goals - 1 else f"subgoal {k + 1}"


def subgoal_reach(final: pd.DataFrame, scenario: str = "scenario2") -> pd.DataFrame:
    """Paper Figure 15: fraction of trials whose ``reached_mask`` has goal k reached.

    One row per (policy, backend, case, goal_index k), k over the subgoals then the final
    goal; ``reached`` counts trials with ``reached_mask[k] == '1'``.
    """
    df = final[final["scenario"] == scenario]
    rows = []
    for (policy, stage, backend, case), g in df.groupby(["policy", "policy_stage", "backend", "case"], sort=False):
        n_goals = int(g["reached_mask"].str.len().max())
        masks = g["reached_mask"].str.pad(n_goals, side="right", fillchar="0")
        for k in range(n_goals):
            rows.append(
                dict(
                    policy=policy,
                    policy_stage=stage,
                    backend=backend,
                    scenario=scenario,
                    case=case,
                    goal_index=k,
                    goal=goal_label(k, n_goals),
                    successes=int((masks.str[k] == "1").sum()),
                    trials=len(g),
                )
            )
    if not rows:
        return pd.DataFrame(
            columns=[
                "policy",
                "policy_stage",
                "backend",
                "scenario",
                "case",
                "goal_index",
                "goal",
                "successes",
                "trials",
                "success_rate",
                "ci_low",
                "ci_high",
            ]
        )
    out = add_rates(pd.DataFrame(rows))
    order = sorted(
        range(len(out)),
        key=lambda i: (
            policy_key(out["policy"][i]),
            backend_key(out["backend"][i]),
            case_key(scenario, out["case"][i]),
            out["goal_index"][i],
        ),
    )
    return out.iloc[order].reset_index(drop=True)


def curriculum_steps(trials: pd.DataFrame, scenario: str = "scenario2") -> pd.DataFrame:
    """Paper Figure 14: success per curriculum step, for policies evaluated at >1 step."""
    df = trials[trials["scenario"] == scenario]
    multi = [p for p, g in df.groupby("policy") if g["policy_stage"].nunique() > 1]
    df = df[df["policy"].isin(multi)]
    if df.empty:
        return pd.DataFrame(
            columns=[
                "policy",
                "policy_stage",
                "scenario",
                "case",
                "backend",
                "successes",
                "trials",
                "success_rate",
                "ci_low",
                "ci_high",
            ]
        )
    return rate_table(df, ["policy", "policy_stage", "scenario", "case", "backend"])


def subgoal_count(final: pd.DataFrame, paper: dict[str, Any]) -> pd.DataFrame:
    """Success by number of subgoals (all scenarios pooled) beside the paper's lower bounds."""
    out = rate_table(final, ["policy", "policy_stage", "backend", "n_subgoals"])
    sc = paper.get("subgoal_count", {})
    bound = dict(zip(sc.get("n_subgoals", []), sc.get("min_success_percent", [])))
    out["paper_min_success_rate"] = out["n_subgoals"].map(lambda n: bound.get(int(n), np.nan) / 100.0)
    keys = [(policy_key(p), backend_key(b), n) for p, b, n in zip(out["policy"], out["backend"], out["n_subgoals"])]
    return out.iloc[sorted(range(len(out)), key=keys.__getitem__)].reset_index(drop=True)


def failure_reasons(final: pd.DataFrame) -> pd.DataFrame:
    """Failed trials counted by (policy, backend, termination_reason).

    A failed trial that ended ``success`` reached the final goal but missed a subgoal
    (paper Figure 16); its ``reason`` reads :data:`harness.reasons.SUBGOAL_MISSED`. A
    ``diverged`` trial with a ``termination_detail`` (folders written since that column) reads
    e.g. ``diverged (overload)``. ``fraction`` is the share of all that policy's trials on that backend.
    """
    totals = final.groupby(["policy", "backend"]).size().rename("trials_total")
    fail = final[~final["success"]].copy()
    fail["reason"] = failure_reasons_of(fail["termination_reason"])
    if "termination_detail" in fail.columns:
        detail = fail["termination_detail"].fillna("").astype(str)
        flagged = (fail["reason"] == Reason.DIVERGED.label) & (detail != "")
        fail.loc[flagged, "reason"] = fail.loc[flagged, "reason"] + " (" + detail[flagged] + ")"
    out = fail.groupby(["policy", "policy_stage", "backend", "reason"]).size().rename("count").reset_index()
    out = out.join(totals, on=["policy", "backend"])
    out["fraction"] = out["count"] / out["trials_total"]
    keys = [(policy_key(p), backend_key(b), r) for p, b, r in zip(out["policy"], out["backend"], out["reason"])]
    return out.iloc[sorted(range(len(out)), key=keys.__getitem__)].reset_index(drop=True)


def rolling_window(n_episodes: int) -> int:
    """Episodes per rolling mean: 2% of the run, at least 10, at most 1000."""
    return int(np.clip(n_episodes // 50, 10, 1000))


def learning_curve(episodes: pd.DataFrame, window: int | None = None) -> pd.DataFrame:
    """Paper Figure 10: rolling success rate, fraction of goals reached and return per episode.

    Means are trailing over ``window`` episodes and restart at each stage boundary (a
    mean across a boundary would blend two tasks).
    """
    w = window or rolling_window(len(episodes))
    df = episodes[
        ["episode", "timesteps", "stage", "stage_index", "success", "subgoals_reached", "n_goals", "return"]
    ].copy()
    df["goals_fraction"] = df["subgoals_reached"] / df["n_goals"].clip(lower=1)
    grp = df.groupby("stage_index", sort=False)

    def roll(col: str) -> pd.Series:
        return grp[col].transform(lambda s: s.astype(float).rolling(w, min_periods=1).mean())

    out = df[["episode", "timesteps", "stage", "stage_index"]].copy()
    out["success_rate_rolling"] = roll("success")
    out["goals_fraction_rolling"] = roll("goals_fraction")
    out["return_rolling"] = roll("return")
    out["window_episodes"] = w
    return out


def stage_boundaries(episodes: pd.DataFrame) -> pd.DataFrame:
    """First episode of each stage: columns ``stage``, ``stage_index``, ``episode``."""
    first = episodes.groupby("stage_index", sort=True).agg(stage=("stage", "first"), episode=("episode", "min"))
    return first.reset_index()[["stage", "stage_index", "episode"]]


def representative_trials(final: pd.DataFrame, available: set[tuple]) -> list[dict[str, Any]]:
    """Per (scenario, case), up to two trials to draw: one success and one failure.

    The success is the lowest (seed, trial) that succeeded on the reference backend
    (point-mass if present) for the first policy in :data:`POLICY_ORDER` that has one; the
    failure is the lowest trial that failed on any backend, preferring the same policy, so
    transfer failures (success on point-mass, failure on JSBSim) show up too. Only trials
    with trajectories (``available``: set of (scenario, case, policy, policy_stage, seed,
    trial)) and, where possible, flown on every backend are chosen.
    """
    picks = []
    backends = sorted(final["backend"].unique(), key=backend_key)
    ref = backends[0]
    for (scen, case), g in sorted(final.groupby(["scenario", "case"]), key=lambda kv: case_key(*kv[0])):
        k = ["policy", "policy_stage", "seed", "trial"]
        per_key = g.groupby(k).agg(n_backends=("backend", "nunique"), any_fail=("success", lambda s: (~s).any()))
        ref_ok = g[g["backend"] == ref].set_index(k)["success"]
        per_key = per_key.join(ref_ok.rename("ref_success"), how="left")
        per_key = per_key[[(scen, case, *idx) in available for idx in per_key.index]].reset_index()
        if per_key.empty:
            continue
        per_key["full"] = per_key["n_backends"] == len(backends)
        per_key["pk"] = per_key["policy"].map(policy_key)
        per_key = per_key.sort_values(["pk", "full", "seed", "trial"], ascending=[True, False, True, True])
        chosen = []
        succ = per_key[per_key["ref_success"].fillna(False).astype(bool)]
        if not succ.empty:
            chosen.append(("success", succ.iloc[0]))
        fails = per_key[per_key["any_fail"]]
        if chosen:
            first = chosen[0][1]
            fails = fails[
                ~(
                    (fails["policy"] == first["policy"])
                    & (fails["seed"] == first["seed"])
                    & (fails["trial"] == first["trial"])
                )
            ]
            fails = fails.assign(same=fails["policy"] != first["policy"]).sort_values(
                ["same", "pk", "full", "seed", "trial"], ascending=[True, True, False, True, True]
            )
        if not fails.empty:
            chosen.append(("failure", fails.iloc[0]))
        for role, r in chosen:
            picks.append(
                dict(
                    scenario=scen,
                    case=case,
                    role=role,
                    policy=r["policy"],
                    policy_stage=r["policy_stage"],
                    seed=int(r["seed"]),
                    trial=int(r["trial"]),
                )
            )
    return picks
