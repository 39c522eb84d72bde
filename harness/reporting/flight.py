"""The figure of one ``uav-harness fly`` flight: 3D, top and side views with goals and reach times.

:func:`draw_flight` takes two tables and nothing else (no simulation imports):

* ``trajectories``: evaluate's trajectory columns (``docs/data-contracts.md``), one row per
  copy (``trial``) and step;
* ``goals``: one row per copy and goal as written by ``fly`` (``goals.csv``): ``trial``,
  ``goal_index``, ``kind`` (``start`` | ``subgoal`` | ``final`` | ``removed``), ``north_m``,
  ``east_m``, ``altitude_m``, ``radius_m``, ``reach_time_s``, ``added_at_s``,
  ``removed_at_s`` (NaN where not applicable).

The views and goal markers are those of the report's trajectory pages
(:func:`harness.reporting.figures.trajectory_axes`, ``_draw_goals``); on top of them each goal
carries its reach time (or "k/N copies, t1-t2 s" for several copies), goals given by a timed
event say when, goals an event removed are crossed out, and the title counts successes.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from harness.reasons import mission_success
from harness.reporting.figures import (
    _draw_goals,
    backend_color,
    backend_label,
    new_figure,
    style_trajectory_axes,
    trajectory_axes,
)

FLOWN_KINDS = ("subgoal", "final")
FLIGHT_FIGSIZE_IN = (13.0, 6.2)


def flight_success(goals: pd.DataFrame) -> pd.Series:
    """Per copy (index ``trial``): the success rule (:func:`harness.reasons.mission_success`) on the goals
    of its final mission, a goal counting as reached when it has a reach time."""
    flown = goals[goals["kind"].isin(FLOWN_KINDS)]
    return flown.groupby("trial")["reach_time_s"].apply(lambda t: mission_success(t.notna()))


def unique_goals(goals: pd.DataFrame) -> pd.DataFrame:
    """Goals merged over the copies: one row per distinct goal with reach counts and time range.

    Columns: the goal columns of the first copy having it, ``n_trials`` (copies with this
    goal), ``n_reached``, ``reach_min_s``, ``reach_max_s``, ``added_at_s``, ``removed_at_s``.
    """
    keys = ["kind", "goal_index", "north_m", "east_m", "altitude_m"]
    g = goals[goals["kind"] != "start"]
    if g.empty:
        return g.assign(n_trials=0, n_reached=0, reach_min_s=np.nan, reach_max_s=np.nan)
    out = (
        g.groupby(keys, sort=False, dropna=False)
        .agg(
            radius_m=("radius_m", "first"),
            n_trials=("trial", "nunique"),
            n_reached=("reach_time_s", "count"),
            reach_min_s=("reach_time_s", "min"),
            reach_max_s=("reach_time_s", "max"),
            added_at_s=("added_at_s", "min"),
            removed_at_s=("removed_at_s", "min"),
        )
        .reset_index()
    )
    out["_removed"] = out["kind"] == "removed"
    return out.sort_values(["_removed", "goal_index"], kind="stable").drop(columns="_removed").reset_index(drop=True)


def _reach_text(r: pd.Series, n_copies: int) -> str:
    if n_copies == 1:
        text = f"reached {r['reach_min_s']:.0f} s" if r["n_reached"] else "not reached"
    else:
        text = f"{int(r['n_reached'])}/{int(r['n_trials'])} reached"
        if r["n_reached"]:
            lo, hi = r["reach_min_s"], r["reach_max_s"]
            text += f", {lo:.0f} s" if lo == hi else f", {lo:.0f}-{hi:.0f} s"
    if not math.isnan(r["added_at_s"]):
        text += f"\n(added at {r['added_at_s']:.0f} s)"
    return text


def draw_flight(trajectories: pd.DataFrame, goals: pd.DataFrame, title: str | None = None) -> Figure:
    """3D / top / side views of every copy of one flight, goals marked with their reach times."""
    copies = sorted(trajectories["trial"].unique())
    n = len(copies)
    ok = flight_success(goals).reindex(copies, fill_value=False)
    backend = str(trajectories["backend"].iloc[0])
    policy = str(trajectories["policy"].iloc[0])
    case = str(trajectories["case"].iloc[0])
    if title is None:
        flown = goals[(goals["trial"] == copies[0]) & goals["kind"].isin(FLOWN_KINDS)]
        if n == 1:
            t_end = float(trajectories["t_s"].max())
            outcome = (
                f"all {len(flown)} goals reached in {t_end:.0f} s"
                if ok.iloc[0]
                else f"{int(flown['reach_time_s'].notna().sum())} of {len(flown)} goals reached"
            )
        else:
            outcome = f"{int(ok.sum())}/{n} copies reached every goal"
        title = f"Flight '{case}': {policy} policy on {backend_label(backend)} - {outcome}"
    note = (
        "numbers: goal order, F: final goal; a goal is reached within its radius; labels: reach time in sim "
        "seconds" + (f"; {n} seeded copies (perturbed starts) drawn together" if n > 1 else "")
    )
    fig = new_figure(title, size=FLIGHT_FIGSIZE_IN)
    ax3, axt, axs = trajectory_axes(fig)
    color = backend_color(backend)
    lw, alpha = (1.3, 1.0) if n == 1 else (0.9, 0.55)
    for trial, d in trajectories.sort_values("t_s").groupby("trial"):
        e, nn, h = d["east_m"].to_numpy() / 1000, d["north_m"].to_numpy() / 1000, d["altitude_m"].to_numpy()
        ax3.plot(e, nn, h, color=color, lw=lw, alpha=alpha)
        axt.plot(e, nn, color=color, lw=lw, alpha=alpha)
        axs.plot(nn, h, color=color, lw=lw, alpha=alpha)
        mk = dict(marker="o" if ok.get(trial, False) else "X", color=color, ms=6, ls="none", mec="black", mew=0.5)
        axt.plot(e[-1], nn[-1], **mk)
        axs.plot(nn[-1], h[-1], **mk)
        ax3.plot([e[-1]], [nn[-1]], [h[-1]], **mk)
    starts = goals[goals["kind"] == "start"]
    ug = unique_goals(goals)
    flown = ug[ug["kind"].isin(FLOWN_KINDS)]
    _draw_goals(ax3, axt, axs, pd.concat([starts[starts["trial"] == copies[0]], flown], ignore_index=True))
    for _, r in flown.iterrows():
        axt.annotate(
            _reach_text(r, n),
            (r["east_m"] / 1000 + r["radius_m"] / 1000, r["north_m"] / 1000),
            xytext=(4, 0),
            textcoords="offset points",
            va="center",
            fontsize=7.5,
            color="0.15",
            bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.8", lw=0.5, alpha=0.75),
        )
    removed = ug[ug["kind"] == "removed"]
    for _, r in removed.iterrows():
        e, nn, h = r["east_m"] / 1000, r["north_m"] / 1000, r["altitude_m"]
        for ax, xy in ((axt, (e, nn)), (axs, (nn, h))):
            ax.plot(*xy, marker="x", color="#B00000", ms=7, mew=1.5, ls="none", zorder=6)
        ax3.plot([e], [nn], [h], marker="x", color="#B00000", ms=6, ls="none")
        axt.annotate(
            f"removed at {r['removed_at_s']:.0f} s",
            (e, nn),
            xytext=(-5, -10),
            textcoords="offset points",
            ha="right",
            fontsize=7,
            color="#B00000",
        )
    _mark_events(axt, trajectories[trajectories["trial"] == copies[0]], ug)
    style_trajectory_axes(ax3, axt, axs)
    handles = [
        Line2D([], [], color=color, lw=1.5, label=f"flight ({backend_label(backend)})"),
        Line2D([], [], marker="^", color="black", ls="none", label="start"),
        Patch(fc="0.45", alpha=0.3, ec="0.45", label="subgoal and radius"),
        Patch(fc="#222222", alpha=0.3, ec="#222222", label="final goal and radius"),
        Line2D([], [], marker="o", color="0.5", mec="black", ls="none", label="end: every goal reached"),
        Line2D([], [], marker="X", color="0.5", mec="black", ls="none", label="end: failure"),
    ]
    if ug["added_at_s"].notna().any():
        handles.append(
            Line2D([], [], marker="D", color="#E69F00", mec="black", ls="none", label="aircraft when goals changed")
        )
    if len(removed):
        handles.append(Line2D([], [], marker="x", color="#B00000", ls="none", label="goal removed in flight"))
    fig.legend(
        handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8, title=note, title_fontsize=8
    )
    return fig


def _mark_events(axt, traj: pd.DataFrame, ug: pd.DataFrame) -> None:
    """A diamond on the top view where copy 0 was when an event changed its goals."""
    times = sorted(set(ug["added_at_s"].dropna()) | set(ug["removed_at_s"].dropna()))
    if traj.empty:
        return
    t = traj["t_s"].to_numpy()
    for at in times:
        j = int(np.searchsorted(t, at))
        if j >= len(t):
            continue
        e, nn = traj["east_m"].iloc[j] / 1000, traj["north_m"].iloc[j] / 1000
        axt.plot(e, nn, marker="D", color="#E69F00", mec="black", mew=0.5, ms=6, ls="none", zorder=5)
        axt.annotate(
            f"{at:.0f} s", (e, nn), xytext=(-4, 5), textcoords="offset points", ha="right", fontsize=7, color="#8A5A00"
        )
