"""``python -m harness.commands.ship POLICY.zip RESULTS_DIR...``: ship a trained policy inside the package.

A maintainer's tool, not a ``uav-harness`` subcommand (it writes into ``harness/data/policies/``):
command-line glue over :func:`harness.ship.ship` (what the card holds: :mod:`harness.ship`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("policy", type=Path)
    p.add_argument("results", type=Path, nargs="+", help="evaluation folders of this policy")


def run(args: argparse.Namespace) -> int:
    """Ship ``args.policy`` with the results measured in ``args.results``; the destination goes to stderr."""
    from harness.ship import ship

    out = ship(args.policy, args.results)
    print(f"shipped {args.policy} -> {out} (+ {out.with_suffix('.card.json').name})", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m harness.commands.ship``: parse ``argv`` and :func:`run`."""
    p = argparse.ArgumentParser(
        prog="python -m harness.commands.ship", description="Ship a trained policy inside the package."
    )
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
