"""``uav-harness calibrate``: fit the point-mass twin of a JSBSim aircraft, print it, optionally write it.

    uav-harness calibrate --aircraft f16 [--write] [--twin [--write-twin]] [--json FILE]

Command-line glue only: the flights and fits are :func:`harness.calibrate.calibrate` (and
:func:`harness.calibrate_twin.calibrate_twin` for the lagged twin); ``--write`` goes through
:func:`harness.calibrate.write_calibration`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from harness.commands.argtypes import out_file
from harness.config import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``uav-harness calibrate``."""
    parser.add_argument("--aircraft", default="f16", help="aircraft file name (aircraft/<name>.toml)")
    parser.add_argument("--write", action="store_true", help="write the fitted values into the aircraft file")
    parser.add_argument(
        "--json",
        dest="json_out",
        type=out_file("the JSON file", "calibration.json"),
        default=None,
        help="also save the full result (with points) here",
    )
    parser.add_argument(
        "--twin",
        action="store_true",
        help="also fit the lagged twin ([pointmass.twin]: bank/load-factor lags, CLmax, Mach drag rise; "
        "harness/calibrate_twin.py) and print JSBSim vs paper twin vs lagged twin",
    )
    parser.add_argument(
        "--write-twin",
        action="store_true",
        help="with --twin: write only [pointmass.twin] (the paper twin's [pointmass] stays as it is)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the calibration, print the fit, optionally write it; returns the exit code."""
    from harness.calibrate import calibrate, write_calibration

    if getattr(args, "write_twin", False) and not getattr(args, "twin", False):
        raise ConfigError(
            "--write-twin writes the lagged twin that --twin fits; add --twin "
            "(uav-harness calibrate --twin --write-twin)"
        )
    result = calibrate(args.aircraft)
    summary = {k: result[k] for k in ("pointmass", "commands", "calibration")}
    twin = None
    if getattr(args, "twin", False):
        from harness.calibrate_twin import calibrate_twin

        twin = calibrate_twin(args.aircraft, result)
        summary["twin"] = {k: twin[k] for k in ("twin", "fit")}
        result["twin"] = twin
    print(json.dumps(summary, indent=2))
    if twin is not None:
        from harness.calibrate_twin import format_comparison

        print(format_comparison(twin))
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(result, indent=2))
    if args.write:
        path = write_calibration(result)
        print(f"wrote {path}")
    if twin is not None and (args.write or getattr(args, "write_twin", False)):
        from harness.calibrate_twin import write_twin

        print(f"wrote [pointmass.twin] into {write_twin(twin, args.aircraft)}")
    return 0
