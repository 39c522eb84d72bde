"""One line per ``bench learn --json`` file: the wall-clock to a curriculum's end, and whether its gate was met.

The figures the README's wall-clock rows quote, read from the JSON files the runs wrote (no
simulation, no timing of its own). Per file: config, seed, ``reached`` (every stage's success
gate met, the last one included), wall-clock and steps to the end (the last gate, or the last
stage's episode cap where it was not met), the last stage's success over its rolling window at the
end, the wall-clock of each promotion and the whole run's steps/s. Then one summary line per
config: runs, distinct seeds (a seed run twice is the same training on the 3-DoF backend, so its
steps repeat), how many runs met the last gate with the Wilson 95 % interval of that share
(``harness.stats``), the wall-clock to the end as min / median / max over all runs, over those that
met the gate and over those that did not, and the median steps/s.

    python reports/full-curriculum/learn_table.py FILE_OR_DIR [...] [--csv OUT.csv]

A folder stands for the ``bench_learn_*.json`` files directly in it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from harness.stats import wilson_interval


def learn_files(paths: list[Path]) -> list[Path]:
    """The JSON files named, folders expanded to their ``bench_learn_*.json``; a missing path is an error."""
    files: list[Path] = []
    for p in paths:
        if p.is_dir():
            files += sorted(p.glob("bench_learn_*.json"))
        elif p.is_file():
            files.append(p)
        else:
            raise SystemExit(f"learn_table.py: error: {p} is neither a file nor a folder; pass bench learn JSON files")
    return files


def learn_row(path: Path) -> dict:
    """The figures above of one ``bench learn --json`` output."""
    try:
        d = json.loads(path.read_text())
        promotions = d["promotions"]
        last = promotions[-1] if promotions else None
        return {
            "file": str(path),
            "config": d["config_name"],
            "seed": d["seed"],
            "reached": bool(d["reached"]),
            "wall_to_end_s": d["wall_to_end_s"],
            "timesteps_to_end": d["timesteps_to_end"],
            "last_stage": last["stage"] if last else None,
            "last_stage_success": last["recent_success_rate"] if last else None,
            "promotions_wall_s": " / ".join(f"{p['wall_s']:.0f}" for p in promotions),
            "steps_per_s": round(d["steps_per_s"]),
            "torch_threads": d.get("torch_threads_used", d.get("torch_threads")),
            "cpu_model": d.get("cpu_model", ""),
        }
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SystemExit(f"learn_table.py: error: {path} is not a bench learn --json output ({exc!r})") from None


def _spread(values: list[float]) -> str:
    if not values:
        return "-"
    return f"{min(values):.0f} / {statistics.median(values):.0f} / {max(values):.0f} s"


def summary(rows: list[dict]) -> list[dict]:
    """Per config: runs, distinct seeds, runs that met the last gate, wall-clock to the end (min / median / max)."""
    out = []
    for config in sorted({r["config"] for r in rows}):
        mine = [r for r in rows if r["config"] == config]
        met = [r for r in mine if r["reached"]]
        low, high = wilson_interval(len(met), len(mine))
        out.append(
            {
                "config": config,
                "runs": len(mine),
                "seeds": len({r["seed"] for r in mine}),
                "met_last_gate": len(met),
                "met_last_gate_ci95": f"{100 * low:.0f}-{100 * high:.0f} %",
                "wall_to_end_all": _spread([r["wall_to_end_s"] for r in mine]),
                "wall_to_end_met": _spread([r["wall_to_end_s"] for r in met]),
                "wall_to_end_missed": _spread([r["wall_to_end_s"] for r in mine if not r["reached"]]),
                "max_wall_to_end_min": round(max(r["wall_to_end_s"] for r in mine) / 60, 1),
                "median_steps_per_s": round(statistics.median(r["steps_per_s"] for r in mine)),
            }
        )
    return out


def _markdown(rows: list[dict]) -> str:
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", type=Path, help="bench learn --json files, or folders holding them")
    ap.add_argument("--csv", type=Path, help="also write the per-file table here")
    args = ap.parse_args(argv)
    files = learn_files(args.paths)
    if not files:
        raise SystemExit("learn_table.py: error: no bench_learn_*.json files found; pass the files or their folder")
    rows = sorted((learn_row(f) for f in files), key=lambda r: (r["config"], r["seed"], r["file"]))
    print(_markdown([{k: v for k, v in r.items() if k != "file"} for r in rows]))
    print()
    print(_markdown(summary(rows)))
    if args.csv:
        import pandas as pd

        pd.DataFrame(rows).to_csv(args.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
