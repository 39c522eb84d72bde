"""The ``uav-harness`` command: one subcommand per pipeline stage.

Each subcommand lives in its own module ``harness/commands/<name>.py`` exposing
``add_arguments(parser)`` and ``run(args) -> int`` (one line in :data:`COMMANDS` registers it);
heavy imports (torch, JSBSim) happen inside ``run`` so ``uav-harness --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from harness.config import ConfigError, RunInterrupted

#: subcommand -> (module exposing ``add_arguments(parser)`` and ``run(args) -> int``, help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("harness.commands.demo", "the README's main job: fly the test missions, write reports/"),
    "bench": ("harness.commands.bench", "benchmarks (env / train); --json for one JSON object"),
    "evaluate": ("harness.commands.evaluate", "evaluate a policy on the test missions -> tidy tables"),
    "train": ("harness.commands.train", "train PPO(+RND+SIL) on a curriculum; --resume to continue"),
    "reproduce": ("harness.commands.reproduce", "reproduce the paper's Table 1 and Figures 14-15"),
    "calibrate": ("harness.commands.calibrate", "fit the point-mass twin of a JSBSim aircraft"),
    "report": ("harness.commands.report", "evaluation tables -> PDF/PNG/CSV report"),
    "compare": ("harness.commands.compare", "evaluate one policy on both backends and write the report"),
    "export-acmi": ("harness.commands.export_acmi", "export trajectories to Tacview ACMI"),
    "fly": ("harness.commands.fly", "fly your own waypoints (timed goal changes, several copies)"),
    "missions": ("harness.commands.missions", "show missions: legs, signed turns, altitudes (--json, --plot)"),
    "robustness": ("harness.commands.robustness", "success vs wind and turbulence, both backends"),
    "sweep": ("harness.commands.sweep", "grid of training runs + evaluations on Ray -> one table"),
    "finetune-gap": ("harness.commands.finetune_gap", "fine-tune on JSBSim in chunks; gap per 1e5 steps"),
}


class OneLineErrorParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (``uav-harness CMD: error: ...``) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(prog="uav-harness", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--debug", action="store_true", help="show the Python traceback of an error instead of the one-line message"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (mod_name, help_) in COMMANDS.items():
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as e:
            if e.name != mod_name:
                raise
            continue  # not built yet in this checkout
        p = sub.add_parser(name, help=help_, description=help_)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; every failure is one line on stderr and a non-zero exit code.

    Exit codes: 2 for bad input (usage errors and :class:`ConfigError`, which name the
    value, what is allowed and the fix), 1 for any other error (type and message),
    128 + N when stopped by signal N (130 for Ctrl-C). ``--debug`` re-raises instead,
    so Python prints the traceback.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # usage error (printed by the parser) or --help
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    prog = f"uav-harness {args.command}"
    try:
        return int(args._run(args) or 0)
    except RunInterrupted as e:
        print(f"{prog}: {_one_line(e)}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (ConfigError, FileNotFoundError, NotADirectoryError, IsADirectoryError, FileExistsError) as e:
        if args.debug:
            raise
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - the last resort: one line, the traceback only with --debug
        if args.debug:
            raise
        print(
            f"{prog}: error: {type(e).__name__}: {_one_line(e)} (rerun with --debug for the traceback)", file=sys.stderr
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
