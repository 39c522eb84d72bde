"""The robustness page: success vs wind speed and vs turbulence level, from tables only.

:func:`robustness_table` turns the trials tables of a robustness sweep (``uav-harness
robustness``, :mod:`harness.robustness`) into one tidy table, one row per sweep point,
backend and policy::

    sweep, wind_mps, wind_from_deg, turbulence, backend, policy, trials, successes,
    success_rate, ci_low, ci_high

(``sweep`` is ``wind``: turbulence ``none``, wind speed varied; or ``turbulence``: wind fixed,
level varied; Wilson 95 % intervals). :func:`draw_robustness` draws the page from exactly
that table; nothing here imports simulation code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from harness.reporting.figures import _percent_axis, backend_color, backend_label, new_figure
from harness.stats import wilson_interval

#: Turbulence levels on the page's x axis, in order.
LEVELS: tuple[str, ...] = ("none", "light", "moderate", "severe")
COLUMNS: tuple[str, ...] = (
    "sweep",
    "wind_mps",
    "wind_from_deg",
    "turbulence",
    "backend",
    "policy",
    "trials",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
)
_MARKERS = ("o", "s", "^", "D", "v", "P")
_STYLES = ("-", "--", ":", "-.")


def robustness_table(trials: pd.DataFrame, sweeps: Mapping[str, Sequence[tuple[float, str]]]) -> pd.DataFrame:
    """Success per sweep point, backend and policy from concatenated trials tables.

    ``sweeps`` maps ``wind`` / ``turbulence`` to the (wind_mps, turbulence) points of that
    sweep; a point in both sweeps (e.g. 10 m/s, none) is reported in both.
    """
    rows = []
    for sweep, points in sweeps.items():
        for wind, level in points:
            sel = trials[(trials["wind_mps"] == wind) & (trials["turbulence"] == level)]
            for (backend, policy), g in sel.groupby(["backend", "policy"], sort=True):
                n, k = len(g), int(g["success"].sum())
                lo, hi = wilson_interval(k, n)
                rows.append(
                    {
                        "sweep": sweep,
                        "wind_mps": float(wind),
                        "wind_from_deg": float(g["wind_from_deg"].iloc[0]),
                        "turbulence": level,
                        "backend": backend,
                        "policy": policy,
                        "trials": n,
                        "successes": k,
                        "success_rate": k / n,
                        "ci_low": float(lo),
                        "ci_high": float(hi),
                    }
                )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _series(df: pd.DataFrame) -> list[tuple[str, str]]:
    order = {"pointmass": 0, "jsbsim": 1}
    return sorted(set(zip(df["backend"], df["policy"])), key=lambda bp: (order.get(bp[0], 9), bp[1]))


def draw_robustness(df: pd.DataFrame, subtitle: str | None = None) -> Figure:
    """Two panels: success vs wind speed (no turbulence) and vs turbulence level (fixed wind)."""
    fig = new_figure("Robustness: success vs wind and turbulence", subtitle)
    axw, axt = fig.subplots(1, 2, sharey=True)
    series = _series(df)
    policies = sorted({p for _, p in series})
    offsets = np.linspace(-0.12, 0.12, max(len(series), 1)) if len(series) > 1 else np.zeros(1)
    for j, (backend, policy) in enumerate(series):
        color = backend_color(backend)
        k = policies.index(policy)
        style = dict(
            color=color,
            marker=_MARKERS[k % len(_MARKERS)],
            ls=_STYLES[k % len(_STYLES)],
            lw=1.2,
            ms=5,
            capsize=2.5,
            elinewidth=0.8,
        )
        w = df[(df["sweep"] == "wind") & (df["backend"] == backend) & (df["policy"] == policy)].sort_values("wind_mps")
        if len(w):
            r = 100 * w["success_rate"].to_numpy()
            err = np.vstack([r - 100 * w["ci_low"].to_numpy(), 100 * w["ci_high"].to_numpy() - r])
            axw.errorbar(w["wind_mps"].to_numpy() + 0.4 * offsets[j] / 0.12 * (len(series) > 1), r, yerr=err, **style)
        t = df[(df["sweep"] == "turbulence") & (df["backend"] == backend) & (df["policy"] == policy)].copy()
        if len(t):
            t["x"] = t["turbulence"].map({lv: i for i, lv in enumerate(LEVELS)})
            t = t.sort_values("x")
            r = 100 * t["success_rate"].to_numpy()
            err = np.vstack([r - 100 * t["ci_low"].to_numpy(), 100 * t["ci_high"].to_numpy() - r])
            axt.errorbar(t["x"].to_numpy() + offsets[j], r, yerr=err, **style)
    wind_pts = sorted(df.loc[df["sweep"] == "wind", "wind_mps"].unique())
    axw.set_xticks(wind_pts if wind_pts else [0])
    axw.set_xlabel("steady wind speed (m/s), no turbulence")
    _percent_axis(axw)
    axw.set_title("success vs wind speed")
    tw = df.loc[df["sweep"] == "turbulence", "wind_mps"].unique()
    axt.set_xticks(range(len(LEVELS)), LEVELS)
    axt.set_xlim(-0.5, len(LEVELS) - 0.5)
    axt.set_xlabel("MIL-F-8785C Dryden turbulence level" + (f", wind {tw[0]:g} m/s" if len(tw) == 1 else ""))
    _percent_axis(axt)
    axt.set_title("success vs turbulence")
    handles = [
        Line2D([], [], color=backend_color(b), lw=3, label=backend_label(b))
        for b in sorted({b for b, _ in series}, key=lambda b: {"pointmass": 0, "jsbsim": 1}.get(b, 9))
    ]
    handles += [
        Line2D([], [], color="0.3", marker=_MARKERS[i % len(_MARKERS)], ls=_STYLES[i % len(_STYLES)], label=p)
        for i, p in enumerate(policies)
    ]
    n = df.groupby("backend")["trials"].agg(["min", "max"])
    ntext = "; ".join(
        f"{backend_label(b)}: {int(r['min'])}"
        + (f"-{int(r['max'])}" if r["max"] != r["min"] else "")
        + " trials per point"
        for b, r in n.iterrows()
    )
    fig.legend(handles=handles, loc="outside right upper", title="backend / policy")
    axw.text(0.0, -0.16, ntext + " (Wilson 95 % intervals)", transform=axw.transAxes, fontsize=7, color="0.3")
    return fig


def write_robustness_page(
    table: pd.DataFrame, out: str | Path, subtitle: str | None = None, dpi: int = 150
) -> list[Path]:
    """Draw the page into ``out/robustness.png`` and ``.pdf``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig = draw_robustness(table, subtitle)
    paths = [out / "robustness.png", out / "robustness.pdf"]
    fig.savefig(paths[0], dpi=dpi)
    fig.savefig(paths[1])
    return paths


def robustness_markdown(table: pd.DataFrame) -> str:
    """The table as Markdown: success (%) per sweep point (rows) and backend/policy (columns)."""
    if table.empty:
        return "(no trials)\n"
    t = table.copy()
    t["point"] = np.where(
        t["sweep"] == "wind",
        t["wind_mps"].map(lambda w: f"wind {w:g} m/s"),
        t["turbulence"] + t["wind_mps"].map(lambda w: f" (wind {w:g} m/s)"),
    )
    t["cell"] = [
        f"{100 * r:.0f} [{100 * lo:.0f}, {100 * hi:.0f}] (n={n})"
        for r, lo, hi, n in zip(t["success_rate"], t["ci_low"], t["ci_high"], t["trials"])
    ]
    t["series"] = t["backend"] + " / " + t["policy"]
    out = []
    for sweep in ("wind", "turbulence"):
        s = t[t["sweep"] == sweep]
        if s.empty:
            continue
        key = s["wind_mps"] if sweep == "wind" else s["turbulence"].map({lv: i for i, lv in enumerate(LEVELS)})
        s = s.assign(_k=key.to_numpy())
        piv = s.pivot_table(index=["_k", "point"], columns="series", values="cell", aggfunc="first").sort_index()
        cols = list(piv.columns)
        out.append(f"### success vs {sweep} (%, Wilson 95 % interval)\n")
        out.append("| point | " + " | ".join(cols) + " |")
        out.append("|---|" + "---|" * len(cols))
        for (_, point), row in piv.iterrows():
            out.append(
                f"| {point} | " + " | ".join(str(row[c]) if isinstance(row[c], str) else "-" for c in cols) + " |"
            )
        out.append("")
    return "\n".join(out) + "\n"
