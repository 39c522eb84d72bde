"""Ablation pages of a sweep (``uav-harness report --sweep sweeps/NAME --out reports/NAME``).

Reads only the sweep folder's tables (``sweep.json``, ``results.parquet``, ``episodes.parquet``,
``cells.csv``, ``reasons.parquet``; written by ``harness.sweep.merge_results``) and never imports simulation code.

Pages (file stems in brackets; each has a PNG and the CSV it plots):

10. title: the sweep, its axes, every cell with its state, steps and wall-clock  [10_sweep_title]
11. success per value of each non-seed axis, pooled over the other axes and the seeds, with
    Wilson 95% intervals; every cell drawn as a point (the seed spread)        [11_success_by_AXIS]
12. success per combination of the non-seed axes (two or more axes): the interaction, with
    each seed as a point and the min-max over seeds in the CSV                  [12_success_by_combination]
13. learning curves: rolling training success per cell over env steps, one panel per
    combination of the non-seed axes, one line per seed                         [13_learning_curves]
14. why cells fail: failed trials per cell by termination reason, as a share of the cell's
    trials, one panel per scenario (``reasons.parquet``)                        [14_failure_reasons]
15. curriculum gates: per cell and stage, the episodes and env steps it took and how it ended
    (passed its success gate, ran its cap, budget promotion), from ``episodes.parquet`` and
    each cell's ``config.resolved.toml``; one row per cell over env steps       [15_curriculum_gates]

Beside the pages: ``results.csv`` (the sweep's table) and ``cells_success.csv`` (one row per cell,
success % per figure column: the per-seed table).

Columns of the success pages: one per scenario (cases pooled) and per number of subgoals of
the random missions, split further by backend / policy stage / evaluation when a sweep has
several.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import json
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from harness.reasons import SUBGOAL_MISSED
from harness.reporting import figures as F
from harness.reporting import tables as T
from harness.reporting.io import SchemaError, atomic_path

__all__ = [
    "SweepTables",
    "load_sweep_tables",
    "add_columns",
    "axis_table",
    "cell_points",
    "combination_table",
    "curves_table",
    "gates_table",
    "build_sweep_report",
]

RESULTS_REQUIRED = [
    "cell",
    "evaluation",
    "backend",
    "policy_stage",
    "scenario",
    "case",
    "n_subgoals",
    "trials",
    "successes",
]
_SEED_COLORS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"]
_VALUE_COLORS = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#7F7F7F", "#F0E442"]
MAX_CURVE_POINTS = 250


@dataclass
class SweepTables:
    """A sweep folder's tables: the spec (axes, cells), results, episodes (may be empty) and cell states."""

    path: Path
    meta: dict[str, Any]
    results: pd.DataFrame
    episodes: pd.DataFrame
    cells: pd.DataFrame | None
    reasons: pd.DataFrame = dataclasses.field(default_factory=pd.DataFrame)

    @property
    def axes(self) -> list[str]:
        return [a["key"] for a in self.meta["axes"]]

    @property
    def factors(self) -> list[str]:
        """The non-seed axes: what the sweep compares (seeds measure the luck)."""
        return [a for a in self.axes if a != "seed"]


def load_sweep_tables(folder: str | Path) -> SweepTables:
    """Read a sweep folder; raises :class:`SchemaError` naming what is missing and how to make it."""
    p = Path(folder)
    if not (p / "sweep.json").is_file():
        raise SchemaError(f"{p}: not a sweep folder (no sweep.json); run `uav-harness sweep SWEEP.toml --out {p}`")
    try:
        meta = json.loads((p / "sweep.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        meta, why = None, f"{type(e).__name__}: {e}"
    else:
        why = "it does not list the sweep's name, axes and cells"
    if not (
        isinstance(meta, dict)
        and "name" in meta
        and isinstance(meta.get("axes"), list)
        and isinstance(meta.get("cells"), list)
        and all(isinstance(a, dict) and "key" in a for a in meta["axes"])
        and all(isinstance(c, dict) and "id" in c for c in meta["cells"])
    ):
        raise SchemaError(
            f"{p / 'sweep.json'} is corrupt ({why}); rerun `uav-harness sweep SWEEP.toml --out {p}` with the same "
            f"sweep file to rewrite it (finished cells are kept), or remove the folder {p}"
        )
    if not (p / "results.parquet").is_file():
        raise SchemaError(f"{p}: no results.parquet; run `uav-harness sweep merge {p}` (or finish the sweep)")
    res = pd.read_parquet(p / "results.parquet")
    need = RESULTS_REQUIRED + [a["key"] for a in meta["axes"]]
    missing = [c for c in need if c not in res.columns]
    if missing:
        raise SchemaError(
            f"{p / 'results.parquet'}: missing columns {missing}; rebuild it with `uav-harness sweep merge {p}`"
        )
    if res.empty:
        raise SchemaError(
            f"{p / 'results.parquet'} has no rows: no cell has finished an evaluation yet "
            f"(`uav-harness sweep status {p}`)"
        )
    eps = pd.read_parquet(p / "episodes.parquet") if (p / "episodes.parquet").is_file() else pd.DataFrame()
    cells = pd.read_csv(p / "cells.csv") if (p / "cells.csv").is_file() else None
    why = pd.read_parquet(p / "reasons.parquet") if (p / "reasons.parquet").is_file() else pd.DataFrame()
    return SweepTables(p, meta, res, eps, cells, why)


def _value_order(meta: dict, axis: str) -> list:
    for a in meta["axes"]:
        if a["key"] == axis:
            return list(a["values"])
    return []


def _fmt(v: Any) -> str:
    return json.dumps(v) if isinstance(v, (bool, np.bool_)) else str(v)


def add_columns(results: pd.DataFrame) -> pd.DataFrame:
    """Add ``column`` (figure column: scenario, or ``random N sg``; with backend / stage / evaluation when several)
    and ``column_order`` (sort key)."""
    r = results.copy()
    rnd = r["scenario"].astype(str).str.startswith("random")
    # scenario 2 splits into the paper's two Table 1 columns: cases a-b (complex) and c-d (round trip)
    s2 = r["scenario"].astype(str).eq("scenario2")
    s2_part = np.where(r["case"].astype(str).isin(["a", "b"]), "scenario2 a-b", "scenario2 c-d")
    random_label = r["scenario"].astype(str).str.replace("random_", "", regex=False) + " " + r["n_subgoals"].astype(str)
    base = np.where(rnd, random_label + " sg", np.where(s2, s2_part, r["scenario"]))
    label = pd.Series(base, index=r.index)
    order = [
        tuple(
            T.case_key(
                "random" if str(s).startswith("random") else s,
                f"{s}{n:03d}" if str(s).startswith("random") else ("c" if s == "scenario2" and c not in "ab" else ""),
            )
        )
        for s, n, c in zip(r["scenario"], r["n_subgoals"], r["case"].astype(str))
    ]
    extra = pd.Series("", index=r.index)
    for col, fmt in (
        ("backend", lambda v: F.backend_label(v)),
        ("policy_stage", lambda v: f"@{v}"),
        ("evaluation", lambda v: f"[{v}]"),
    ):
        if r[col].nunique() > 1:
            extra = extra + " " + r[col].map(fmt)
    r["column"] = (label + extra).str.strip()
    keys = sorted(
        set(
            zip(
                order, r["backend"].map(T.backend_key), r["policy_stage"].map(T.stage_key), r["evaluation"], r["column"]
            )
        )
    )
    rank = {k[-1]: i for i, k in enumerate(keys)}
    r["column_order"] = r["column"].map(rank)
    return r


def _pool(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Pooled successes / trials per group with the Wilson interval, plus the per-cell spread."""
    per_cell = df.groupby(by + ["cell"], sort=False, dropna=False)[["successes", "trials"]].sum().reset_index()
    per_cell["cell_rate"] = per_cell["successes"] / per_cell["trials"]
    g = per_cell.groupby(by, sort=False, dropna=False)
    out = g[["successes", "trials"]].sum().reset_index()
    spread = (
        g["cell_rate"]
        .agg(n_cells="size", cell_rate_mean="mean", cell_rate_min="min", cell_rate_max="max", cell_rate_std="std")
        .reset_index()
    )
    out = T.add_rates(out.merge(spread, on=by))
    return out


def axis_table(results: pd.DataFrame, axis: str, meta: dict) -> pd.DataFrame:
    """Per value of ``axis`` and figure column: pooled success (Wilson 95%) and the spread over cells."""
    r = add_columns(results)
    out = _pool(r, [axis, "column", "column_order"])
    order = {_fmt(v): i for i, v in enumerate(_value_order(meta, axis))}
    out["value_order"] = out[axis].map(lambda v: order.get(_fmt(v), len(order)))
    out.insert(0, "axis", axis)
    return out.sort_values(["column_order", "value_order"], kind="stable").reset_index(drop=True)


def cell_points(results: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """One success rate per cell and figure column (cases pooled), with its axis values and Wilson interval."""
    r = add_columns(results)
    keys = ["cell", *[a for a in axes if a in r.columns]]
    if "seed" not in keys and "seed" in r.columns:
        keys.append("seed")
    g = r.groupby(keys + ["column", "column_order"], sort=False, dropna=False)[["successes", "trials"]].sum()
    return T.add_rates(g.reset_index()).sort_values(["column_order", "cell"], kind="stable").reset_index(drop=True)


def _combo_label(row: pd.Series, factors: list[str]) -> str:
    return ", ".join(f"{f.split('.')[-1]}={_fmt(row[f])}" for f in factors) if factors else "all cells"


def combination_table(results: pd.DataFrame, factors: list[str], meta: dict) -> pd.DataFrame:
    """Per combination of the non-seed axes and column: pooled success and the min / max / std over seeds."""
    r = add_columns(results)
    if not factors:
        r = r.assign(combination="all cells")
        by = ["combination"]
    else:
        r["combination"] = r.apply(lambda row: _combo_label(row, factors), axis=1)
        by = [*factors, "combination"]
    out = _pool(r, by + ["column", "column_order"]).rename(columns={"n_cells": "n_seeds"})
    orders = [{_fmt(v): i for i, v in enumerate(_value_order(meta, f))} for f in factors]
    out["combination_order"] = [
        tuple(o.get(_fmt(row[f]), 99) for f, o in zip(factors, orders)) for _, row in out.iterrows()
    ]
    out = out.sort_values(["column_order", "combination_order"], kind="stable").reset_index(drop=True)
    return out.drop(columns="combination_order")


def _axis_columns(df: pd.DataFrame, axes: list[str]) -> list[str]:
    """The sweep's axis columns present in ``df``, plus ``seed`` when it is a column but not an axis."""
    keep = [a for a in axes if a in df.columns]
    if "seed" not in keep and "seed" in df.columns:
        keep.append("seed")
    return keep


def _cell_logs(episodes: pd.DataFrame) -> Iterator[tuple[str, pd.DataFrame]]:
    """Each cell's training log (rows of ``episodes.parquet``) in logging order, cells in table order."""
    for cell, e in episodes.groupby("cell", sort=False):
        yield str(cell), e.sort_values("episode", kind="stable")


def curves_table(episodes: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """Rolling training success per cell (paper Figure 10 statistic), thinned to at most 250 points per cell."""
    if episodes.empty:
        return pd.DataFrame()
    keep = _axis_columns(episodes, axes)
    parts = []
    for cell, e in _cell_logs(episodes):
        c = T.learning_curve(e)
        idx = np.unique(np.r_[np.linspace(0, len(c) - 1, min(len(c), MAX_CURVE_POINTS)).round().astype(int)])
        c = c.iloc[idx][["episode", "timesteps", "stage", "success_rate_rolling", "window_episodes"]]
        for k in reversed(["cell", *keep]):
            c.insert(0, k, e[k].iloc[0] if k != "cell" else cell)
        parts.append(c)
    return pd.concat(parts, ignore_index=True)


# ----------------------------------------------------------------------------- drawing
def _jitter(n: int, width: float) -> np.ndarray:
    return np.zeros(n) if n <= 1 else np.linspace(-width / 2, width / 2, n)


def _seed_handles(seeds: list) -> list:
    return [
        Line2D(
            [], [], ls="", marker="o", mfc=_SEED_COLORS[i % len(_SEED_COLORS)], mec="0.15", mew=0.5, label=f"seed {s}"
        )
        for i, s in enumerate(seeds)
    ]


def draw_grouped(
    pooled: pd.DataFrame, points: pd.DataFrame, group: str, groups: list, title: str, subtitle: str, legend_title: str
) -> Figure:
    """Bars per group value within each figure column (pooled rate, Wilson whiskers), cells as seed-coloured points."""
    fig = F.new_figure(title, subtitle)
    ax = fig.subplots()
    cols = pooled.drop_duplicates("column").sort_values("column_order")["column"].tolist()
    n = max(len(groups), 1)
    width = 0.8 / n
    seeds = sorted(points["seed"].dropna().unique()) if "seed" in points else []
    handles = []
    for j, gval in enumerate(groups):
        color = _VALUE_COLORS[j % len(_VALUE_COLORS)]
        sub = pooled[pooled[group].map(_fmt) == _fmt(gval)].set_index("column").reindex(cols)
        x = np.arange(len(cols)) + (j - (n - 1) / 2) * width
        F._bars(ax, x, sub.reset_index(), width * 0.92, F._tint(color, 0.55))
        handles.append(Patch(facecolor=F._tint(color, 0.55), label=_fmt(gval)))
        pts = points[points[group].map(_fmt) == _fmt(gval)]
        for i, c in enumerate(cols):
            pc = pts[pts["column"] == c].sort_values("seed" if "seed" in pts else "cell")
            xs = x[i] + _jitter(len(pc), width * 0.5)
            colors = [
                _SEED_COLORS[seeds.index(s) % len(_SEED_COLORS)] if seeds else "0.2"
                for s in (pc["seed"] if "seed" in pc else [None] * len(pc))
            ]
            ax.scatter(xs, F._pct(pc["success_rate"]), s=16, c=colors, edgecolors="0.15", linewidths=0.5, zorder=4)
    ax.set_xticks(range(len(cols)), cols, rotation=35, ha="right", rotation_mode="anchor")
    ax.set_xlim(-0.6, len(cols) - 0.4)
    ax.set_xlabel("evaluation column (cases pooled; random missions by number of subgoals)")
    F._percent_axis(ax)
    fig.legend(handles=handles + _seed_handles(seeds), loc="outside right center", title=legend_title)
    return fig


def draw_curves(curves: pd.DataFrame, factors: list[str], meta: dict) -> Figure:
    """One panel per combination of the non-seed axes, one line per seed: rolling training success vs env steps."""
    fig = F.new_figure(
        f"Learning curves of sweep {meta['name']}",
        "Rolling training success (trailing mean over the window in the CSV, restarted at each "
        "stage) against env steps, one line per cell; colours are seeds. Source: episodes.parquet.",
    )
    if factors:
        combos = curves.drop_duplicates(factors)[factors].values.tolist()
        orders = [{_fmt(v): i for i, v in enumerate(_value_order(meta, f))} for f in factors]
        combos.sort(key=lambda c: tuple(o.get(_fmt(v), 99) for v, o in zip(c, orders)))
    else:
        combos = [[]]
    n = len(combos)
    ncols = min(n, 4)
    nrows = int(np.ceil(n / ncols))
    axs = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)).ravel()
    seeds = sorted(curves["seed"].dropna().unique()) if "seed" in curves else []
    for k, combo in enumerate(combos):
        ax = axs[k]
        sel = curves
        for f, v in zip(factors, combo):
            sel = sel[sel[f].map(_fmt) == _fmt(v)]
        for cell, c in sel.groupby("cell", sort=True):
            s = c["seed"].iloc[0] if "seed" in c else None
            color = _SEED_COLORS[seeds.index(s) % len(_SEED_COLORS)] if seeds else "0.2"
            ax.plot(c["timesteps"] / 1e6, F._pct(c["success_rate_rolling"]), color=color, lw=1.1)
        ax.set_title(
            "\n".join(f"{f.split('.')[-1]}={_fmt(v)}" for f, v in zip(factors, combo)) or "all cells",
            fontsize=9,
            loc="left",
        )
        F._percent_axis(ax, "rolling success (%)" if k % ncols == 0 else "")
        ax.set_xlabel("env steps (millions)" if k >= n - ncols else "")
    for ax in axs[n:]:
        ax.set_visible(False)
    if seeds:
        fig.legend(
            handles=[
                Line2D([], [], color=_SEED_COLORS[i % len(_SEED_COLORS)], label=f"seed {s}")
                for i, s in enumerate(seeds)
            ],
            loc="outside right upper",
            title="seed",
        )
    return fig


def _final_policy_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of each cell's final policy, from one evaluation per cell and scenario (the first in file order).

    A sweep that also evaluates every curriculum stage (``stages = ["each"]``) would otherwise pool the
    stage-1 policy's failures into "why cells fail", and two evaluations of the same trials would count twice.
    """
    if df.empty:
        return df
    if "policy_stage" in df.columns:
        df = df[df["policy_stage"] == "final"]
    if "evaluation" in df.columns and not df.empty:
        first = df.groupby(["cell", "scenario"], sort=False)["evaluation"].transform("first")
        df = df[df["evaluation"] == first]
    return df


def reasons_table(reasons: pd.DataFrame, results: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """Failed trials of each cell's final policy per scenario and reason, as a share of its trials there.

    Every cell and scenario of ``results`` appears (``reason`` empty, 0 failures, when none failed),
    so a clean cell shows as a bar of zero rather than vanishing.
    """
    keep = ["cell", *_axis_columns(results, axes)]
    results, reasons = _final_policy_rows(results), _final_policy_rows(reasons)
    totals = results.groupby([*keep, "scenario"], sort=False)["trials"].sum().reset_index()
    if reasons.empty:
        out = totals.assign(reason="", failures=0)
    else:
        fails = reasons.groupby(["cell", "scenario", "reason"], sort=False)["failures"].sum().reset_index()
        out = totals.merge(fails, on=["cell", "scenario"], how="left")
        out["reason"] = out["reason"].fillna("")
        out["failures"] = out["failures"].fillna(0).astype(int)
    out["fraction"] = out["failures"] / out["trials"]
    return out.sort_values(["scenario", "cell", "reason"], kind="stable").reset_index(drop=True)


_REASON_COLORS = ["#D55E00", "#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#7F7F7F", "#F0E442"]


def draw_failure_reasons(why: pd.DataFrame, order: list[str], labels: dict[str, str], meta: dict) -> Figure:
    """Stacked bars per cell (rows, named by ``labels``) and scenario (panels): share of trials failed per reason."""
    fig = F.new_figure(
        f"Why cells fail (sweep {meta['name']})",
        "Failed trials of each cell's final policy by termination reason, as % of its trials in the scenario "
        f"(all cases or subgoal counts pooled). '{SUBGOAL_MISSED}': the final goal was reached after a "
        "subgoal was skipped. Source: reasons.parquet.",
    )
    scenarios = sorted(
        why["scenario"].unique(), key=lambda sc: (str(sc).startswith("random"), sc != "random_paper", sc)
    )
    reasons = sorted(r for r in why["reason"].unique() if r)
    axs = fig.subplots(1, len(scenarios), sharey=True, squeeze=False)[0]
    y = np.arange(len(order))
    for ax, sc in zip(axs, scenarios):
        d = why[why["scenario"] == sc]
        left = np.zeros(len(order))
        for j, r in enumerate(reasons):
            frac = d[d["reason"] == r].set_index("cell")["fraction"].reindex(order).fillna(0.0).to_numpy()
            ax.barh(y, 100 * frac, left=left, color=_REASON_COLORS[j % len(_REASON_COLORS)], label=r, height=0.75)
            left += 100 * frac
        for yy, tot in zip(y, left):
            ax.text(tot, yy, f" {tot:.0f}", va="center", fontsize=6.5)
        ax.set_title(sc, fontsize=9, loc="left")
        ax.set_xlim(0, 105)
        ax.set_xlabel("% failed")
        ax.grid(axis="x", color="0.9", lw=0.6)
    axs[0].set_yticks(y, [labels.get(c, c) for c in order], fontsize=7)
    axs[0].invert_yaxis()
    handles = [Patch(facecolor=_REASON_COLORS[j % len(_REASON_COLORS)], label=r) for j, r in enumerate(reasons)]
    fig.legend(handles=handles, loc="outside right upper", title="termination reason")
    return fig


def draw_sweep_title(meta: dict, cells: pd.DataFrame, created: str, missing: list[str]) -> Figure:
    """Title page: sweep name, description, axes, evaluations, one line per cell (state, steps, wall-clock)."""
    fig = F.new_figure(f"Sweep {meta['name']}", layout=None)
    y = 0.90

    def line(
        text: str, size: float = 8.5, weight: str = "normal", family: str = "sans-serif", color: str = "black"
    ) -> None:
        nonlocal y
        if y < 0.04:
            return
        fig.text(0.06, y, text, fontsize=size, weight=weight, family=family, color=color, va="top")
        y -= size / 72 / F.PAGE_IN[1] * 1.45

    line(f"Report created {created} from {meta.get('sweep_file', '')}", 9, color="0.3")
    for w in textwrap.wrap(meta.get("description", ""), 160):
        line(w, 9)
    y -= 0.01
    line("Axes", 11, "bold")
    for a in meta["axes"]:
        line(f"{a['key']} = {json.dumps(a['values'])}", 8.5, family="monospace")
    line("Evaluations", 11, "bold")
    for e in meta.get("evaluations", []):
        line(
            f"{e['name']}: scenarios {e['scenarios']}, random subgoals {e['random_subgoals']}, random presets "
            f"{e.get('random_missions', [])} x {e.get('random_n', '')} missions per count, backends "
            f"{e['backends']}, {e['trials']} trials per case, seed {e['seed']}, stages {e['stages']}",
            8.5,
        )
    line(f"Cells ({len(cells)})", 11, "bold")
    for _, r in cells.iterrows():
        steps = f"{int(r['timesteps']):,} steps" if pd.notna(r.get("timesteps")) else ""
        wall = f", {float(r['train_wall_s']):.0f} s" if pd.notna(r.get("train_wall_s")) else ""
        line(
            f"{r['state']:<8} {r['cell']}: {steps}{wall}, evaluations {r['evals_done']}/{r['evals_total']}"
            + (f"; error: {r['error']}" if isinstance(r.get("error"), str) and r["error"] else ""),
            8,
            family="monospace",
        )
    y -= 0.01
    line("Missing or incomplete", 11, "bold", color="#B00000" if missing else "black")
    for m in missing or ["nothing: every cell is done"]:
        for w in textwrap.wrap(m, 150):
            line(w, 8.5)
    return fig


# ----------------------------------------------------------------------------- curriculum gates (page 15)
#: ``outcome`` values of :func:`gates_table`, in legend order.
GATE_OUTCOMES = ["passed gate", "cap", "budget", "running", "unknown"]


@dataclass(frozen=True)
class StageRule:
    """How one curriculum stage of a cell ends (from its ``config.resolved.toml``, caps already budget-scaled)."""

    name: str
    cap_episodes: int  #: the stage's episode cap (``[[curriculum.stages]] episodes``)
    threshold: float  #: success-gated promotion: window success share that ends the stage early
    promotion: str  #: ``"success"`` (gated, capped) or ``"budget"`` (runs its cap)
    window_episodes: int  #: ``success_window``: the gate's trailing window


def stage_rules(config_path: Path) -> list[StageRule] | None:
    """The stages of a cell's resolved training config, or None when the file is absent.

    Read with tomllib (the reporting layer imports no training code). A stage's
    ``success_threshold`` of 0 means the curriculum's; the defaults for absent keys are
    :class:`harness.curriculum.CurriculumConfig`'s. ``episodes`` in a resolved config is already
    multiplied by the run's budget factor (``budget_scale``).
    """
    if not config_path.is_file():
        return None
    import tomllib

    with open(config_path, "rb") as f:
        cur = tomllib.load(f).get("curriculum", {})
    promotion = str(cur.get("promotion", "budget"))
    threshold = float(cur.get("success_threshold", 0.9))
    window = int(cur.get("success_window", 1000))
    return [
        StageRule(
            str(s["name"]), int(s["episodes"]), float(s.get("success_threshold", 0.0)) or threshold, promotion, window
        )
        for s in cur.get("stages", [])
    ]


def stage_end(success: np.ndarray, rule: StageRule) -> int | None:
    """Index of the episode that ended the stage (None: the log ends first), replaying the promotion rule.

    ``success``: the stage's episodes in logging order. The rule is
    :meth:`harness.curriculum.CurriculumState.record`'s: the stage ends at its ``cap_episodes``-th
    episode, or, with success-gated promotion, at the first episode after which the last
    ``window_episodes`` episodes succeeded at least ``threshold`` of the time.
    """
    n = len(success)
    ends = [rule.cap_episodes - 1] if n >= rule.cap_episodes else []
    w = rule.window_episodes
    if rule.promotion == "success" and n >= w:
        c = np.concatenate([[0], np.cumsum(success.astype(np.int64))])
        rate = (c[w:] - c[:-w]) / w  # after episode w-1+j: the share over the last w, as record() divides
        hit = np.flatnonzero(rate >= rule.threshold)
        if hit.size:
            ends.append(int(hit[0]) + w - 1)
    return min(ends) if ends else None


def gates_table(episodes: pd.DataFrame, axes: list[str], folder: Path, training_done: dict[str, bool]) -> pd.DataFrame:
    """One row per cell x curriculum stage: how many episodes and env steps the stage took and how it ended.

    ``episodes``: the counted episodes of the stage (the curriculum counts a stage's episodes until
    it ends; episodes of the stage still in flight then finish later and are logged with it:
    ``episodes_logged`` counts those too). ``steps_at_end`` / ``wall_s_at_end``: the cumulative env
    steps and training seconds when the stage ended (its last logged episode when it has not
    ended); ``steps_in_stage``: since the previous stage ended. ``success_rate_last_window``: training
    success over the stage's last ``success_window`` counted episodes (all of them if fewer; all
    logged episodes without a config), over ``window_episodes``. ``outcome``: ``passed gate``
    (success-gated, ended before its cap), ``cap`` (success-gated, ran its whole cap), ``budget``
    (promotion by budget: not gated), ``running`` (a cell whose training is not done, per
    ``training_done``, in a stage that has not ended), ``unknown`` (no ``cells/CELL/config.resolved.toml``,
    or the log ends before the stage's end). ``cap_episodes`` and ``threshold`` come from that
    config (threshold empty for promotion by budget).
    """
    if episodes.empty:
        return pd.DataFrame()
    keep = _axis_columns(episodes, axes)
    rows = []
    for cell, e in _cell_logs(episodes):
        rules = stage_rules(folder / "cells" / cell / "config.resolved.toml")
        done = training_done.get(cell, True)
        indices = sorted(e["stage_index"].unique())
        prev_end = 0
        for k in indices:
            s = e[e["stage_index"] == k]
            rule = rules[int(k)] if rules is not None and int(k) < len(rules) else None
            if rule is not None and rule.name != s["stage"].iloc[0]:
                rule = None  # the config's stages are not the log's: no cap or gate to compare with
            ok = s["success"].to_numpy(dtype=bool)
            end = stage_end(ok, rule) if rule is not None else None
            last = end if end is not None else len(s) - 1
            window = min(rule.window_episodes, last + 1) if rule is not None else len(s)
            if rule is not None and end is not None:
                outcome = (
                    "budget"
                    if rule.promotion != "success"
                    else ("passed gate" if end + 1 < rule.cap_episodes else "cap")
                )
            elif not done and k == indices[-1]:
                outcome = "running"
            else:
                outcome = "unknown"
            steps_end = int(s["timesteps"].iloc[last])
            rows.append(
                {
                    "cell": cell,
                    **{a: s[a].iloc[0] for a in keep},
                    "stage": s["stage"].iloc[0],
                    "stage_index": int(k),
                    "promotion": rule.promotion if rule is not None else "",
                    "episodes": last + 1,
                    "episodes_logged": len(s),
                    "cap_episodes": rule.cap_episodes if rule is not None else np.nan,
                    "steps_in_stage": steps_end - prev_end,
                    "steps_at_end": steps_end,
                    "wall_s_at_end": float(s["wall_s"].iloc[last]),
                    "success_rate_last_window": float(ok[last + 1 - window : last + 1].mean()),
                    "window_episodes": window,
                    "threshold": rule.threshold if rule is not None and rule.promotion == "success" else np.nan,
                    "outcome": outcome,
                }
            )
            prev_end = steps_end
    out = pd.DataFrame(rows)
    out["cap_episodes"] = out["cap_episodes"].astype("Int64")
    return out


#: Stage-end marker per outcome: drawn in ink (not the stage colour) so it shows on any segment.
_OUTCOME_MARKERS: dict[str, dict[str, Any]] = {
    "passed gate": dict(marker="o", ms=7.5, mfc="0.1", mec="white", mew=1.0),
    "cap": dict(marker="o", ms=7.5, mfc="white", mec="0.1", mew=1.8),
    "budget": dict(marker="|", ms=13, mfc="0.1", mec="0.1", mew=2.0),
    "running": dict(marker=">", ms=7.5, mfc="0.55", mec="0.1", mew=1.0),
    "unknown": dict(marker="x", ms=7, mfc="0.1", mec="0.1", mew=1.6),
}


def _stage_colors(gates: pd.DataFrame) -> dict[str, Any]:
    """One colour per stage name, the same in every sweep: viridis over the curriculum steps of
    :data:`harness.reporting.tables.STAGE_ORDER`; other names take greys in training order."""
    import matplotlib

    known = [s for s in T.STAGE_ORDER if s != "final"]
    cmap = matplotlib.colormaps["viridis"]
    colors: dict[str, Any] = {s: cmap(0.12 + 0.8 * i / max(len(known) - 1, 1)) for i, s in enumerate(known)}
    first = gates.groupby("stage")["stage_index"].min()
    others = sorted((s for s in first.index if s not in colors), key=lambda s: (first[s], s))
    colors.update(
        {s: matplotlib.colors.to_rgba(str(0.3 + 0.5 * i / max(len(others), 1))) for i, s in enumerate(others)}
    )
    return {s: colors[s] for s in sorted(first.index, key=lambda s: (first[s], s))}


def draw_curriculum_gates(gates: pd.DataFrame, order: list[str], labels: dict[str, str], meta: dict) -> Figure:
    """One row per cell: its curriculum stages as segments over cumulative env steps, a marker at each stage end.

    Marker shapes follow ``outcome`` (filled circle: passed its success gate; hollow: ran its cap;
    tick: promotion by budget; triangle: still running); the text in a segment is its counted episodes.
    """
    fig = F.new_figure(
        f"Curriculum gates per cell (sweep {meta['name']})",
        "Each row is one cell's training: a segment per curriculum stage from the previous stage's end to its "
        "own, over cumulative env steps; text: episodes the stage counted (k = thousand); at the row's end: "
        "training wall-clock time. Filled circle: the stage ended at its success gate (training success over "
        "its last success_window episodes reached the threshold) before its episode cap; hollow circle: it ran "
        "its whole cap; tick: promotion by budget (no gate); triangle: still training; cross: unknown (no "
        "resolved config, or the log ends before the stage did). "
        "Source: episodes.parquet and cells/CELL/config.resolved.toml.",
    )
    ax = fig.subplots()
    colors = _stage_colors(gates)
    span = max(float(gates["steps_at_end"].max()) / 1e6, 1e-9)
    y_of = {c: i for i, c in enumerate(order)}
    last_stage = gates.groupby("cell")["stage_index"].max()
    for r in gates.itertuples(index=False):
        if r.cell not in y_of:
            continue
        y = y_of[r.cell]
        x1 = r.steps_at_end / 1e6
        x0 = x1 - r.steps_in_stage / 1e6
        col = colors[r.stage]
        ax.barh(y, x1 - x0, left=x0, height=0.56, color=col, edgecolor="white", linewidth=0.6)
        if (x1 - x0) / span > 0.05:
            lum = 0.299 * col[0] + 0.587 * col[1] + 0.114 * col[2]
            n = int(r.episodes)
            text = str(n) if n < 1000 else f"{n / 1000:.1f}k" if n < 10_000 else f"{n / 1000:.0f}k"
            ax.text(
                (x0 + x1) / 2, y, text, ha="center", va="center", fontsize=6.5, color="white" if lum < 0.5 else "black"
            )
        if r.stage_index == last_stage[r.cell]:
            wall = f"{r.wall_s_at_end:.0f} s" if r.wall_s_at_end < 600 else f"{r.wall_s_at_end / 60:.0f} min"
            ax.text(x1 + span * 0.012, y, wall, va="center", fontsize=6.5, color="0.35")
        ax.plot([x1], [y], ls="", zorder=4, **_OUTCOME_MARKERS[r.outcome])
    ax.set_yticks(range(len(order)), [labels.get(c, c) for c in order], fontsize=7.5)
    ax.set_ylim(len(order) - 0.4, -0.6)
    ax.set_xlim(0, span * 1.08)
    ax.set_xlabel("cumulative env steps (millions)")
    ax.grid(axis="x", color="0.9", lw=0.6)
    ax.set_axisbelow(True)
    for yy in range(len(order)):
        ax.axhline(yy, color="0.93", lw=0.5, zorder=0)
    stage_handles = [Patch(facecolor=c, label=s) for s, c in colors.items()]
    seen = [o for o in GATE_OUTCOMES if o in set(gates["outcome"])]
    outcome_handles = [Line2D([], [], ls="", label=o, **_OUTCOME_MARKERS[o]) for o in seen]
    spacer = Patch(facecolor="none", edgecolor="none", label="")
    heading = Patch(facecolor="none", edgecolor="none", label="stage end:")
    fig.legend(handles=[*stage_handles, spacer, heading, *outcome_handles], loc="outside right upper", title="stage")
    return fig


def _cell_labels(meta: dict, axes: list[str]) -> dict[str, str]:
    """Row label per cell id: its non-seed axis values (last part of the key) and seed, e.g. ``rnd=true, seed 1``."""
    return {
        c["id"]: ", ".join(
            [f"{k.split('.')[-1]}={_fmt(c['axes'][k])}" for k in axes if k != "seed"]
            + ([f"seed {c['axes']['seed']}"] if "seed" in c["axes"] else [])
        )
        for c in meta["cells"]
    }


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def build_sweep_report(folder: str | Path, out_dir: str | Path, title: str | None = None, dpi: int = 150):
    """Write the ablation pages of a sweep folder into ``out_dir`` (report.pdf, NN_*.png/csv, figures.csv).

    Returns a :class:`harness.reporting.build.ReportSummary`.
    """
    from harness.reporting.build import _Page, write_pages

    st = load_sweep_tables(folder)
    meta, res, factors = st.meta, st.results, st.factors
    cells = (
        st.cells
        if st.cells is not None
        else pd.DataFrame(
            {
                "cell": [c["id"] for c in meta["cells"]],
                "state": "unknown",
                "timesteps": np.nan,
                "train_wall_s": np.nan,
                "evals_done": 0,
                "evals_total": 0,
                "error": "",
            }
        )
    )
    missing = []
    not_done = cells[cells["state"] != "done"]
    if len(not_done):
        missing.append(
            f"{len(not_done)} of {len(cells)} cells are not done ({', '.join(not_done['cell'][:6])}"
            f"{', ...' if len(not_done) > 6 else ''}): their results are absent from the pages"
        )
    points = cell_points(res, st.axes)
    cell_labels = _cell_labels(meta, st.axes)
    pages: list[_Page] = []
    created = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    pages.append(
        _Page("10_sweep_title", "Sweep title page", cells, lambda: draw_sweep_title(meta, cells, created, missing))
    )
    sub = (
        "Bars: success pooled over every cell with that value (all trials of the other axes and seeds), Wilson "
        "95% whiskers; points: one per cell, coloured by training seed (the spread over seeds)."
    )
    for axis in factors or ["seed"]:
        tab = axis_table(res, axis, meta)
        values = [v for v in _value_order(meta, axis) if _fmt(v) in set(tab[axis].map(_fmt))]
        pages.append(
            _Page(
                f"11_success_by_{_safe(axis)}",
                f"Success by {axis}",
                tab,
                functools.partial(
                    draw_grouped, tab, points, axis, values, f"Success by {axis} (sweep {meta['name']})", sub, axis
                ),
            )
        )
    if len(factors) >= 2:
        combo = combination_table(res, factors, meta)
        pts = points.copy()
        pts["combination"] = pts.apply(lambda row: _combo_label(row, factors), axis=1)
        order = combo["combination"].drop_duplicates().tolist()
        pages.append(
            _Page(
                "12_success_by_combination",
                "Success by combination of the axes",
                combo,
                functools.partial(  # bound now: a lambda would see later pages' variables
                    draw_grouped,
                    combo,
                    pts,
                    "combination",
                    order,
                    f"Success by combination of {', '.join(factors)} (sweep {meta['name']})",
                    sub + " The CSV lists min / max / std over seeds.",
                    "combination",
                ),
            )
        )
    curves = curves_table(st.episodes, st.axes)
    if curves.empty:
        reason = "no training episodes in episodes.parquet (no cell has finished training)"
        missing.append(reason)
        pages.append(_Page("13_learning_curves", "Learning curves", None, None, reason))
    else:
        pages.append(_Page("13_learning_curves", "Learning curves", curves, lambda: draw_curves(curves, factors, meta)))

    if st.reasons.empty and not (Path(folder) / "reasons.parquet").is_file():
        reason = f"no reasons.parquet: run `uav-harness sweep merge {folder}` with this version"
        missing.append(reason)
        pages.append(_Page("14_failure_reasons", "Failure reasons per cell", None, None, reason))
    else:
        why = reasons_table(st.reasons, res, st.axes)
        cell_order = [c["id"] for c in meta["cells"] if c["id"] in set(why["cell"])]
        pages.append(
            _Page(
                "14_failure_reasons",
                "Failure reasons per cell",
                why,
                functools.partial(draw_failure_reasons, why, cell_order, cell_labels, meta),
            )
        )

    title15 = "Curriculum gates per cell"
    if st.episodes.empty:
        reason = "no training episodes in episodes.parquet (no cell has finished training): no stage ends to show"
        pages.append(_Page("15_curriculum_gates", title15, None, None, reason))
    else:
        col = "train" if "train" in cells.columns else "state"
        done = {str(c): str(v) == "done" for c, v in zip(cells["cell"], cells[col])}
        gates = gates_table(st.episodes, st.axes, st.path, done)
        gate_order = [c["id"] for c in meta["cells"] if c["id"] in set(gates["cell"])]
        pages.append(
            _Page(
                "15_curriculum_gates",
                title15,
                gates,
                functools.partial(draw_curriculum_gates, gates, gate_order, cell_labels, meta),
            )
        )

    out = Path(out_dir)
    head = title or f"uav-harness sweep report: {meta['name']}"
    summary = write_pages(pages, out, head, missing, dpi=dpi, creator="uav-harness report --sweep")
    with atomic_path(out / "results.csv") as tmp:
        res.to_csv(tmp, index=False)  # the sweep's table beside its pages
    with atomic_path(out / "cells_success.csv") as tmp:
        cell_table(points, st.axes, meta).to_csv(tmp, index=False)
    return summary


def cell_table(points: pd.DataFrame, axes: list[str], meta: dict) -> pd.DataFrame:
    """One row per cell (sweep file order), one column per figure column: success in percent, 1 decimal.

    The per-seed table a paper's results section quotes; ``trials_<column>`` give each rate's denominator.
    """
    keys = ["cell", *[a for a in axes if a in points.columns]]
    cols = points.drop_duplicates("column").sort_values("column_order")["column"].tolist()
    rate = points.pivot_table(index=keys, columns="column", values="success_rate", aggfunc="first")
    n = points.pivot_table(index=keys, columns="column", values="trials", aggfunc="first")
    out = (100 * rate[cols]).round(1).join(n[cols].add_prefix("trials_")).reset_index()
    order = {c["id"]: i for i, c in enumerate(meta["cells"])}
    return out.sort_values("cell", key=lambda s: s.map(order)).reset_index(drop=True)
