"""The ``uav-harness`` command: one subcommand per pipeline stage.

Each subcommand lives in its own module ``harness/commands/<name>.py`` exposing
``add_arguments(parser)`` and ``run(args) -> int`` (one line in :data:`COMMANDS` registers it);
heavy imports (torch, JSBSim) happen inside ``run`` so ``uav-harness --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import re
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


#: A value that starts with a minus sign and is a number or a comma-separated list of numbers
#: (``-5000,0,5000``, ``-33.9,151.2,5000``, ``-1e3``): never an option, whatever argparse guesses.
_NEGATIVE_NUMBERS = re.compile(
    r"-(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?(?:\s*,\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)*"
)


class OneLineErrorParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (``uav-harness CMD: error: ...``) and exit code 2.

    A flag taking one value accepts a value that starts with a minus sign in the space form too
    (``fly --goal -5000,0,5000``, ``fly --latlon -33.9,151.2,5000``): argparse alone takes such a
    token for an unknown option and stops with "expected one argument", so :meth:`parse_known_args`
    first attaches it to its flag (``--goal=-5000,0,5000``).
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(self._attach_negative_values(args), namespace)

    def _one_value_flag(self, token: str) -> argparse.Action | None:
        """The optional action ``token`` names (exactly or as a unique ``--`` prefix) when it takes one value."""
        action = self._option_string_actions.get(token)
        if action is None and self.allow_abbrev and token.startswith("--") and "=" not in token:
            found = {a for s, a in self._option_string_actions.items() if s.startswith(token)}
            action = found.pop() if len(found) == 1 else None
        return action if action is not None and action.nargs is None and action.option_strings else None

    def _attach_negative_values(self, args: list[str]) -> list[str]:
        out: list[str] = []
        i = 0
        while i < len(args):
            token = args[i]
            if token == "--":  # everything after it is positional
                return out + args[i:]
            nxt = args[i + 1] if i + 1 < len(args) else None
            if (
                nxt is not None
                and nxt not in self._option_string_actions
                and _NEGATIVE_NUMBERS.fullmatch(nxt)
                and self._one_value_flag(token) is not None
            ):
                out.append(f"{token}={nxt}")
                i += 2
                continue
            out.append(token)
            i += 1
        return out


class SubcommandParser(OneLineErrorParser):
    """The parser of one subcommand: it refuses arguments it does not know itself, so the message names the
    subcommand and points to its own help (``uav-harness CMD: error: unrecognized arguments: --x (see
    `uav-harness CMD --help`)``); argparse would leave them to the top-level parser, whose message points to
    ``uav-harness --help``, where the subcommand's flags are not listed."""

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, extras


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(prog="uav-harness", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--debug", action="store_true", help="show the Python traceback of an error instead of the one-line message"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=SubcommandParser)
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
