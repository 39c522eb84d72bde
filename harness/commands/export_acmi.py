"""``uav-harness export-acmi``: trajectories of a results folder -> one Tacview ACMI 2.1 file.

    uav-harness export-acmi RESULTS_DIR --out FILE.acmi [--scenario S --case C --trial N ...]

Command-line glue over :func:`harness.acmi.export_acmi` (format and frames: :mod:`harness.acmi`):
reads ``trajectories.parquet`` and ``missions.csv`` (docs/data-contracts.md), keeps the rows the
filters name and writes the file. It never imports simulation code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.acmi import DEFAULT_REFERENCE_LAT_DEG, DEFAULT_REFERENCE_LON_DEG, FINITE_COLUMNS
from harness.commands.argtypes import SEED, existing_dir, float_range, nonneg_int, out_file


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-harness export-acmi RESULTS_DIR --out FILE.acmi [filters]``."""
    parser.add_argument(
        "results_dir",
        type=existing_dir("results folder"),
        metavar="RESULTS_DIR",
        help="evaluation results folder holding trajectories.parquet and missions.csv",
    )
    parser.add_argument(
        "--out",
        required=True,
        type=out_file("the .acmi file", "replay.acmi"),
        metavar="FILE.acmi",
        help="ACMI file to write",
    )
    parser.add_argument("--scenario", help="keep only this scenario, e.g. scenario2")
    parser.add_argument("--case", help="keep only this case, e.g. c")
    parser.add_argument("--trial", type=nonneg_int("a trial index"), help="keep only this trial index")
    parser.add_argument("--seed", type=SEED, help="keep only this seed")
    parser.add_argument("--backend", help="keep only this backend: pointmass or jsbsim")
    parser.add_argument("--policy", help="keep only this policy label, e.g. curriculum")
    parser.add_argument("--policy-stage", dest="policy_stage", help="keep only this policy_stage, e.g. final")
    parser.add_argument(
        "--ref-lat",
        dest="reference_lat_deg",
        default=DEFAULT_REFERENCE_LAT_DEG,
        type=float_range(-85.0, 85.0, "the reference latitude in degrees (flat-earth frame: away from the poles)"),
        help=f"latitude of the local origin in degrees (default {DEFAULT_REFERENCE_LAT_DEG})",
    )
    parser.add_argument(
        "--ref-lon",
        dest="reference_lon_deg",
        default=DEFAULT_REFERENCE_LON_DEG,
        type=float_range(-180.0, 180.0, "the reference longitude in degrees"),
        help=f"longitude of the local origin in degrees (default {DEFAULT_REFERENCE_LON_DEG})",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``export-acmi``; returns 0, or 2 with a message naming the problem."""
    import numpy as np

    from harness.acmi import export_acmi
    from harness.reporting.io import TRIAL_KEY, SchemaError, load_missions, load_trajectories

    folder = Path(args.results_dir)
    try:
        traj = (
            load_trajectories(folder / "trajectories.parquet") if (folder / "trajectories.parquet").is_file() else None
        )
        if traj is None:
            raise SchemaError(f"{folder}: no trajectories.parquet; evaluate with trajectory recording enabled")
        missions = load_missions(folder / "missions.csv") if (folder / "missions.csv").is_file() else None
    except SchemaError as e:
        print(f"uav-harness export-acmi: error: {e}", file=sys.stderr)
        return 2
    table = folder / "trajectories.parquet"
    if traj.empty:
        print(
            f"uav-harness export-acmi: error: {table} has no rows (the table itself is empty, before any filter): "
            f"the evaluation recorded no trajectories; rerun `uav-harness evaluate ... --out {folder}` without "
            f"--no-trajectories",
            file=sys.stderr,
        )
        return 2
    sel = traj
    for col in ("scenario", "case", "trial", "seed", "backend", "policy", "policy_stage"):
        want = getattr(args, col, None)
        if want is None:
            continue
        keep = sel[col] == want
        if not keep.any():
            print(
                f"uav-harness export-acmi: error: no trajectory with {col}={want!r} among the selected rows; "
                f"available: {sorted(map(str, sel[col].unique()))}",
                file=sys.stderr,
            )
            return 2
        sel = sel[keep]
    finite = np.isfinite(sel[list(FINITE_COLUMNS)].to_numpy(dtype=float)).all(axis=1)
    if not finite.all():
        bad = sel[~finite]
        cols = [c for c in FINITE_COLUMNS if not np.isfinite(bad[c].to_numpy(dtype=float)).all()]
        first = bad.iloc[0]
        print(
            f"uav-harness export-acmi: error: {table}: {len(bad)} of {len(sel)} selected rows have a NaN or "
            f"infinite {'/'.join(cols)} (first: {first['scenario']} {first['case']} trial {first['trial']}, "
            f"{first['backend']}); ACMI needs finite times and positions: re-evaluate into {folder}, or export "
            f"other trials with --scenario/--case/--trial",
            file=sys.stderr,
        )
        return 2
    path = export_acmi(
        sel, args.out, missions, reference_lat_deg=args.reference_lat_deg, reference_lon_deg=args.reference_lon_deg
    )
    n = sel.groupby(TRIAL_KEY).ngroups
    print(f"wrote {path}: {n} trajectories, {len(sel)} samples")
    return 0
