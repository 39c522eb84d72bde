"""The one-way flow, checked on imports: the report layer loads no simulation, RL or gymnasium code."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = (
    "gymnasium",
    "torch",
    "stable_baselines3",
    "numba",
    "jsbsim",
    "harness.dynamics",
    "harness.envs",
    "harness.algos",
    "harness.evaluate",
)


@pytest.mark.parametrize("module", ["harness", "harness.reporting", "harness.commands.report", "harness.reasons"])
def test_light_modules_import_nothing_heavy(module):
    code = (
        f"import sys, {module}\n"
        f"loaded = [m for m in {HEAVY!r} if m in sys.modules]\n"
        f"assert not loaded, f'import {module} loaded {{loaded}}'\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]


def test_gymnasium_id_registered_by_the_env_package():
    code = (
        "import gymnasium as gym, harness.envs\n"
        "assert type(gym.make('harness/UAVGoal-v0').unwrapped).__name__ == 'UAVGoalEnv'\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]


def test_library_never_imports_command_line_code():
    """Only harness/cli.py and harness/commands/ may import harness.commands or harness.cli (command-line code
    kept apart from the library): found statically, so an import inside a function or a ``__main__`` block counts."""
    from pathlib import Path

    from tests.import_scan import imported_modules

    package = Path(__file__).resolve().parent.parent / "harness"
    offenders = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()
        if rel == "cli.py" or rel.startswith("commands/"):
            continue
        offenders += [
            f"harness/{rel}:{line} imports {n}"
            for line, n in imported_modules(path)
            if n in ("harness.cli", "harness.commands") or n.startswith("harness.commands.")
        ]
    assert not offenders, offenders
