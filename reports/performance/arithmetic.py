"""The trainer's speed against plain PPO beside its arithmetic ceiling, per ``bench train --components`` run.

For each ``bench train --components --json`` file it counts the linear layers' multiply-accumulates
per env step of the file's config (:func:`harness.algos.cost.step_arithmetic`: plain PPO's work and
what RND and SIL add; the files written before that count was in the JSON get it the same way) and
sets them beside the measured times:

- ``ratio``: the trainer's steps/s over the best plain PPO's (``harness_vs_best_plain_ppo``);
- ``ceiling``: plain PPO's MACs over the trainer's, the ratio if every MAC cost the same and nothing
  else took time;
- ``off_vs_plain``: the trainer with RND and SIL off over plain PPO at the same threads (this
  implementation's gain or loss against SB3's on PPO's own work);
- ``at_ppo_cost``: ``ceiling * off_vs_plain``, the ratio if the method's MACs cost what PPO's do;
- ``ppo_ns_per_kmac`` / ``method_ns_per_kmac``: measured nanoseconds per 1,000 MACs of PPO's work
  (``harness_off``) and of the method's (``component_us_per_step["rnd_and_sil"]``), and their quotient
  ``method_cost_per_mac``; ``rnd_cost_per_mac`` and ``sil_cost_per_mac`` the same for RND alone and
  SIL alone (``component_us_per_step["rnd"]`` over the intrinsic head's, bonus's and predictor's MACs;
  ``["sil"]`` over SIL's), where the measurements of one arm less another are noisier;
- ``cost_per_mac_for_target``: the method's cost per MAC, relative to PPO's, at which the trainer would
  run at ``--target`` (default 0.9) of plain PPO, ``off_vs_plain`` as measured:
  ``(off_vs_plain / target - 1) * plain_ppo / method``.

One summary line per folder (or per config, for files named one by one) gives the medians.
No simulation and no timing of its own: everything comes from the JSON files and the configs.

    python reports/performance/arithmetic.py FILE_OR_DIR [...] [--csv OUT.csv]

A folder stands for the ``*_run*.json`` files directly in it; files named ``*_contended.json`` are
listed and left out of the medians, as ``commands.sh components-*-summary`` does.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import statistics
import sys
from pathlib import Path

from harness.config import REPO_ROOT


@functools.lru_cache(maxsize=None)
def _arithmetic(config_name: str) -> dict[str, float]:
    """``step_arithmetic`` of ``curriculum/CONFIG_NAME`` with the spaces of its env (one env is built to read them)."""
    from harness.algos.cost import step_arithmetic_of_env
    from harness.envs import UAVGoalEnv
    from harness.train import load_train_config

    path = REPO_ROOT / "curriculum" / config_name
    if not path.is_file():
        raise SystemExit(f"arithmetic.py: error: the config {config_name!r} of a JSON file is not in curriculum/")
    cfg = load_train_config(path)
    env = UAVGoalEnv(config=cfg.env)  # the observation and action spaces come from the env config alone
    try:
        return step_arithmetic_of_env(cfg.algo, env, cfg.n_envs).as_dict()
    finally:
        env.close()


def run_files(paths: list[Path]) -> list[tuple[str, Path]]:
    """(group, file) pairs: a folder's ``*_run*.json`` files under the folder's name, a lone file under its config."""
    out: list[tuple[str, Path]] = []
    for p in paths:
        if p.is_dir():
            out += [(p.name, f) for f in sorted(p.glob("*_run*.json")) if f.stat().st_size]
        elif p.is_file():
            out.append(("", p))
        else:
            raise SystemExit(f"arithmetic.py: error: {p} is neither a file nor a folder; pass bench train JSON files")
    return out


def run_row(group: str, path: Path, target: float = 0.9) -> dict:
    """The figures of the module docstring for one ``bench train --components --json`` file."""
    try:
        d = json.loads(path.read_text())
        top = d["component_threads"]
        off, plain = d[f"harness_off_t{top}"]["steps_per_s"], d[f"plain_ppo_t{top}"]["steps_per_s"]
        us = d["component_us_per_step"]
        ratio, config = d["harness_vs_best_plain_ppo"], d["config"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SystemExit(
            f"arithmetic.py: error: {path} is not a `bench train --components --json` output ({exc!r}); "
            "pass the files that command wrote"
        ) from None
    macs = d.get("linear_macs_per_step") or _arithmetic(config)
    ppo_ns = 1e6 * (1e6 / off) / macs["plain_ppo"]
    method_ns = 1e6 * us["rnd_and_sil"] / macs["method"] if macs["method"] else float("nan")
    rnd_macs = macs["intrinsic_value_head"] + macs["rnd_bonus"] + macs["rnd_predictor"]
    return {
        "group": group or config,
        "file": path.name,
        "contended": path.stem.endswith("_contended"),
        "ratio": ratio,
        "ceiling": macs["ceiling_vs_plain_ppo"],
        "off_vs_plain": off / plain,
        "at_ppo_cost": macs["ceiling_vs_plain_ppo"] * off / plain,
        "ppo_ns_per_kmac": ppo_ns,
        "method_ns_per_kmac": method_ns,
        "method_cost_per_mac": method_ns / ppo_ns,
        "rnd_cost_per_mac": 1e6 * us["rnd"] / rnd_macs / ppo_ns if rnd_macs else float("nan"),
        "sil_cost_per_mac": 1e6 * us["sil"] / macs["sil"] / ppo_ns if macs["sil"] else float("nan"),
        "cost_per_mac_for_target": (off / plain / target - 1) * macs["plain_ppo"] / macs["method"]
        if macs["method"]
        else float("nan"),
    }


FIGURES = (
    "ratio",
    "ceiling",
    "off_vs_plain",
    "at_ppo_cost",
    "ppo_ns_per_kmac",
    "method_ns_per_kmac",
    "method_cost_per_mac",
    "rnd_cost_per_mac",
    "sil_cost_per_mac",
    "cost_per_mac_for_target",
)


def markdown(rows: list[dict]) -> str:
    """Per-run rows, then one median row per group (contended runs left out of the medians)."""
    cols = ["group", "file", *FIGURES]
    fmt = {"ppo_ns_per_kmac": "{:.0f}", "method_ns_per_kmac": "{:.0f}"}
    fmt.update({c: "{:.2f}" for c in FIGURES if "cost_per_mac" in c})

    def cell(row: dict, col: str) -> str:
        v = row[col]
        return fmt.get(col, "{:.3f}").format(v) if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r, c) for c in cols) + " |" for r in rows]
    lines += ["", "| group | runs | " + " | ".join(f"median {c}" for c in FIGURES) + " |"]
    lines.append("|" + "---|" * (2 + len(FIGURES)))
    for group in dict.fromkeys(r["group"] for r in rows):
        kept = [r for r in rows if r["group"] == group and not r["contended"]]
        if not kept:
            continue
        med = {c: statistics.median(r[c] for r in kept) for c in FIGURES}
        lines.append(f"| {group} | {len(kept)} | " + " | ".join(cell(med, c) for c in med) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("paths", nargs="+", type=Path, help="bench train --components JSON files or folders of them")
    p.add_argument("--csv", type=Path, help="also write the per-run rows here")
    p.add_argument("--target", type=float, default=0.9, help="the ratio to plain PPO aimed at (default 0.9)")
    args = p.parse_args(argv)
    if not 0 < args.target <= 2:
        raise SystemExit(f"arithmetic.py: error: --target {args.target} is not allowed: give a ratio in (0, 2]")
    rows = [run_row(group, f, args.target) for group, f in run_files(args.paths)]
    if not rows:
        raise SystemExit("arithmetic.py: error: no *_run*.json files found; pass bench train --components outputs")
    print(markdown(rows))
    if args.csv:
        with args.csv.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
