"""The ``uav-harness`` command: one subcommand per pipeline stage.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int`` (or the named pair below); heavy imports (torch, JSBSim) happen
inside ``run`` so ``uav-harness --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from harness.config import ConfigError

#: subcommand -> (module, add-arguments function, run function, help)
COMMANDS: dict[str, tuple[str, str, str, str]] = {
    "demo": ("harness.demo", "add_arguments", "run", "the README's main job: fly the test missions, write reports/"),
    "bench": ("harness.bench", "add_arguments", "run", "benchmarks (env / train); --json for one JSON object"),
    "evaluate": ("harness.evaluate", "add_arguments", "run", "evaluate a policy on the test missions -> tidy tables"),
    "train": ("harness.train", "add_arguments", "run", "train PPO(+RND+SIL) on a curriculum; --resume to continue"),
    "reproduce": ("harness.reproduce", "add_arguments", "run", "reproduce the paper's Table 1 and Figures 14-15"),
    "calibrate": ("harness.calibrate", "add_calibrate_arguments", "run_calibrate",
                  "fit the point-mass twin of a JSBSim aircraft"),
    "report": ("harness.report", "add_report_arguments", "run_report", "evaluation tables -> PDF/PNG/CSV report"),
    "compare": ("harness.compare", "add_arguments", "run", "evaluate one policy on both backends and write the report"),
    "export-acmi": ("harness.acmi", "add_export_acmi_arguments", "run_export_acmi",
                    "export trajectories to Tacview ACMI"),
    "sweep": ("harness.commands.sweep", "add_arguments", "run", "grid of training runs + evaluations on Ray -> one table"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uav-harness", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (mod_name, add_fn, run_fn, help_) in COMMANDS.items():
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as e:
            if e.name != mod_name:
                raise
            continue  # not built yet in this checkout
        p = sub.add_parser(name, help=help_, description=help_)
        getattr(mod, add_fn)(p)
        p.set_defaults(_run=getattr(mod, run_fn))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except (ConfigError, FileNotFoundError) as e:
        print(f"uav-harness {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"uav-harness {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
