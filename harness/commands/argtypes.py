"""Argparse ``type=`` validators shared by every subcommand: bad flags fail with one line.

Each factory returns a converter that raises ``argparse.ArgumentTypeError`` with the value,
what is allowed and the fix; argparse then prints ``uav-harness CMD: error: argument
--flag: ...`` and exits with code 2, without a traceback::

    p.add_argument("--trials", type=positive_int("trials per case"), default=30)
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--ref-lat", type=float_range(-90, 90, "latitude in degrees"), default=36.0)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable

from harness.config import SEED_MAX  # noqa: F401 - re-exported: the seed range of every --seed


def _int(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; give {what} as a whole number") from None


def integer(what: str = "the value") -> Callable[[str], int]:
    """Any whole number (the range is checked later, by the command, with its own message)."""

    def convert(text: str) -> int:
        return _int(text, what)

    convert.__name__ = "int"
    return convert


def int_range(low: int, high: int | None = None, what: str = "the value") -> Callable[[str], int]:
    """An integer in ``[low, high]`` (``high=None``: no upper limit)."""
    span = f">= {low}" if high is None else f"in [{low}, {high}]"

    def convert(text: str) -> int:
        v = _int(text, what)
        if v < low or (high is not None and v > high):
            raise argparse.ArgumentTypeError(f"{v} is not allowed: {what} must be an integer {span}")
        return v

    convert.__name__ = f"int {span}"  # argparse names the type in its messages
    return convert


def positive_int(what: str = "the value") -> Callable[[str], int]:
    """An integer >= 1 (counts of trials, aircraft, workers, sizes)."""
    return int_range(1, None, what)


def nonneg_int(what: str = "the value") -> Callable[[str], int]:
    """An integer >= 0."""
    return int_range(0, None, what)


#: ``--seed``: 0 .. 2**32 - 1.
SEED = int_range(0, SEED_MAX, "a seed")


def float_range(
    low: float, high: float, what: str = "the value", *, low_open: bool = False, high_open: bool = False
) -> Callable[[str], float]:
    """A finite float in ``[low, high]`` (``low_open``/``high_open``: exclude that end; use ``math.inf``)."""
    lo, hi = "(" if low_open else "[", ")" if high_open else "]"
    span = f"in {lo}{low:g}, {high:g}{hi}"

    def convert(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; give {what} {span}") from None
        if not math.isfinite(v) or v < low or v > high or (low_open and v == low) or (high_open and v == high):
            raise argparse.ArgumentTypeError(f"{text} is not allowed: {what} must be a finite number {span}")
        return v

    convert.__name__ = f"float {span}"
    return convert


def number(what: str = "the value") -> Callable[[str], float]:
    """Any finite float (the range is checked later, by the command or config, with its own message)."""

    def convert(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; give {what} as a number") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text} is not allowed: {what} must be a finite number")
        return v

    convert.__name__ = "float"
    return convert


def positive_float(what: str = "the value") -> Callable[[str], float]:
    """A finite float > 0 (durations, scales)."""
    return float_range(0.0, math.inf, what, low_open=True, high_open=True)


def name_text(what: str = "the name", example: str = "my_policy") -> Callable[[str], str]:
    """A non-empty name (labels in tables and folder names): an empty or blank one is refused."""

    def convert(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed: {what} must be a non-empty name; give one, e.g. {example}, or drop the flag"
            )
        return text

    convert.__name__ = "name"
    return convert


def case_name(what: str = "the name", example: str = "my_mission") -> Callable[[str], str]:
    """A name that labels table rows (a mission's case): non-empty and without ``/``.

    The tables join scenario and case as ``scenario/case`` (``evaluate --scenarios``, the report's
    case keys), so a ``/`` inside a case name would make its key ambiguous.
    """
    non_empty = name_text(what, example)

    def convert(text: str) -> str:
        non_empty(text)
        if "/" in text:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed: {what} must not contain '/' (tables name cases scenario/case); "
                f"give e.g. {text.replace('/', '_')}"
            )
        return text

    convert.__name__ = "name"
    return convert


def existing_dir(what: str = "folder") -> Callable[[str], Path]:
    """A path to an existing folder."""

    def convert(text: str) -> Path:
        p = Path(text)
        if not p.exists():
            raise argparse.ArgumentTypeError(f"{what} {text!r} does not exist; check the path")
        if not p.is_dir():
            raise argparse.ArgumentTypeError(f"{what} {text!r} is a file, not a folder; give the folder's path")
        return p

    convert.__name__ = "existing folder"
    return convert


def out_dir(what: str = "output folder") -> Callable[[str], Path]:
    """A folder to write into: it may not exist yet, but must not be an existing file."""

    def convert(text: str) -> Path:
        p = Path(text)
        if p.exists() and not p.is_dir():
            raise argparse.ArgumentTypeError(
                f"{what} {text!r} is an existing file, not a folder; choose a folder path (it is created if missing)"
            )
        return p

    convert.__name__ = "output folder"
    return convert


def out_file(what: str = "the file", example: str = "out.png") -> Callable[[str], Path]:
    """A file to write: not an existing folder, and no folder on its path may be an existing file.

    ``what`` names the file in the message (``"the .acmi file"``), ``example`` is a file name
    to suggest inside a folder given by mistake (``"replay.acmi"``).
    """

    def convert(text: str) -> Path:
        p = Path(text)
        if p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a folder; give {what} to write, e.g. {text}/{example}")
        for parent in p.parents:
            if parent.exists() and not parent.is_dir():
                raise argparse.ArgumentTypeError(
                    f"{text!r} cannot be written: {str(parent)!r} is a file, not a folder; choose another path"
                )
        return p

    convert.__name__ = "output file"
    return convert
