"""Success per random-mission preset and subgoal count of every evaluation folder, with failure reasons.

Reads ``trials.parquet`` of each folder under a results folder (the ``evaluate --out`` folders that
``commands.sh`` writes), and gives one row per (folder, preset, subgoal count): missions,
successes, success rate with its Wilson 95 % interval (``harness.results.random_by_subgoals``), the
median ground speed (path length over flight time; calm air, so about the airspeed) and the median
fuel per 100 km flown, and the failed missions by reason (``harness.reasons.failure_reasons_of``: a
mission whose final goal was reached after a skipped subgoal reads ``subgoal_missed``). Tables only:
pandas and the results and reasons helpers; no simulation code.

    python reports/beyond-training/table.py RESULTS_DIR [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from harness.reasons import failure_reasons_of
from harness.results import random_by_subgoals, random_trials


def success_table(results: Path) -> pd.DataFrame:
    """The rows of the module docstring for every evaluation folder under ``results``, sorted by folder."""
    frames = []
    for folder in sorted(p for p in results.iterdir() if (p / "trials.parquet").is_file()):
        rnd = random_trials(pd.read_parquet(folder / "trials.parquet"))
        if rnd.empty:
            continue
        rates = random_by_subgoals(rnd, by=())
        economy = (
            rnd.assign(
                ground_speed_mps=rnd["path_length_m"] / rnd["time_s"],
                fuel_kg_per_100km=1e5 * rnd["fuel_used_kg"] / rnd["path_length_m"],
            )
            .groupby(["preset", "n_subgoals"])[["ground_speed_mps", "fuel_kg_per_100km"]]
            .median()
            .add_suffix("_median")
            .reset_index()
        )
        rates = rates.merge(economy, on=["preset", "n_subgoals"], how="left")
        failed = rnd[~rnd["success"]]
        reasons = (
            failed.assign(reason=failure_reasons_of(failed["termination_reason"]))
            .groupby(["preset", "n_subgoals", "reason"])
            .size()
            .unstack("reason", fill_value=0)
            .add_prefix("failed_")
            .reset_index()
        )
        rates = rates.merge(reasons, on=["preset", "n_subgoals"], how="left")
        rates.insert(0, "backend", str(rnd["backend"].iloc[0]))
        rates.insert(0, "results", folder.name)
        frames.append(rates)
    if not frames:
        raise SystemExit(f"no evaluation folder with trials.parquet under {results}")
    out = pd.concat(frames, ignore_index=True)
    failed_cols = [c for c in out.columns if c.startswith("failed_")]
    out[failed_cols] = out[failed_cols].fillna(0).astype(int)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="folder holding evaluate --out folders")
    ap.add_argument("--csv", type=Path, help="also write the table here")
    a = ap.parse_args(argv)
    tab = success_table(a.results)
    show = tab.assign(
        success=(100 * tab.success_rate).round(1).astype(str)
        + " ["
        + (100 * tab.ci_low).round(0).astype(int).astype(str)
        + "-"
        + (100 * tab.ci_high).round(0).astype(int).astype(str)
        + "]"
    )
    wide = show.pivot_table(index=["preset", "n_subgoals"], columns="results", values="success", aggfunc="first")
    with pd.option_context("display.width", 400, "display.max_columns", None):
        print(wide)
    if a.csv:
        tab.to_csv(a.csv, index=False)
        print(f"wrote {a.csv}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
