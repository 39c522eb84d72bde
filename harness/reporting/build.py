"""Build the report: evaluation result folders (+ training runs) -> PDF, PNGs and CSVs.

Pages, in order (file stems in brackets; each figure has a PNG and the CSV it plots):

0. title page: inputs, policy cards, what is missing                     [00_title, 00_inputs]
1. paper Table 1 beside this project's results per policy and backend   [01_table1]
2. success per scenario/case, point-mass vs JSBSim                       [02_success_by_case]
3. transfer gap JSBSim - point-mass per case, Newcombe CI                [03_transfer_gap]
4. goals reached per case of scenario 2 (paper Figure 15)                [04_subgoal_reach]
5. success by number of subgoals vs the paper's bounds                   [05_subgoal_count]
6. success after each curriculum step (paper Figure 14)                  [06_curriculum_steps]
7. learning curve per training run (paper Figure 10), one page per run   [07_learning_curve_RUN]
8. trajectories, one page per scenario-1/2 case (paper Figures 11, 13)   [08_trajectories_S_C]
9. termination reasons of failed trials                                  [09_failure_reasons]

A figure whose inputs are missing becomes a placeholder page (and PNG, without CSV) that
says what is missing; the title page lists every such gap. Nothing here runs a simulation.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from harness.reasons import SUBGOAL_MISSED, Reason
from harness.reporting import figures as F
from harness.reporting import tables as T
from harness.reporting.io import (
    TRIAL_KEY,
    SchemaError,
    atomic_path,
    load_episodes,
    load_results,
    load_trajectories,
)

#: Trajectory pages are drawn for these scenarios (fixed missions in missions.csv);
#: ``random`` missions differ per trial, so one goal set per case cannot be drawn.
TRAJECTORY_SCENARIOS = ("scenario1", "scenario2")
MAX_POINTS_PER_LINE = 300


@dataclass
class FigureRecord:
    """One report page: its PNG, the CSV it plots (None for placeholders) and why it is missing."""

    name: str
    title: str
    png: Path
    csv: Path | None
    missing: str | None = None


@dataclass
class ReportSummary:
    """What :func:`build_report` wrote."""

    out_dir: Path
    pdf: Path
    pages: int
    figures: list[FigureRecord] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)

    def describe(self) -> str:
        lines = [f"report: {self.pdf} ({self.pages} pages)"]
        lines += [f"  {r.name}: {'placeholder: ' + r.missing if r.missing else r.title}" for r in self.figures]
        if self.missing:
            lines.append("missing inputs:")
            lines += [f"  - {m}" for m in self.missing]
        return "\n".join(lines)


@dataclass
class _Page:
    name: str
    title: str
    data: pd.DataFrame | None
    draw: Callable[[], Figure] | None
    missing: str | None = None


def _page_or_placeholder(name: str, title: str, data: pd.DataFrame, draw: Callable[[], Figure], missing: str) -> _Page:
    """The page of ``data`` drawn by ``draw``, or, when ``data`` has no rows, a placeholder saying ``missing``."""
    if data.empty:
        return _Page(name, title, None, None, missing)
    return _Page(name, title, data, draw)


def _compress_ints(values: Sequence[int]) -> str:
    v = sorted({int(x) for x in values})
    if not v:
        return "-"
    if v == list(range(v[0], v[-1] + 1)) and len(v) > 2:
        return f"{v[0]}-{v[-1]} ({len(v)})"
    return ", ".join(map(str, v[:8])) + (f", ... ({len(v)})" if len(v) > 8 else "")


def _inputs_table(folders) -> pd.DataFrame:
    rows = []
    for f in folders:
        m, t = f.meta or {}, f.trials
        pol = t.groupby(["policy", "policy_stage"]).size()
        rows.append(
            dict(
                folder=str(f.path),
                backends=", ".join(sorted(t["backend"].unique(), key=T.backend_key)),
                aircraft=", ".join(sorted(t["aircraft"].unique())),
                trials=len(t),
                seeds=_compress_ints(m.get("seeds") or t["seed"].unique()),
                commit=str(m.get("commit", "unknown")),
                created_utc=str(m.get("created_utc", "unknown")),
                policies="; ".join(
                    f"{p} {s}: {n}"
                    for (p, s), n in sorted(pol.items(), key=lambda kv: (T.policy_key(kv[0][0]), T.stage_key(kv[0][1])))
                ),
            )
        )
    return pd.DataFrame(rows)


def _thin(d: pd.DataFrame, n: int = MAX_POINTS_PER_LINE) -> pd.DataFrame:
    if len(d) <= n:
        return d
    idx = np.unique(np.r_[np.linspace(0, len(d) - 1, n).round().astype(int), len(d) - 1])
    return d.iloc[idx]


def _outcome(r: pd.Series) -> str:
    goals = int(r["subgoals_reached"]) + int(bool(r["final_reached"]))
    text = f"{'success' if r['success'] else 'FAILED'} {goals}/{int(r['n_subgoals']) + 1} goals"
    if r["success"]:
        return text
    reason = r["termination_reason"]
    return f"{text}, " + (SUBGOAL_MISSED if reason == Reason.SUCCESS.label else reason)


def _trajectory_pages(folders, final: pd.DataFrame, missing: list[str]) -> list[_Page]:
    title = "Trajectories of representative missions"
    files = [f.trajectories_file for f in folders if f.trajectories_file is not None]
    if not files:
        why = (
            "no trajectories.parquet in any results folder; run `uav-harness evaluate` with "
            "trajectory recording enabled"
        )
        return [_Page("08_trajectories", title, None, None, why)]
    traj = pd.concat(
        [
            load_trajectories(f.trajectories_file).assign(source=i)
            for i, f in enumerate(folders)
            if f.trajectories_file is not None
        ],
        ignore_index=True,
    )
    first = final.groupby(TRIAL_KEY)["source"].min().rename("first_source").reset_index()
    traj = traj.merge(first, on=TRIAL_KEY, how="left")
    traj = traj[traj["source"] == traj["first_source"]].drop(columns=["source", "first_source"])
    final = final.sort_values("source", kind="stable").drop_duplicates(TRIAL_KEY)
    missions = [f.missions for f in folders if f.missions is not None]
    goals_all = pd.concat(missions).drop_duplicates(["scenario", "case", "goal_index"]) if missions else None
    if goals_all is None:
        missing.append("no missions.csv in any results folder: trajectory pages show no goals")
    fin = final[final["scenario"].isin(TRAJECTORY_SCENARIOS)]
    key = ["scenario", "case", "policy", "policy_stage", "seed", "trial"]
    available = set(map(tuple, traj[key].drop_duplicates().itertuples(index=False, name=None)))
    picks = T.representative_trials(fin, available)
    if not picks:
        why = "no trajectories of scenario1/scenario2 trials at the final policy_stage"
        return [_Page("08_trajectories", title, None, None, why)]
    pages = []
    by_case: dict[tuple[str, str], list[dict]] = {}
    for p in picks:
        by_case.setdefault((p["scenario"], p["case"]), []).append(p)
    outcomes = final.set_index(TRIAL_KEY)
    for (scen, case), rows in by_case.items():
        pts = []
        for row in rows:
            sel = traj[
                (traj["scenario"] == scen)
                & (traj["case"] == case)
                & (traj["policy"] == row["policy"])
                & (traj["policy_stage"] == row["policy_stage"])
                & (traj["seed"] == row["seed"])
                & (traj["trial"] == row["trial"])
            ]
            row["outcomes"] = {}
            for b, d in sorted(sel.groupby("backend"), key=lambda kv: T.backend_key(kv[0])):
                trial = (scen, case, b, row["policy"], row["policy_stage"], row["seed"], row["trial"])
                if trial not in outcomes.index:  # trajectory without a trials row: say so, do not guess
                    missing.append(f"trajectory of {trial} has no row in the trials table; not drawn")
                    continue
                r = outcomes.loc[trial]
                row["outcomes"][b] = _outcome(r)
                pts.append(_thin(d).assign(role=row["role"], success=bool(r["success"])))
        points = pd.concat(pts, ignore_index=True)[
            [
                "role",
                "scenario",
                "case",
                "backend",
                "policy",
                "policy_stage",
                "seed",
                "trial",
                "success",
                "t_s",
                "north_m",
                "east_m",
                "altitude_m",
            ]
        ]
        goals = (
            None
            if goals_all is None
            else goals_all[(goals_all["scenario"] == scen) & (goals_all["case"] == case)].sort_values("goal_index")
        )
        if goals is not None and goals.empty:
            missing.append(f"missions.csv has no goals for {scen} case {case}")
        pages.append(
            _Page(
                f"08_trajectories_{scen}_{case}",
                f"Trajectories {scen} {case}",
                points,
                functools.partial(F.draw_trajectories, points, goals, rows, scen, case),
            )
        )
    return pages


def _run_pages(runs: Sequence[Path], missing: list[str]) -> list[_Page]:
    title = "Learning curves"
    if not runs:
        reason = "no training logs given: pass training run folders with --run RUN_DIR (reads RUN_DIR/episodes.csv)"
        missing.append(reason)
        return [_Page("07_learning_curve", title, None, None, reason)]
    pages, used = [], set()
    for i, run in enumerate(runs):
        run = Path(run)
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", run.name or "run")
        name = name if name not in used else f"{name}_{i + 1}"  # two runs/NAME folders must not collide
        used.add(name)
        if not (run / "episodes.csv").is_file():
            reason = f"run folder {run} has no episodes.csv"
            missing.append(reason)
            pages.append(_Page(f"07_learning_curve_{name}", f"Learning curve {run.name}", None, None, reason))
            continue
        ep = load_episodes(run)
        if ep.empty:
            reason = f"{run / 'episodes.csv'} has no rows (no finished training episode)"
            missing.append(reason)
            pages.append(_Page(f"07_learning_curve_{name}", f"Learning curve {run.name}", None, None, reason))
            continue
        curve, bounds = T.learning_curve(ep), T.stage_boundaries(ep)
        pages.append(
            _Page(
                f"07_learning_curve_{name}",
                f"Learning curve {run.name}",
                curve,
                functools.partial(F.draw_learning_curve, curve, bounds, run.name, str(run)),
            )
        )
    return pages


def _collect(folders, runs: Sequence[Path], paper: dict[str, Any]) -> tuple[list[_Page], list[str], pd.DataFrame]:
    missing: list[str] = [p for f in folders for p in f.problems]
    # Column ``source``: index of the folder a row came from (trials of several training
    # seeds of one policy share trial keys and are pooled; each drawn trajectory comes
    # from the first folder holding its key).
    trials = pd.concat([f.trials.assign(source=i) for i, f in enumerate(folders)], ignore_index=True)
    shared = trials.duplicated(TRIAL_KEY, keep=False)
    if shared.any():
        missing.append(
            f"{int(shared.sum())} trials from different folders share the same "
            f"({', '.join(TRIAL_KEY)}), e.g. several training seeds of one policy: they are pooled "
            "in every rate; trajectories are drawn from the first folder"
        )
    final = T.final_stage_trials(trials)
    present = set(trials["backend"])
    for b, label in (("pointmass", "point-mass"), ("jsbsim", "JSBSim")):
        if b not in present:
            missing.append(
                f"no {label} results (backend '{b}'): comparisons between backends and the "
                f"transfer gap are not drawn; evaluate with --backend {b} and pass that folder"
            )
    for m in paper["table1"]["methods"]:
        if m["project_policy"] not in set(final["policy"].map(T.policy_role)):
            missing.append(
                f"no trials of policy '{m['project_policy']}' (compared with the paper's '{m['name']}' in Table 1)"
            )
    for g in paper["table1"]["groups"]:
        for c in g["cases"]:
            if not ((final["scenario"] == g["scenario"]) & (final["case"] == c)).any():
                missing.append(f"no trials of {g['scenario']} case {c} (Table 1 column '{g['column']}')")
    not_final = sorted({f"{p}: {s}" for p, s in zip(final["policy"], final["policy_stage"]) if s != "final"})
    if not_final:
        missing.append("no 'final' policy_stage for " + "; ".join(not_final) + " (its latest step is used)")

    pages: list[_Page] = []
    t1 = T.table1(final, paper)
    pages.append(_Page("01_table1", "Table 1 beside this project's results", t1, lambda: F.draw_table1(t1)))
    sbc = T.success_by_case(final)
    pages.append(_Page("02_success_by_case", "Success per scenario and case", sbc, lambda: F.draw_success_by_case(sbc)))
    gap = T.transfer_gap(sbc)
    pages.append(
        _page_or_placeholder(
            "03_transfer_gap",
            "Transfer gap JSBSim - point-mass",
            gap,
            lambda: F.draw_transfer_gap(gap),
            "needs results of the same policy and cases on both backends "
            f"(pointmass and jsbsim); backends present: {sorted(present)}",
        )
    )
    reach = T.subgoal_reach(final)
    pages.append(
        _page_or_placeholder(
            "04_subgoal_reach",
            "Goals reached per case (scenario2)",
            reach,
            lambda: F.draw_subgoal_reach(reach),
            "no scenario2 trials in the results",
        )
    )
    cnt = T.subgoal_count(final, paper)
    pages.append(_Page("05_subgoal_count", "Success by number of subgoals", cnt, lambda: F.draw_subgoal_count(cnt)))
    steps = T.curriculum_steps(trials)
    reason = (
        "only one policy_stage per policy on scenario2: evaluate the checkpoints of each "
        "curriculum step (stage1, stage2_step1, ...) to compare steps (paper Figure 14)"
    )
    if steps.empty:
        missing.append(reason)
    pages.append(
        _page_or_placeholder(
            "06_curriculum_steps",
            "Success after each curriculum step",
            steps,
            lambda: F.draw_curriculum_steps(steps),
            reason,
        )
    )
    pages += _run_pages(runs, missing)
    pages += _trajectory_pages(folders, final, missing)
    fail = T.failure_reasons(final)
    pages.append(
        _page_or_placeholder(
            "09_failure_reasons",
            "Termination reasons of failed trials",
            fail,
            lambda: F.draw_failure_reasons(fail, final["policy"].unique()),
            "no failed trials: every trial succeeded",
        )
    )
    return pages, missing, trials


def build_report(
    results: Sequence[str | Path],
    out_dir: str | Path,
    runs: Sequence[str | Path] = (),
    title: str | None = None,
    *,
    dpi: int = 150,
    paper_results: str | Path | None = None,
) -> ReportSummary:
    """Read evaluation result folders (and optional training run folders) and write a report.

    Writes into ``out_dir``: ``report.pdf`` (one page per figure), ``NN_name.png`` per
    page, ``NN_name.csv`` with exactly the numbers each figure plots, and ``figures.csv``
    (the page list). Stale ``NN_*.png/csv`` files of an earlier report are removed. All
    writes are atomic. Raises :class:`SchemaError` for a missing or malformed table.
    """
    if not results:
        raise SchemaError(
            "no evaluation results folder given; pass at least one --out folder of `uav-harness evaluate`"
        )
    out = Path(out_dir)
    unique = list(dict.fromkeys(Path(p).resolve() for p in results))
    folders = [load_results(p) for p in unique]
    paper = T.load_paper_results(paper_results)
    pages, missing, trials = _collect(folders, [Path(r) for r in runs], paper)
    if len(unique) < len(results):
        missing.insert(0, f"{len(results) - len(unique)} results folder(s) given more than once were read once")
    missing = list(dict.fromkeys(missing))
    created = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    inputs = _inputs_table(folders)
    cards, seen = [], set()
    for f in folders:
        card = (f.meta or {}).get("policy_card")
        if card is not None and json.dumps(card, sort_keys=True, default=str) not in seen:
            seen.add(json.dumps(card, sort_keys=True, default=str))
            cards.append((str(f.path), card))
    head = title or (
        "uav-harness report: "
        + ", ".join(sorted(set(trials["backend"]), key=T.backend_key))
        + " evaluation of "
        + ", ".join(sorted(set(trials["policy"]), key=T.policy_key))
    )
    pages.insert(
        0, _Page("00_title", "Title page", inputs, lambda: F.draw_title(head, created, inputs, cards, missing))
    )

    return write_pages(pages, out, head, missing, dpi=dpi)


def write_pages(
    pages: Sequence[_Page],
    out: Path,
    head: str,
    missing: list[str],
    *,
    dpi: int = 150,
    creator: str = "uav-harness report",
) -> ReportSummary:
    """Draw ``pages`` into ``out``: report.pdf, ``NN_name.png`` and ``NN_name.csv`` per page, figures.csv.

    Stale ``NN_*.png/csv`` files of an earlier report are removed; every write is atomic.
    """
    out.mkdir(parents=True, exist_ok=True)
    records: list[FigureRecord] = []
    pdf_path = out / "report.pdf"
    with atomic_path(pdf_path) as tmp_pdf:
        with PdfPages(tmp_pdf, metadata={"Title": head, "Creator": creator}) as pdf:
            for page in pages:
                fig = page.draw() if page.draw is not None else F.placeholder(page.title, page.missing or "")
                png = out / f"{page.name}.png"
                with atomic_path(png) as tmp:
                    fig.savefig(tmp, format="png", dpi=dpi)
                fig.set_layout_engine("none")  # keep the layout just computed; do not redo it for the PDF
                pdf.savefig(fig)
                csv = None
                if page.data is not None:
                    csv = out / ("00_inputs.csv" if page.name == "00_title" else f"{page.name}.csv")
                    with atomic_path(csv) as tmp:
                        page.data.to_csv(tmp, index=False)
                records.append(FigureRecord(page.name, page.title, png, csv, page.missing))
    written = {r.png.name for r in records} | {r.csv.name for r in records if r.csv}
    for stale in out.iterdir():
        if re.fullmatch(r"\d\d_.*\.(png|csv)", stale.name) and stale.name not in written:
            stale.unlink()
    manifest = pd.DataFrame(
        [
            dict(name=r.name, title=r.title, png=r.png.name, csv=r.csv.name if r.csv else "", missing=r.missing or "")
            for r in records
        ]
    )
    with atomic_path(out / "figures.csv") as tmp:
        manifest.to_csv(tmp, index=False)
    return ReportSummary(out, pdf_path, len(records), records, missing)
