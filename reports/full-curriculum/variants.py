"""One line per trained seed of a full-curriculum variant: the figures issue 9 judges it by.

Reads the evaluation folders that ``commands.sh`` writes for seeds ``NAME-sN`` (``full-sN``,
``margin-sN``) under one results folder (the top level or a ``variants/COMMIT-NAME/`` folder):
``NAME-sN`` (Table 1 missions x 100 trials), ``NAME-sN-hard`` (the ``hard`` preset, 300 missions
per subgoal count) and ``validation/NAME-sN`` (100 other ``hard`` missions per count, seed 5000). Prints per seed the
three Table 1 columns (``harness.reporting.tables.table1``, the report's own grouping), ``hard``
success per subgoal count, the validation successes, stalls (``diverged``), ground impacts, skipped
subgoals and box exits over all the seed's failed missions, and how many of its ``hard`` failures
are on missions with a turn above 150 deg. Tables only: pandas, the reporting package and the
failure labels of ``harness.reasons``; no simulation code.

    python reports/full-curriculum/variants.py RESULTS_DIR [RESULTS_DIR ...] [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import pandas as pd

from harness.reasons import SUBGOAL_MISSED, failure_reasons_of
from harness.reporting.tables import load_paper_results, table1

SHARP_TURN_DEG = 150.0  #: the turn above which issue 9's failures gather


def _trials(folder: Path) -> pd.DataFrame | None:
    f = folder / "trials.parquet"
    return pd.read_parquet(f) if f.is_file() else None


def seed_rows(results: Path) -> list[dict]:
    """The figures above for every ``NAME-sN`` folder under ``results``."""
    paper = load_paper_results()
    rows = []
    found = (re.fullmatch(r"([a-z][a-z0-9_]*)-s(\d+)", p.name) for p in results.iterdir())
    for name, s in sorted((m.group(1), int(m.group(2))) for m in found if m):
        row: dict = {"results": str(results), "policy": name, "seed": s}
        t1 = _trials(results / f"{name}-s{s}")
        hard = _trials(results / f"{name}-s{s}-hard")
        val = _trials(results / "validation" / f"{name}-s{s}")
        frames = [t for t in (t1, hard) if t is not None]
        if t1 is not None:
            tab = table1(t1, paper)
            for _, r in tab[tab.source == "project"].iterrows():
                row[str(r.column).split(" (")[0].lower().replace(" ", "_") + "_pct"] = round(100 * r.success_rate, 1)
            sc2 = t1[t1.scenario == "scenario2"]
            row["scenario2_median_path_efficiency"] = round(float(sc2.path_efficiency.median()), 3)
        if hard is not None:
            for n, g in hard.groupby("n_subgoals"):
                row[f"hard_{n}_pct"] = round(100 * g.success.mean(), 1)
            fail = hard[~hard.success]
            row["hard_failures"] = len(fail)
            row["hard_failures_turn_above_150"] = int((fail.max_turn_deg > SHARP_TURN_DEG).sum())
            row["hard_missions_turn_above_150_pct"] = round(100 * (hard.max_turn_deg > SHARP_TURN_DEG).mean(), 1)
        if val is not None:
            row["validation"] = f"{int(val.success.sum())}/{len(val)}"
        if frames:
            every = pd.concat(frames)
            why = failure_reasons_of(every.termination_reason[~every.success])
            row["missions"] = len(every)
            row["stalls"] = int((why == "diverged").sum())
            row["ground"] = int((why == "ground").sum())
            row["skipped_subgoals"] = int((why == SUBGOAL_MISSED).sum())
            row["out_of_bounds"] = int((why == "out_of_bounds").sum())
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="+", type=Path, help="results folders holding NAME-sN evaluations")
    ap.add_argument("--csv", type=Path, help="also write the table here")
    a = ap.parse_args(argv)
    rows = [r for d in a.results for r in seed_rows(d)]
    if not rows:
        print(f"no NAME-sN evaluation folders under {', '.join(map(str, a.results))}", file=sys.stderr)
        return 2
    df = pd.DataFrame(rows)
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(df.to_string(index=False))
    if a.csv:
        a.csv.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(a.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
