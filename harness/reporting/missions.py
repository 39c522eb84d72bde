"""Top-view drawing of a mission set (``uav-harness missions --plot``); plain tables in, no simulation.

Input is the goals table of :func:`harness.missionsets.goals_table`: one row per point with
``mission``, ``goal_index`` (-1 for the start), ``kind`` (``start`` | ``subgoal`` | ``final``),
``north_m``, ``east_m``, and optionally the turns per mission (degrees, right positive).
Up to :data:`GRID_MAX` missions are drawn one panel each with their turn angles written at
the subgoals; more are overlaid in one panel, coloured by the direction of the first turn.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from harness.reporting.figures import new_figure

GRID_MAX = 16
LEFT_COLOR, RIGHT_COLOR, NONE_COLOR = "#0072B2", "#D55E00", "0.4"  # Okabe-Ito blue / vermillion


def _polyline(g: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    g = g.sort_values("goal_index")
    return g["east_m"].to_numpy(float) / 1000.0, g["north_m"].to_numpy(float) / 1000.0


def _first_turn_color(turns: Sequence[float] | None) -> str:
    if not turns:
        return NONE_COLOR
    return LEFT_COLOR if turns[0] < 0 else RIGHT_COLOR


def _box(ax, world_km: Sequence[float] | None) -> None:
    if world_km is None:
        return
    n0, n1, e0, e1 = world_km
    ax.plot([e0, e1, e1, e0, e0], [n0, n0, n1, n1, n0], color="0.6", lw=0.8, ls="--")


def draw_missions_top_view(
    goals: pd.DataFrame,
    turns: Mapping[str, Sequence[float]] | None = None,
    title: str = "Missions (top view)",
    world_km: Sequence[float] | None = None,
) -> Figure:
    """The missions of ``goals`` seen from above (east right, north up, km).

    ``world_km``: (north_min, north_max, east_min, east_max) of the world box, drawn dashed.
    """
    turns = turns or {}
    labels = list(dict.fromkeys(goals["mission"]))
    if not labels:
        raise ValueError("no missions to draw: the goals table is empty")
    if len(labels) <= GRID_MAX:
        cols = min(4, len(labels))
        rows = math.ceil(len(labels) / cols)
        fig = new_figure(
            title,
            "right turns positive; triangle = start, numbers = subgoals, F = final goal",
            size=(3.2 * cols + 0.6, 3.4 * rows + 0.8),
        )
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
        for ax, label in zip(axes, labels):
            g = goals[goals["mission"] == label]
            e, n = _polyline(g)
            t = list(turns.get(label, []))
            ax.plot(e, n, "-", color=_first_turn_color(t), lw=1.2)
            ax.plot(e[0], n[0], marker="^", color="black", ms=7, ls="none")
            for k in range(1, len(e)):
                tag = "F" if k == len(e) - 1 else str(k)
                ax.plot(e[k], n[k], marker="s" if tag == "F" else "o", color="#222222", ms=4, ls="none")
                text = tag if k - 1 >= len(t) else f"{tag}  {t[k - 1]:+.0f}°"
                ax.annotate(text, (e[k], n[k]), xytext=(4, 4), textcoords="offset points", fontsize=7)
            ax.set_title(label, fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(color="0.92", lw=0.5)
            ax.set_xlabel("east (km)")
            ax.set_ylabel("north (km)")
        for ax in axes[len(labels) :]:
            ax.set_visible(False)
        return fig
    fig = new_figure(
        title,
        f"{len(labels)} missions overlaid; colour = direction of the first subgoal turn "
        "(blue left, vermillion right, grey none); triangle = start",
        size=(8.27, 8.27),
    )
    ax = fig.subplots()
    alpha = max(0.08, min(0.6, 30.0 / len(labels)))
    for label in labels:
        e, n = _polyline(goals[goals["mission"] == label])
        ax.plot(e, n, "-", color=_first_turn_color(list(turns.get(label, []))), lw=0.7, alpha=alpha)
    starts = goals[goals["kind"] == "start"]
    ax.plot(starts["east_m"] / 1000.0, starts["north_m"] / 1000.0, marker="^", color="black", ms=7, ls="none")
    _box(ax, world_km)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(color="0.92", lw=0.5)
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    return fig


def save_missions_plot(
    path: str | Path,
    goals: pd.DataFrame,
    turns: Mapping[str, Sequence[float]] | None = None,
    title: str = "Missions (top view)",
    world_km: Sequence[float] | None = None,
    dpi: int = 150,
) -> Path:
    """Draw :func:`draw_missions_top_view` and write it to ``path`` (PNG, or any matplotlib format)."""
    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    fig = draw_missions_top_view(goals, turns, title, world_km)
    fig.savefig(p, dpi=dpi)
    return p
