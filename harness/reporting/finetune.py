"""The fine-tuning figure: how the point-mass -> JSBSim gap closes per JSBSim training step.

Drawn from ``gap.csv`` of ``uav-harness finetune-gap`` (columns in
:data:`harness.finetune.GAP_COLUMNS`) and nothing else: no simulation is imported here.
Top: success on each backend (percent, Wilson 95 % band) against the JSBSim steps of
fine-tuning; bottom: the gap, point mass minus JSBSim, in points.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import pandas as pd
from matplotlib.figure import Figure

from harness.reporting.figures import BACKEND_COLORS, BACKEND_LABELS, FONT

REQUIRED = (
    "jsbsim_steps",
    "pointmass_success",
    "pointmass_ci_low",
    "pointmass_ci_high",
    "jsbsim_success",
    "jsbsim_ci_low",
    "jsbsim_ci_high",
    "gap_points",
    "trials",
)


def draw_gap(table: pd.DataFrame) -> Figure:
    """Success per backend and the gap against fine-tuning steps on JSBSim (``gap.csv`` rows)."""
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise ValueError(f"fine-tuning table lacks columns {missing}; give the gap.csv of `uav-harness finetune-gap`")
    t = table.sort_values("jsbsim_steps")
    x = t["jsbsim_steps"] / 1e5
    with matplotlib.rc_context(FONT):
        fig = Figure(figsize=(7.5, 6.0), layout="constrained")
        top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
        for backend in ("pointmass", "jsbsim"):
            c = BACKEND_COLORS[backend]
            top.plot(x, 100 * t[f"{backend}_success"], "o-", color=c, label=BACKEND_LABELS[backend])
            top.fill_between(
                x, 100 * t[f"{backend}_ci_low"], 100 * t[f"{backend}_ci_high"], color=c, alpha=0.15, linewidth=0
            )
        top.set_ylabel("success (%)")
        top.set_ylim(0, 102)
        top.legend(loc="lower right")
        trials = sorted(set(int(n) for n in t["trials"]))
        top.set_title(
            f"Fine-tuning on JSBSim: success of the current policy ({'/'.join(map(str, trials))} trials "
            f"per backend, Wilson 95 % bands)"
        )
        bottom.axhline(0.0, color="0.6", linewidth=0.8)
        bottom.plot(x, t["gap_points"], "s-", color="0.2")
        bottom.set_ylabel("gap (points)\npoint mass - JSBSim")
        bottom.set_xlabel("JSBSim fine-tuning steps (x 1e5)")
    return fig


def plot_gap(table_csv: str | Path, out_png: str | Path) -> Path:
    """Read ``gap.csv`` and write the figure to ``out_png``."""
    fig = draw_gap(pd.read_csv(table_csv))
    out = Path(out_png)
    fig.savefig(out, dpi=130)
    return out
