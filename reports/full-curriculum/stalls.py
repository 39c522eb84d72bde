"""How the stalls (``diverged``) of an evaluation happen: one row per stalled trial.

Reads an ``uav-harness evaluate`` folder written *with* trajectories (``trials.parquet`` +
``trajectories.parquet``) and prints, per trial that ended ``diverged``: the time and airspeed at
the end, the goal it was flying to, the peak flight-path angle and the bank there, and the mean
absolute bank over the 20 s before that peak (a wings-level pull-up reads near 0). Used by the
``stalls`` row of ``commands.sh``; pandas and numpy only (no simulation code).

    python reports/full-curriculum/stalls.py EVAL_DIR [EVAL_DIR ...] [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def stall_rows(eval_dir: Path) -> pd.DataFrame:
    """The table above for one evaluation folder (empty when no trial stalled)."""
    trials = pd.read_parquet(eval_dir / "trials.parquet")
    traj = pd.read_parquet(eval_dir / "trajectories.parquet")
    rows = []
    for _, f in trials[trials.termination_reason == "diverged"].iterrows():
        x = traj[(traj.scenario == f.scenario) & (traj.case == f.case) & (traj.trial == f.trial)]
        peak = int(x.flight_path_rad.to_numpy().argmax())
        bank = np.abs(x.bank_rad.to_numpy()[max(0, peak - 20) : peak + 1])
        rows.append(
            {
                "policy": f.policy,
                "scenario": f.scenario,
                "case": f.case,
                "trial": int(f.trial),
                "goal_index": int(x.active_goal.iloc[-1]),
                "t_end_s": float(x.t_s.iloc[-1]),
                "airspeed_end_mps": round(float(x.airspeed_mps.iloc[-1]), 1),
                "flight_path_peak_deg": round(float(np.degrees(x.flight_path_rad.iloc[peak])), 1),
                "bank_at_peak_deg": round(float(np.degrees(x.bank_rad.iloc[peak])), 1),
                "mean_abs_bank_20s_before_peak_deg": round(float(np.degrees(bank.mean())), 1),
            }
        )
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("eval_dirs", nargs="+", type=Path)
    ap.add_argument("--csv", type=Path, help="also write the table here")
    a = ap.parse_args(argv)
    for d in a.eval_dirs:
        if not (d / "trajectories.parquet").exists():
            print(f"error: {d} has no trajectories.parquet; evaluate without --no-trajectories", file=sys.stderr)
            return 2
    table = pd.concat([stall_rows(d) for d in a.eval_dirs], ignore_index=True)
    print(table.to_string(index=False) if len(table) else "no trial ended diverged")
    if a.csv:
        table.to_csv(a.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
