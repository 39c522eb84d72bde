"""Where a result came from: the code's git commit and the versions of the packages that made it.

Training cards, evaluation ``meta.json`` and shipped policy cards record :func:`provenance`,
so a number can be traced to the code and libraries that produced it. Nothing here imports
the packages it reports (versions come from the installed distributions' metadata), so
recording provenance costs no import time and works on a machine without torch or JSBSim.
"""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from harness import __version__

#: Distributions whose versions decide a result (simulation, learning, tables).
PACKAGES: tuple[str, ...] = ("numpy", "numba", "gymnasium", "stable-baselines3", "torch", "jsbsim", "pandas")

#: The checkout the package runs from (the folder holding ``harness/``); an installed wheel has none.
_CHECKOUT = Path(__file__).resolve().parent.parent


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes: how result files name the exact policy or scenario file they used."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def command_line(argv: list[str] | None = None) -> str:
    """The command as a user would type it again: ``sys.argv`` with the console script's folder dropped.

    ``/home/me/venv/bin/uav-harness evaluate ...`` is recorded as ``uav-harness evaluate ...``, so
    result files name no machine's paths; any other ``argv[0]`` (a script, ``-c``) is kept as given.
    """
    args = list(sys.argv if argv is None else argv)
    if args and Path(args[0]).name == "uav-harness":
        args[0] = "uav-harness"
    return " ".join(args)


def git_commit(repo: str | Path | None = None) -> str:
    """Short commit hash of the checkout holding the package, ``-dirty`` if tracked files changed.

    ``"unknown"`` when the package is not run from the top of a git checkout (an installed
    wheel) or git is not available.
    """
    cwd = Path(repo) if repo is not None else _CHECKOUT
    if not (cwd / ".git").exists():
        return "unknown"  # e.g. a wheel installed into a venv that happens to lie inside some checkout
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=5
        )
        if out.returncode != 0 or not out.stdout.strip():
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd, capture_output=True, text=True, timeout=5
        ).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@functools.lru_cache(maxsize=1)
def package_versions() -> dict[str, str]:
    """Installed version of each of :data:`PACKAGES` (``"absent"`` when not installed), plus Python's."""
    out = {"python": platform.python_version(), "uav-harness": __version__}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def provenance() -> dict[str, object]:
    """``{"commit": ..., "versions": {...}}``: what cards and result folders record."""
    return {"commit": git_commit(), "versions": package_versions()}
