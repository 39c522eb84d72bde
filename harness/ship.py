"""Ship a trained policy inside the package, with a card of its config, provenance and measured results.

``python -m harness.commands.ship POLICY.zip RESULTS_DIR [RESULTS_DIR ...]`` (:func:`ship`) copies the policy to
``harness/data/policies/curriculum.zip`` and writes ``curriculum.card.json`` beside it: the
training card written by the trainer (config, seed, budget, commit, training wall-clock)
plus the success rates measured in the given evaluation folders (per case with Wilson 95%
intervals, and per Table-1 column), and the commands that produced them. Nothing in the
card is typed by hand.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd

from harness.policies import card_path, shipped_policy_path


def measured_results(folders: list[Path]) -> dict:
    """Per-case and Table-1 success rates from evaluation folders (``summary.csv`` + ``trials``)."""
    from harness.reporting import load_results
    from harness.reporting import tables as T

    trials = pd.concat([load_results(f).trials for f in folders], ignore_index=True)
    per_case = T.rate_table(trials, ["backend", "scenario", "case"])
    t1 = T.table1(trials[trials["scenario"].isin(["scenario1", "scenario2"])], T.load_paper_results())
    t1 = t1[t1["source"] == "project"]
    commands = []
    for f in folders:
        meta = json.loads((Path(f) / "meta.json").read_text())
        commands.append(
            {
                "folder": str(f),
                "command": meta.get("command"),
                "commit": meta.get("commit"),
                "created_utc": meta.get("created_utc"),
            }
        )
    return {
        "per_case": [
            {k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}
            for r in per_case[
                ["backend", "scenario", "case", "successes", "trials", "success_rate", "ci_low", "ci_high"]
            ].to_dict("records")
        ],
        "table1": [
            {
                "backend": r.backend,
                "column": r.column,
                "successes": int(r.successes),
                "trials": int(r.trials),
                "success_rate": round(float(r.success_rate), 4),
                "ci_low": round(float(r.ci_low), 4),
                "ci_high": round(float(r.ci_high), 4),
                "paper": r.paper_success_rate,
            }
            for r in t1.itertuples()
        ],
        "evaluations": commands,
    }


def ship(policy: Path, results: list[Path], dest: Path | None = None) -> Path:
    """Copy ``policy`` to ``dest`` (default: the shipped policy path) with its card and :func:`measured_results`."""
    dest = dest or shipped_policy_path()
    dest.parent.mkdir(parents=True, exist_ok=True)
    train_card = card_path(policy)
    card = json.loads(train_card.read_text()) if train_card.is_file() else {}
    card["source_policy"] = str(policy)
    card["measured"] = measured_results(results)
    shutil.copyfile(policy, dest)
    card_path(dest).write_text(json.dumps(card, indent=2, sort_keys=True) + "\n")
    return dest
