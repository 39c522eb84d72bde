"""A non-editable install works: the wheel carries the aircraft, curriculum and scenario data.

The test builds a wheel from a copy of the checkout (``pip wheel --no-build-isolation``: the
venv's setuptools, nothing downloaded), installs it with ``pip install --no-deps --target``
(dependencies come from the current venv, behind the target on ``PYTHONPATH``) and runs the
installed package from a folder that is not the checkout. The evaluation runs with
``NUMBA_DISABLE_JIT=1``: a fresh install would compile every kernel again (~20 s of CPU),
and the interpreted kernels give the same trial table (this test is about packaging, not speed).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from harness.config import REPO_ROOT

#: What a build needs from the checkout (pyproject.toml, setup.py and what they name).
SOURCES = ("harness", "aircraft", "curriculum", "pyproject.toml", "setup.py", "MANIFEST.in", "README.md")
DATA = ("aircraft", "curriculum")


def _run(cmd: list[str], cwd: Path, env: dict | None = None, timeout: int = 300) -> subprocess.CompletedProcess:
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{' '.join(cmd)} ({res.returncode}):\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
    return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(wheel, target folder) of a wheel built from this checkout and installed with --target."""
    root = tmp_path_factory.mktemp("install")
    src = root / "src"
    src.mkdir()
    for name in SOURCES:
        p = REPO_ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(p, src / name)
    wheels = root / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    _run(pip + ["wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", str(wheels), "."], cwd=src)
    (wheel,) = wheels.glob("uav_harness-*.whl")
    target = root / "target"
    _run(pip + ["install", "--no-deps", "--no-index", "-q", "--target", str(target), str(wheel)], cwd=root)
    return wheel, target


def _env(target: Path, **extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("UAV_HARNESS_DATA", "PYTHONPATH")}
    env["PYTHONPATH"] = str(target)  # before the venv's site-packages (and its editable install of the checkout)
    env.update(extra)
    return env


def test_wheel_ships_the_data_folders_unchanged(installed):
    wheel, _ = installed
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for kind in DATA:
            files = sorted((REPO_ROOT / kind).glob("*.toml"))
            assert files, f"no {kind}/*.toml in the checkout"
            for f in files:
                member = f"harness/data/{kind}/{f.name}"
                assert member in names, f"{member} missing from {wheel.name}"
                assert z.read(member) == f.read_bytes(), f"{member} differs from {kind}/{f.name}"
        assert "harness/data/policies/curriculum.card.json" in names


def test_installed_package_finds_its_data_outside_the_checkout(installed, tmp_path):
    _, target = installed
    code = (
        "import harness, harness.config as c, harness.scenarios as s\n"
        "print(harness.__file__)\n"
        "print(c.data_dir('aircraft'))\n"
        "print(c.data_dir('curriculum'))\n"
        "print(sorted(s.load_scenarios()))\n"
        "print(c.load_aircraft('f16').name)\n"
    )
    out = _run([sys.executable, "-c", code], cwd=tmp_path, env=_env(target)).stdout.splitlines()
    assert Path(out[0]).is_relative_to(target), f"imported {out[0]}, not the installed copy in {target}"
    assert Path(out[1]) == target / "harness" / "data" / "aircraft"
    assert Path(out[2]) == target / "harness" / "data" / "curriculum"
    assert "scenario1" in out[3] and out[4] == "f16"


def test_installed_evaluate_runs_from_another_folder(installed, tmp_path):
    _, target = installed
    out = tmp_path / "results"
    cmd = [
        sys.executable,
        "-m",
        "harness.cli",
        "evaluate",
        "--policy",
        "scripted",
        "--trials",
        "1",
        "--scenarios",
        "scenario1/a",
        "--no-trajectories",
        "--out",
        str(out),
    ]
    _run(cmd, cwd=tmp_path, env=_env(target, NUMBA_DISABLE_JIT="1"))
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 1 and bool(trials["success"].iloc[0]), trials.to_dict("records")
    assert (out / "meta.json").is_file() and (out / "missions.csv").is_file()
