"""How steeply a policy climbs on the missions it flies: the peak |flight-path angle| per trial.

Reads ``uav-harness evaluate`` folders written *with* trajectories (``trials.parquet`` +
``trajectories.parquet``) and prints one row per policy: trials, successes, quantiles of the peak
|flight-path angle| over each successful trial, and the share of successful trials whose peak
exceeds each ``--above`` angle; stalled trials (``diverged``) get their own count and median peak.
Used by the ``climbs`` row of ``commands.sh`` to choose and check the training ceiling of
``curriculum/full_margin_fpa.toml`` (45 deg); pandas and numpy only (no simulation code).

    python reports/full-curriculum/climbs.py EVAL_DIR [EVAL_DIR ...] [--above 40 45 50] [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

KEYS = ["scenario", "case", "trial"]


def climb_row(eval_dir: Path, above_deg: list[float]) -> dict:
    """The row above for one evaluation folder (one policy)."""
    trials = pd.read_parquet(eval_dir / "trials.parquet")
    traj = pd.read_parquet(eval_dir / "trajectories.parquet")
    peak = traj.groupby(KEYS).flight_path_rad.agg(lambda x: float(np.degrees(np.abs(x).max()))).rename("peak_deg")
    t = trials.merge(peak.reset_index(), on=KEYS, how="left")
    ok = t[t.success].peak_deg.to_numpy()
    stalled = t[t.termination_reason == "diverged"].peak_deg.to_numpy()
    row: dict = {"policy": str(trials.policy.iloc[0]), "trials": len(t), "successes": len(ok)}
    for q in (50, 90, 99):
        row[f"success_peak_p{q}_deg"] = round(float(np.percentile(ok, q)), 1) if len(ok) else np.nan
    row["success_peak_max_deg"] = round(float(ok.max()), 1) if len(ok) else np.nan
    for a in above_deg:
        row[f"success_above_{a:g}_deg_pct"] = round(100.0 * float((ok > a).mean()), 1) if len(ok) else np.nan
    row["stalls"] = len(stalled)
    row["stall_peak_median_deg"] = round(float(np.median(stalled)), 1) if len(stalled) else np.nan
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("eval_dirs", nargs="+", type=Path)
    p.add_argument("--above", nargs="+", type=float, default=[40.0, 45.0, 50.0], help="angles in deg")
    p.add_argument("--csv", type=Path, help="also write the table here")
    a = p.parse_args(argv)
    missing = [str(d) for d in a.eval_dirs if not (d / "trajectories.parquet").is_file()]
    if missing:
        print(f"climbs.py: no trajectories.parquet in {missing}; evaluate without --no-trajectories", file=sys.stderr)
        return 2
    df = pd.DataFrame([climb_row(d, a.above) for d in a.eval_dirs])
    print(df.to_string(index=False))
    if a.csv:
        df.to_csv(a.csv, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
