"""Drawing the report figures from the tables of :mod:`harness.reporting.tables`.

Each ``draw_*`` function takes exactly the DataFrame saved as that figure's CSV and
returns a :class:`matplotlib.figure.Figure` (no pyplot state, so no GUI backend is needed).
Conventions: A4 landscape pages, rates in percent, Wilson 95% whiskers, one colour per
backend (:data:`BACKEND_COLORS`) and per policy (:data:`POLICY_COLORS`, Okabe-Ito
colour-blind-safe palette), curriculum steps and goal indices on ordered colour maps.
"""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING, Any, Literal, Sequence, cast

import matplotlib
import matplotlib.colors
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from harness.reasons import SUBGOAL_MISSED
from harness.reporting.tables import RANDOM_COUNT_SUFFIX, backend_key, case_key, policy_key, stage_key
from harness.results import is_random_scenario, random_preset_of

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

PAGE_IN = (11.69, 8.27)  # A4 landscape, inches
BACKEND_COLORS = {"pointmass": "#0072B2", "jsbsim": "#D55E00"}
BACKEND_LABELS = {"pointmass": "point-mass (3-DoF)", "jsbsim": "JSBSim"}
POLICY_COLORS = {"curriculum": "#009E73", "baseline": "#CC79A7", "scripted": "#7F7F7F"}
_EXTRA_COLORS = ["#56B4E9", "#E69F00", "#000000", "#8C564B"]  # no yellow: policy names are drawn as titles on white
SCENARIO_SHORT = {"scenario1": "S1", "scenario2": "S2", "scenario2_gentle": "S2g", "random": "rand"}
FONT: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "figure.titlesize": 12,
}


def _fallback(name: str, table: dict[str, str]) -> str:
    if name in table:
        return table[name]
    return _EXTRA_COLORS[sum(map(ord, name)) % len(_EXTRA_COLORS)]


def backend_color(b: str) -> str:
    return _fallback(b, BACKEND_COLORS)


def policy_color(p: str) -> str:
    return _fallback(p, POLICY_COLORS)


def backend_label(b: str) -> str:
    return BACKEND_LABELS.get(b, b)


def case_label(scenario: str, case: str) -> str:
    """Short x-axis label: ``S2 c``; a random preset's pooled count (``3 subgoals``) reads ``hard 3sg``."""
    if is_random_scenario(scenario) and case.endswith(RANDOM_COUNT_SUFFIX):
        return f"{random_preset_of(scenario)} {case.removesuffix(RANDOM_COUNT_SUFFIX)}sg"
    return f"{SCENARIO_SHORT.get(scenario, scenario)} {case}"


def new_figure(
    title: str,
    subtitle: str | None = None,
    size: tuple[float, float] = PAGE_IN,
    layout: Literal["constrained", "compressed", "tight"] | None = "constrained",
) -> Figure:
    """A page-sized figure with a bold title and an optional one-line subtitle."""
    with matplotlib.rc_context(FONT):
        fig = Figure(figsize=size, layout=layout)
    # left-aligned: a wide legend at the right of the page ("outside right upper") ran over a centred title
    fig.suptitle(title, fontweight="bold", x=0.01, ha="left")
    if subtitle:
        fig.supxlabel(textwrap.fill(subtitle, 180), fontsize=8, color="0.3")
    return fig


def placeholder(title: str, reason: str) -> Figure:
    """A page saying what is missing and how to get it, in place of a figure."""
    fig = new_figure(title, layout=None)
    fig.text(0.5, 0.55, "Not available", ha="center", va="center", fontsize=20, color="0.4")
    fig.text(0.5, 0.45, "\n".join(textwrap.wrap(reason, 100)), ha="center", va="top", fontsize=11)
    return fig


def _pct(v: Any) -> np.ndarray:
    return 100.0 * np.asarray(v, dtype=float)


def _err(df: pd.DataFrame) -> np.ndarray:
    r, lo, hi = (_pct(df[c]) for c in ("success_rate", "ci_low", "ci_high"))
    return np.vstack([np.nan_to_num(r - lo), np.nan_to_num(hi - r)])


def _n_text(n: pd.Series) -> str:
    lo, hi = int(n.min()), int(n.max())
    return f"n = {lo} trials per bar" if lo == hi else f"n = {lo}-{hi} trials per bar"


def _cases(df: pd.DataFrame) -> list[tuple[str, str]]:
    return sorted(set(zip(df["scenario"], df["case"])), key=lambda sc: case_key(*sc))


CASE_LABELS_FLAT_MAX = 12  #: more cases than this on one axis: tilt their labels so that neighbours do not overlap


def _case_axis(ax, cases: Sequence[tuple[str, str]]) -> None:
    ax.set_xticks(range(len(cases)), [case_label(*c) for c in cases])
    if len(cases) > CASE_LABELS_FLAT_MAX:
        for t in ax.get_xticklabels():
            t.set_rotation(35)
            t.set_horizontalalignment("right")
            t.set_rotation_mode("anchor")
    ax.set_xlim(-0.6, len(cases) - 0.4)
    for i in range(1, len(cases)):  # dotted line between scenarios
        if cases[i][0] != cases[i - 1][0]:
            ax.axvline(i - 0.5, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("scenario and case")


def _percent_axis(ax, label: str = "success rate (%)") -> None:
    ax.set_ylim(0, 109)
    ax.set_yticks(range(0, 101, 20))
    ax.set_ylabel(label)
    ax.grid(axis="y", color="0.9", lw=0.6)
    ax.set_axisbelow(True)


def _bars(
    ax, x: np.ndarray, df: pd.DataFrame, width: float, color: Any, label: str | None = None, ecolor: str = "0.15"
) -> None:
    """Bars of ``success_rate`` (percent) with Wilson whiskers; a measured 0 reads "0", no data "n/a"."""
    r = _pct(df["success_rate"])
    ax.bar(x, r, width, color=color, label=label, edgecolor="white", lw=0.5)
    ax.errorbar(x, r, yerr=_err(df), fmt="none", ecolor=ecolor, elinewidth=0.7, capsize=min(2.0, 40 * width))
    for xx, rr in zip(np.atleast_1d(x), r):
        if np.isnan(rr) or rr == 0:
            ax.text(
                xx,
                1.0,
                "n/a" if np.isnan(rr) else "0",
                ha="center",
                va="bottom",
                fontsize=7,
                color="0.35",
                rotation=90 if np.isnan(rr) else 0,
            )


def _legend_right(fig: Figure, ax, title: str | None = None, handles=None) -> None:
    """Legend outside the axes, at the right of the page (never over data)."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    fig.legend(handles=handles, loc="outside right upper", title=title)


# ----------------------------------------------------------------------------- pages
def draw_title(
    title: str, created_utc: str, inputs: pd.DataFrame, cards: list[tuple[str, Any]], missing: list[str]
) -> Figure:
    """Title page: inputs (backend, aircraft, trials, seeds, commit), policy cards, what is missing."""
    fig = new_figure(title, layout=None)
    y = 0.90

    def line(
        text: str,
        size: float = 9,
        family: str = "sans-serif",
        weight: str = "normal",
        color: str = "black",
        indent: float = 0.06,
    ) -> None:
        nonlocal y
        if y < 0.03:
            return
        if y < 0.06:  # page full: say so rather than drop lines silently
            text, size, color, weight = "... (more: see 00_inputs.csv and the report summary)", 8.5, "0.4", "normal"
        fig.text(indent, y, text, fontsize=size, family=family, weight=weight, color=color, va="top")
        y -= size / 72 / PAGE_IN[1] * 1.45

    line(
        f"Report created {created_utc}. Reproduction of Kim et al., Drones 2025, 9(1), 26 (doi:10.3390/drones9010026).",
        9,
        color="0.3",
    )
    y -= 0.01
    line("Evaluation results", 11, weight="bold")
    for _, r in inputs.iterrows():
        line(f"{r['folder']}", 8.5, family="monospace")
        line(
            f"backend {r['backends']}; aircraft {r['aircraft']}; {r['trials']} trials; "
            f"seeds {r['seeds']}; commit {r['commit']}; evaluated {r['created_utc']}",
            8.5,
            indent=0.08,
        )
        for w in textwrap.wrap(f"policies (stage: trials): {r['policies']}", 150):
            line(w, 8.5, indent=0.08)
    y -= 0.01
    line("Policy cards (meta.json policy_card)", 11, weight="bold")
    if not cards:
        line("none recorded", 8.5, color="0.4")
    for where, card in cards:
        line(where, 8.5, family="monospace")
        items = card.items() if isinstance(card, dict) else [("card", card)]
        # scalars and short lists first; nested tables (e.g. the card's measured results) by name only
        flat = [(k, v) for k, v in items if not isinstance(v, dict)]
        nested = [k for k, v in items if isinstance(v, dict)]
        for k, v in flat[:16]:
            for w in textwrap.wrap(f"{k}: {v}", 150)[:2]:
                line(w, 8.5, indent=0.08)
        if nested:
            line(f"also in the card file: {', '.join(nested)}", 8.5, indent=0.08)
    y -= 0.01
    line("Missing or incomplete inputs", 11, weight="bold", color="#B00000" if missing else "black")
    if not missing:
        line("none: every figure was drawn", 8.5)
    for m in missing:
        for i, w in enumerate(textwrap.wrap(m, 150)):
            line(("- " if i == 0 else "  ") + w, 8.5)
    return fig


def _tint(color: str, amount: float = 0.18) -> str:
    r, g, b = matplotlib.colors.to_rgb(color)
    return matplotlib.colors.to_hex((r * amount + (1 - amount), g * amount + (1 - amount), b * amount + (1 - amount)))


def draw_table1(df: pd.DataFrame) -> Figure:
    """Paper Table 1 beside this project's results, as a table and as bars with Wilson CIs."""
    fig = new_figure(
        "Table 1 of the paper beside this project's results",
        "Project: success rate [Wilson 95% CI] successes/trials, pooled over the cases of each "
        "column (mapping in curriculum/paper_results.toml: Simple = scenario1 a-c, Case 1 & 2 = "
        "scenario2 a, b, Case 3 & 4 = scenario2 c, d). Paper: as published (30 trials per case, "
        "no CI given).",
    )
    columns = list(dict.fromkeys(df["column"]))
    entries = []  # (label, counterpart, backend, per-column frame, color)
    for (source, method, policy, backend), g in df.groupby(["source", "method", "policy", "backend"], sort=False):
        g = g.set_index("column").reindex(columns)
        if source == "paper":
            entries.append(("Paper (Kim et al. 2025)", method, "", g, "#9E9E9E"))
        else:
            entries.append(
                (f"{policy} ({g['policy_stage'].iloc[0]})", method or "-", backend, g, backend_color(backend))
            )
    top, bottom = cast(np.ndarray, fig.subfigures(2, 1, height_ratios=[1.0, 1.2]))  # 2 x 1: an array
    ax = top.add_subplot()
    ax.axis("off")
    text = []
    for label, method, backend, g, _ in entries:
        if not backend:
            cells = [f"{100 * r:.0f}%" for r in g["success_rate"]]
        else:
            cells = [
                # one decimal: 199/200 is 99.5 %, not a rounded "100%" beside 200/200
                f"{100 * r['success_rate']:.1f}% [{100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f}]  "
                f"{int(r['successes'])}/{int(r['trials'])}"
                if r["trials"] > 0
                else "no trials"
                for _, r in g.iterrows()
            ]
        text.append([label, method, backend_label(backend) if backend else "", *cells])
    header = ["source / policy (stage)", "paper counterpart", "backend", *columns]
    tab = ax.table(
        cellText=text,
        colLabels=header,
        bbox=[0, 0, 1, 1],
        cellLoc="center",
        colWidths=[0.20, 0.20, 0.11] + [0.49 / len(columns)] * len(columns),  # room for "NAME-sN:curriculum (final)"
    )
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    for (r, c), cell in tab.get_celld().items():
        if r == 0:
            cell.set_text_props(weight="bold")
            cell.set_facecolor("#DDDDDD")
            continue
        label, _, backend, _, color = entries[r - 1]
        cell.set_facecolor(_tint(color) if backend else "#F2F2F2")
        if c == 0 and backend:
            cell.get_text().set_color(policy_color(label.split(" ")[0]))
            # bold 8 pt fits ~30 characters (underscores are wide); a longer label shrinks, not clipped
            cell.set_text_props(weight="bold", fontsize=min(8.0, 8.0 * 30 / len(label)))
    ylabels = [f"{lab}: {m}" if not b else f"{lab}, {backend_label(b)}" for lab, m, b, _, _ in entries]
    y = np.arange(len(entries))
    axes = bottom.subplots(1, len(columns), sharey=True)
    for j, col in enumerate(columns):
        axb = axes[j]
        rate = np.array([_pct(g.loc[col, "success_rate"]) for *_, g, _ in entries], dtype=float)
        lo = np.array([_pct(g.loc[col, "ci_low"]) for *_, g, _ in entries], dtype=float)
        hi = np.array([_pct(g.loc[col, "ci_high"]) for *_, g, _ in entries], dtype=float)
        colors = [c if b else "#BDBDBD" for _, _, b, _, c in entries]
        axb.barh(y, np.nan_to_num(rate), 0.7, color=colors)
        has = ~np.isnan(lo)
        axb.errorbar(
            rate[has],
            y[has],
            xerr=np.vstack([rate - lo, hi - rate])[:, has],
            fmt="none",
            ecolor="0.15",
            elinewidth=0.7,
            capsize=2,
        )
        for yy, rr in zip(y, rate):
            if rr == 0:
                axb.text(1, yy, "0", va="center", fontsize=6, color="0.35")
        axb.set_yticks(y, ylabels, fontsize=7)
        axb.set_xlim(0, 103)
        axb.set_xticks(range(0, 101, 25))
        axb.set_xlabel("success rate (%)")
        axb.set_title(col, fontsize=9)
        axb.grid(axis="x", color="0.9", lw=0.6)
        axb.set_axisbelow(True)
    axes[0].invert_yaxis()
    handles = [Patch(color="#BDBDBD", label="paper (as published)")] + [
        Patch(color=backend_color(b), label=backend_label(b))
        for b in dict.fromkeys(b for _, _, b, _, _ in entries if b)
    ]
    bottom.legend(handles=handles, loc="outside right upper", title="bars")
    return fig


def draw_success_by_case(df: pd.DataFrame) -> Figure:
    """Grouped bars: success per scenario/case, one bar per backend, one panel per policy."""
    policies = sorted(df["policy"].unique(), key=policy_key)
    backends = sorted(df["backend"].unique(), key=backend_key)
    cases = _cases(df)
    fig = new_figure(
        "Success rate per scenario and case: point-mass vs JSBSim",
        f"Whiskers: Wilson 95% CI; {_n_text(df['trials'])}. Success = every subgoal then the "
        "final goal reached in order within the goal radius (2 km).",
    )
    axes = fig.subplots(len(policies), 1, sharex=True, squeeze=False)[:, 0]
    width = 0.8 / len(backends)
    for ax, policy in zip(axes, policies):
        d = df[df["policy"] == policy]
        for j, b in enumerate(backends):
            db = d[d["backend"] == b].set_index(["scenario", "case"]).reindex(cases)
            x = np.arange(len(cases)) + (j - (len(backends) - 1) / 2) * width
            _bars(ax, x, db, width, backend_color(b), backend_label(b))
        _percent_axis(ax, "success rate (%)" if len(axes) <= 3 else "success (%)")  # stacked thin panels: short label
        ax.set_title(f"policy: {policy} ({d['policy_stage'].iloc[0]})", color=policy_color(policy), loc="left")
        _case_axis(ax, cases)
    _legend_right(fig, axes[0], "backend")
    for ax in axes[:-1]:
        ax.set_xlabel("")
    return fig


def draw_transfer_gap(df: pd.DataFrame) -> Figure:
    """JSBSim minus point-mass success per case and policy, Newcombe 95% CI whiskers."""
    fig = new_figure(
        "Transfer gap: JSBSim minus point-mass success rate per case",
        "Points: difference of success rates; whiskers: Newcombe (1998, method 10) 95% CI "
        "of the difference from the two Wilson intervals. Below 0: worse on JSBSim.",
    )
    ax = fig.add_subplot()
    cases = _cases(df)
    policies = sorted(df["policy"].unique(), key=policy_key)
    step = 0.6 / max(len(policies), 1)
    for j, p in enumerate(policies):
        d = df[df["policy"] == p].set_index(["scenario", "case"]).reindex(cases)
        x = np.arange(len(cases)) + (j - (len(policies) - 1) / 2) * step
        g, lo, hi = _pct(d["gap"]), _pct(d["gap_low"]), _pct(d["gap_high"])
        ax.errorbar(
            x,
            g,
            yerr=np.vstack([g - lo, hi - g]),
            fmt="o",
            color=policy_color(p),
            ms=5,
            capsize=3,
            label=f"{p} ({d['policy_stage'].dropna().iloc[0]})",
        )
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_ylim(-105, 105)
    ax.set_ylabel("success rate difference, JSBSim - point-mass (percentage points)")
    ax.grid(axis="y", color="0.9", lw=0.6)
    _case_axis(ax, cases)
    _legend_right(fig, ax, "policy")
    return fig


def draw_subgoal_reach(df: pd.DataFrame) -> Figure:
    """Paper Figure 15 style: share of trials reaching subgoal 1, 2, ... and the final goal."""
    policies = sorted(df["policy"].unique(), key=policy_key)
    backends = sorted(df["backend"].unique(), key=backend_key)
    scen = df["scenario"].iloc[0]
    fig = new_figure(
        f"Goals reached per case of {scen} (paper Figure 15 style)",
        f"Share of trials whose reached_mask marks each goal reached; whiskers: Wilson 95% CI; "
        f"{_n_text(df['trials'])}.",
    )
    axes = fig.subplots(len(policies), len(backends), sharex=True, sharey=True, squeeze=False)
    labels = sorted(df["goal"].unique(), key=lambda g: (g == "final goal", len(g), g))
    cmap = matplotlib.colormaps["Blues"]
    n_sub = max(len(labels) - 1, 1)
    colors = {g: ("#222222" if g == "final goal" else cmap(0.3 + 0.6 * i / n_sub)) for i, g in enumerate(labels)}
    cases = _cases(df)
    for i, p in enumerate(policies):
        for j, b in enumerate(backends):
            ax = axes[i, j]
            d = df[(df["policy"] == p) & (df["backend"] == b)]
            for ci, (s, c) in enumerate(cases):
                dc = d[d["case"] == c].sort_values("goal_index")
                k = len(dc)
                if not k:
                    continue
                w = 0.8 / k
                x = ci + (np.arange(k) - (k - 1) / 2) * w
                _bars(ax, x, dc, w, [colors[g] for g in dc["goal"]], ecolor="0.4")
            if not len(d):
                ax.text(0.5, 0.5, "no trials", transform=ax.transAxes, ha="center", color="0.5")
            _percent_axis(ax, "trials reaching the goal (%)" if j == 0 else "")
            _case_axis(ax, cases)
            if i < len(policies) - 1:
                ax.set_xlabel("")
            ax.set_title(
                f"{p} ({d['policy_stage'].iloc[0] if len(d) else '-'}) on {backend_label(b)}",
                loc="left",
                color=policy_color(p),
            )
    fig.legend(handles=[Patch(color=colors[g], label=g) for g in labels], loc="outside right upper", title="goal")
    return fig


def draw_subgoal_count(df: pd.DataFrame) -> Figure:
    """Success by number of subgoals (all scenarios pooled) with the paper's lower bounds."""
    policies = sorted(df["policy"].unique(), key=policy_key)
    backends = sorted(df["backend"].unique(), key=backend_key)
    fig = new_figure(
        "Success rate by number of subgoals (all scenarios pooled)",
        f"Subgoals exclude the final goal. Whiskers: Wilson 95% CI; {_n_text(df['trials'])}. "
        "Black marks: the paper's lower "
        "bounds (section 6.2: >=95% with one, >=90% with two, >=75% with three subgoals).",
    )
    axes = fig.subplots(1, len(policies), sharey=True, squeeze=False)[0]
    ns = sorted(df["n_subgoals"].unique())
    width = 0.8 / len(backends)
    for ax, p in zip(axes, policies):
        d = df[df["policy"] == p]
        for j, b in enumerate(backends):
            db = d[d["backend"] == b].set_index("n_subgoals").reindex(ns)
            x = np.arange(len(ns)) + (j - (len(backends) - 1) / 2) * width
            _bars(ax, x, db, width, backend_color(b), backend_label(b))
        bound = d.groupby("n_subgoals")["paper_min_success_rate"].first().reindex(ns)
        ok = bound.notna().to_numpy()
        ax.scatter(
            np.arange(len(ns))[ok],
            _pct(bound[ok]),
            marker="_",
            s=900,
            color="black",
            lw=2,
            label="paper lower bound",
            zorder=5,
        )
        ax.set_xticks(range(len(ns)), [str(n) for n in ns])
        ax.set_xlabel("number of subgoals" if len(axes) <= 3 else "subgoals")  # wide labels overlap in narrow panels
        _percent_axis(ax, "success rate (%)" if ax is axes[0] else "")
        # long labels ("full-s0:curriculum") break after the colon so neighbouring panel titles do not overlap
        title = f"{p} ({d['policy_stage'].iloc[0]})".replace(":", ":\n", 1)
        ax.set_title(title, color=policy_color(p), fontsize=9 if len(axes) > 3 else None)
    _legend_right(fig, axes[0])
    return fig


def draw_curriculum_steps(df: pd.DataFrame) -> Figure:
    """Paper Figure 14 style: success per case after each curriculum step, per backend."""
    policies = sorted(df["policy"].unique(), key=policy_key)
    backends = sorted(df["backend"].unique(), key=backend_key)
    stages = sorted(df["policy_stage"].unique(), key=stage_key)
    cmap = matplotlib.colormaps["viridis"]
    colors = {s: cmap(0.1 + 0.8 * i / max(len(stages) - 1, 1)) for i, s in enumerate(stages)}
    cases = _cases(df)
    fig = new_figure(
        f"Success after each curriculum step on {df['scenario'].iloc[0]} (paper Figure 14 style)",
        f"Whiskers: Wilson 95% CI; {_n_text(df['trials'])}. stage1 corresponds to the paper's "
        "baseline without curriculum (goal-conditioned only).",
    )
    axes = fig.subplots(len(policies), len(backends), sharey=True, squeeze=False)
    for i, p in enumerate(policies):
        for j, b in enumerate(backends):
            ax = axes[i, j]
            d = df[(df["policy"] == p) & (df["backend"] == b)]
            present = [s for s in stages if s in set(d["policy_stage"])]
            w = 0.8 / max(len(present), 1)
            for k, s in enumerate(present):
                ds = d[d["policy_stage"] == s].set_index(["scenario", "case"]).reindex(cases)
                x = np.arange(len(cases)) + (k - (len(present) - 1) / 2) * w
                _bars(ax, x, ds, w, colors[s], s)
            _percent_axis(ax, "success rate (%)" if j == 0 else "")
            _case_axis(ax, cases)
            ax.set_title(f"{p} on {backend_label(b)}", loc="left", color=policy_color(p))
    fig.legend(
        handles=[Patch(color=colors[s], label=s) for s in stages], loc="outside right upper", title="policy_stage"
    )
    return fig


def draw_learning_curve(curve: pd.DataFrame, bounds: pd.DataFrame, run_name: str, source: str = "") -> Figure:
    """Paper Figure 10 style: rolling success, goal fraction and return vs episode."""
    w = int(curve["window_episodes"].iloc[0])
    fig = new_figure(
        f"Learning curve of training run {run_name} (paper Figure 10 style)",
        f"Trailing means over {w} episodes, restarted at each stage; dashed lines: stage "
        f"boundaries (first episode of each stage). Source: {source or run_name}/episodes.csv.",
    )
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    x = curve["episode"]
    # one line per stage: episodes drawn in a stage that end after the next stage began keep their own
    # stage's mean (one line through both stages would zigzag between the two means)
    for k, (_, seg) in enumerate(curve.groupby("stage_index", sort=True)):
        first = k == 0
        ax1.plot(
            seg["episode"],
            _pct(seg["goals_fraction_rolling"]),
            color="#56B4E9",
            lw=1.0,
            ls="--",
            label="goals reached / goals in mission" if first else None,
        )
        ax1.plot(
            seg["episode"],
            _pct(seg["success_rate_rolling"]),
            color="#009E73",
            lw=1.4,
            label="mission success" if first else None,
            zorder=3,
        )
        ax2.plot(seg["episode"], seg["return_rolling"], color="0.2", lw=1.0)
    _percent_axis(ax1, "rolling rate (%)")
    fig.legend(*ax1.get_legend_handles_labels(), loc="outside right center")
    ax2.set_ylabel("rolling extrinsic return per episode")
    ax2.set_xlabel("training episode")
    ax2.grid(axis="y", color="0.9", lw=0.6)
    end = float(x.max()) + 1
    starts = list(bounds["episode"]) + [end]
    span = max(end - float(x.min()), 1.0)
    for k, r in bounds.reset_index(drop=True).iterrows():
        for ax in (ax1, ax2):
            if k > 0:
                ax.axvline(r["episode"], color="0.4", ls="--", lw=0.8)
        mid = (starts[k] + starts[k + 1]) / 2
        narrow = (starts[k + 1] - starts[k]) / span < 0.1
        ax1.text(
            mid,
            104,
            r["stage"],
            ha="center",
            va="bottom" if not narrow else "bottom",
            fontsize=8,
            rotation=90 if narrow else 0,
            color="0.25",
        )
    ax1.set_ylim(0, 118 if (np.diff(starts) / span < 0.1).any() else 109)
    return fig


def _draw_goals(ax3, axt, axs, goals: pd.DataFrame) -> None:
    """Goals of one mission on the 3D, top and side axes, batched into few artists.

    3D: a horizontal ring of the goal radius at the goal altitude (one NaN-separated line
    per goal kind); top view: a shaded circle of the radius; side view: a marker with a
    horizontal bar of +-radius. Subgoals are numbered in order, the final goal is "F".
    """
    a = np.r_[np.linspace(0, 2 * np.pi, 37), np.nan]
    for kind, col, mk in (("subgoal", "0.45", "o"), ("final", "#222222", "s")):
        g = goals[goals["kind"] == kind]
        if g.empty:
            continue
        e, n, h, r = (g[c].to_numpy(dtype=float) for c in ("east_m", "north_m", "altitude_m", "radius_m"))
        e, n, r = e / 1000, n / 1000, r / 1000
        ax3.plot(
            (e[:, None] + r[:, None] * np.sin(a)).ravel(),
            (n[:, None] + r[:, None] * np.cos(a)).ravel(),
            np.repeat(h, len(a)),
            color=col,
            lw=0.8,
        )
        axs.hlines(h, n - r, n + r, color=col, lw=0.8)
        axs.plot(n, h, marker=mk, color=col, ms=4, ls="none")
        tags = ["F"] * len(g) if kind == "final" else [str(int(i) + 1) for i in g["goal_index"]]
        for ee, nn, hh, rr, tag in zip(e, n, h, r, tags):
            axt.add_patch(Circle((ee, nn), rr, fc=col, alpha=0.12, ec=col, lw=0.8))
            axt.text(ee, nn, tag, ha="center", va="center", fontsize=8, weight="bold", color=col)
            axs.annotate(tag, (nn, hh), xytext=(0, 5), textcoords="offset points", ha="center", fontsize=7, color=col)
            ax3.text(ee, nn, hh, tag, fontsize=7, color=col)
    for _, g in goals[goals["kind"] == "start"].iterrows():
        ge, gn, gh = g["east_m"] / 1000, g["north_m"] / 1000, g["altitude_m"]
        axt.plot(ge, gn, marker="^", color="black", ms=7, ls="none")
        axs.plot(gn, gh, marker="^", color="black", ms=7, ls="none")
        ax3.plot([ge], [gn], [gh], marker="^", color="black", ms=6, ls="none")


def trajectory_axes(sub) -> tuple[Any, Any, Any]:
    """The 3D, top-view and side-view axes of one trajectory row, side by side in ``sub``."""
    gs = sub.add_gridspec(1, 3, width_ratios=[1.15, 1, 1], wspace=0.32)  # room for the 3D z label
    return sub.add_subplot(gs[0], projection="3d"), sub.add_subplot(gs[1]), sub.add_subplot(gs[2])


def style_trajectory_axes(ax3, axt, axs) -> None:
    """Labels, titles, grids and aspect of the three views (km horizontally, m vertically)."""
    axt.set_aspect("equal", adjustable="datalim")
    axt.set_xlabel("east (km)")
    axt.set_ylabel("north (km)")
    axt.set_title("top view", fontsize=9)
    axt.grid(color="0.92", lw=0.5)
    axs.set_xlabel("north (km)")
    axs.set_ylabel("altitude (m)")
    axs.set_title("side view", fontsize=9)
    axs.grid(color="0.92", lw=0.5)
    axs.margins(x=0.04, y=0.12)
    ax3.set_xlabel("east (km)", fontsize=8, labelpad=-2)
    ax3.set_ylabel("north (km)", fontsize=8, labelpad=-2)
    ax3.set_zlabel("altitude (m)", fontsize=8, labelpad=4)
    ax3.tick_params(labelsize=7, pad=0)
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    ax3.set_box_aspect((1, 1, 0.45), zoom=0.8)
    ax3.set_title("3D (vertical scale exaggerated)", fontsize=9)


def draw_trajectories(
    points: pd.DataFrame, goals: pd.DataFrame | None, rows: list[dict[str, Any]], scenario: str, case: str
) -> Figure:
    """Paper Figures 11/13 style: 3D, top and side views of chosen trials, backends overlaid.

    ``points``: the plotted (thinned) samples, with ``role``, ``backend`` and trial keys;
    ``goals``: the mission rows of missions.csv (or None); ``rows``: one dict per trial
    drawn (role, policy, policy_stage, seed, trial, outcome per backend).
    """
    fig = new_figure(f"Trajectories of {scenario}, case {case}: the same mission (seed, trial) on each backend")
    subs = fig.subfigures(len(rows), 1, squeeze=False)[:, 0]
    handles: list[Artist] = []
    for sub, row in zip(subs, rows):
        outcome = "; ".join(f"{backend_label(b)}: {o}" for b, o in row["outcomes"].items())
        ref = backend_label(next(iter(row["outcomes"]), ""))
        role = f"Succeeded on {ref}" if row["role"] == "success" else "Failed on a backend"
        sub.suptitle(
            f"{role}: {row['policy']} ({row['policy_stage']}), seed {row['seed']}, trial {row['trial']}. {outcome}",
            fontsize=9,
            color=policy_color(row["policy"]),
        )
        ax3, axt, axs = trajectory_axes(sub)
        sel = points[points["role"] == row["role"]]
        for b, d in sorted(sel.groupby("backend"), key=lambda kv: backend_key(kv[0])):
            c = backend_color(b)
            e, n, h = d["east_m"] / 1000, d["north_m"] / 1000, d["altitude_m"]
            ax3.plot(e, n, h, color=c, lw=1.2)
            axt.plot(e, n, color=c, lw=1.2, label=backend_label(b))
            axs.plot(n, h, color=c, lw=1.2)
            ok = bool(d["success"].iloc[0])
            mk = dict(marker="o" if ok else "X", color=c, ms=6, ls="none", mec="black", mew=0.5)
            axt.plot(e.iloc[-1], n.iloc[-1], **mk)
            axs.plot(n.iloc[-1], h.iloc[-1], **mk)
            ax3.plot([e.iloc[-1]], [n.iloc[-1]], [h.iloc[-1]], **mk)
            if not any(hd.get_label() == backend_label(b) for hd in handles):
                handles.append(Line2D([], [], color=c, lw=1.5, label=backend_label(b)))
        if goals is not None and len(goals):
            _draw_goals(ax3, axt, axs, goals)
        style_trajectory_axes(ax3, axt, axs)
    handles += [
        Line2D([], [], marker="^", color="black", ls="none", label="start"),
        Patch(fc="0.45", alpha=0.3, ec="0.45", label="subgoal and 2 km radius"),
        Patch(fc="#222222", alpha=0.3, ec="#222222", label="final goal and radius"),
        Line2D([], [], marker="o", color="0.5", mec="black", ls="none", label="end: success"),
        Line2D([], [], marker="X", color="0.5", mec="black", ls="none", label="end: failure"),
    ]
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=len(handles),
        fontsize=8,
        title="numbers: subgoal order, F: final goal; a goal is reached within its radius",
        title_fontsize=8,
    )
    return fig


#: Panels per row of the failure-reason page: more side by side squeeze the reason labels into each other.
FAILURE_PANELS_PER_ROW = 3


def draw_failure_reasons(df: pd.DataFrame, all_policies: Sequence[str] = ()) -> Figure:
    """Failed trials by termination reason, one bar per backend, one panel per policy.

    ``all_policies``: every policy evaluated; those absent from ``df`` are named in the
    caption as having no failed trial.
    """
    policies = sorted(df["policy"].unique(), key=policy_key)
    backends = sorted(df["backend"].unique(), key=backend_key)
    clean = sorted(set(all_policies) - set(policies), key=policy_key)
    fig = new_figure(
        "Why trials failed: termination reason of failed trials",
        "Counts of failed trials (final policy_stage, all scenarios); label: count and share of "
        f"all trials of that policy on that backend. '{SUBGOAL_MISSED}': final goal "
        "reached but a subgoal skipped (paper Figure 16)."
        + (f" No failed trial: {', '.join(clean)}." if clean else ""),
    )
    ncols = min(len(policies), FAILURE_PANELS_PER_ROW)
    nrows = -(-len(policies) // ncols)
    grid = fig.subplots(nrows, ncols, squeeze=False)
    axes = list(grid.ravel())
    for ax in axes[len(policies) :]:
        ax.set_visible(False)
    h = 0.8 / len(backends)
    for ax, p in zip(axes, policies):
        d = df[df["policy"] == p]
        reasons = sorted(d["reason"].unique())
        for j, b in enumerate(backends):
            db = d[d["backend"] == b].set_index("reason").reindex(reasons)
            y = np.arange(len(reasons)) + (j - (len(backends) - 1) / 2) * h
            cnt = db["count"].fillna(0).to_numpy()
            ax.barh(y, cnt, h, color=backend_color(b), label=backend_label(b))
            for yy, cc, fr in zip(y, cnt, db["fraction"]):
                if cc > 0:
                    ax.text(cc, yy, f" {int(cc)} ({100 * fr:.0f}%)", va="center", fontsize=7)
        ax.set_yticks(range(len(reasons)), [textwrap.fill(r, 18) for r in reasons])
        ax.invert_yaxis()
        ax.set_xlabel("failed trials (count)")
        ax.set_xlim(0, max(float(d["count"].max()) * 1.35, 1))
        ax.xaxis.get_major_locator().set_params(integer=True)
        ax.set_title(f"{p} ({d['policy_stage'].iloc[0]})", color=policy_color(p), loc="left", fontsize=9)
        ax.grid(axis="x", color="0.9", lw=0.6)
    _legend_right(fig, axes[0], "backend")
    return fig
