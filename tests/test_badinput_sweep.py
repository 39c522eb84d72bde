"""Bad input to sweep, compare, robustness, reproduce and export-acmi: one line naming the value and the fix.

Every test runs ``uav-harness`` in-process through :func:`harness.cli.main` and checks the exit
code and the error line; nothing trains, nothing flies JSBSim and no Ray cluster is started.
"""

from __future__ import annotations

import json
import shutil
import socket
import sys
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness import cli
from harness.config import REPO_ROOT

PAPER = str(REPO_ROOT / "curriculum" / "paper.toml")
FIXTURE = REPO_ROOT / "tests" / "fixtures" / "results_pointmass"
#: a robustness run that flies little (a row it does not refuse fails fast, not after minutes)
ROB_SMALL = ["--backends", "pointmass", "--scenarios", "scenario1/a", "--trials", "1", "--wind-speeds", "0"]
ROB_SMALL += ["--turbulence-levels", "none", "--max-episode-steps", "30"]


def _error(capsys, argv: list[str], code: int = 2) -> str:
    """Run ``uav-harness ARGV``; assert exit ``code`` and one error line (the last), no traceback; return it."""
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == code, err
    assert "Traceback" not in err and "Warning" not in err, err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1, err
    assert err.splitlines()[-1] == errors[0], f"the error must be one line, the last one:\n{err}"
    assert errors[0].startswith(f"uav-harness {argv[0]}: error: "), errors[0]
    return errors[0]


def _sweep_file(tmp_path: Path, axes: str = "seed = [0]") -> Path:
    p = tmp_path / "sw.toml"
    p.write_text(f'name = "sw"\nbase = "{PAPER}"\n[axes]\n{axes}\n')
    return p


# ----------------------------------------------------------------------------- 1. compare
def test_compare_jsbsim_trials_0_skips_jsbsim(tmp_path, monkeypatch, capsys):
    flown: list[tuple[str, int]] = []

    def fake_evaluate(out, policy, backend, **kw):
        flown.append((backend, kw["trials"]))
        return types.SimpleNamespace(out=Path(out))

    reported: list[list[Path]] = []

    def fake_report(folders, out):
        reported.append(list(folders))
        return types.SimpleNamespace(describe=lambda: "report")

    # stand-ins for the simulation and the report (importing the real ones alone takes seconds)
    monkeypatch.setitem(sys.modules, "harness.evaluate", types.SimpleNamespace(evaluate_policy_to=fake_evaluate))
    monkeypatch.setitem(sys.modules, "harness.reporting", types.SimpleNamespace(build_report=fake_report))
    argv = ["compare", "--policy", "scripted", "--trials", "2", "--jsbsim-trials", "0", "--out", str(tmp_path / "c")]
    assert cli.main(argv) == 0
    assert flown == [("pointmass", 2)]
    assert reported == [[tmp_path / "c" / "results" / "pointmass-scripted"]]
    assert "JSBSim skipped" in capsys.readouterr().err
    # the default still flies both, JSBSim with --trials
    flown.clear()
    assert cli.main(argv[:-4] + ["--out", str(tmp_path / "d")]) == 0
    assert flown == [("pointmass", 2), ("jsbsim", 2)]


def test_compare_scenarios_without_names_names_only_compare_flags(tmp_path, capsys):
    line = _error(capsys, ["compare", "--policy", "scripted", "--scenarios", "--out", str(tmp_path / "c")])
    assert "--scenarios is given without a name" in line and "--random-missions" not in line, line
    assert not (tmp_path / "c").exists()


# ----------------------------------------------------------------------------- 2. corrupt sweep.json
@pytest.mark.parametrize("text", ["{bad", "[]", '{"name": "x"}'])
@pytest.mark.parametrize("cmd", ["status", "merge", "report"])
def test_corrupt_sweep_json_is_named(tmp_path, capsys, cmd, text):
    sw = tmp_path / "SW"
    sw.mkdir()
    (sw / "sweep.json").write_text(text)
    argv = (
        ["report", "--sweep", str(sw), "--out", str(tmp_path / "rep")] if cmd == "report" else ["sweep", cmd, str(sw)]
    )
    line = _error(capsys, argv)
    assert f"{sw / 'sweep.json'} is corrupt" in line, line
    assert "not a sweep folder" not in line and "rerun `uav-harness sweep SWEEP.toml --out" in line, line
    assert "or remove the folder" in line, line


# ----------------------------------------------------------------------------- 3. --address
@pytest.mark.parametrize("address", ["bogus", "", "ray://", "host:0", "host:99999", "http://h:1", "ray://h:x"])
def test_sweep_address_of_a_bad_form_is_refused_up_front(tmp_path, capsys, address):
    out = tmp_path / "o"
    line = _error(capsys, ["sweep", str(_sweep_file(tmp_path)), "--out", str(out), "--address", address])
    assert f"--address {address!r} is not allowed" in line and "ray://HOST:PORT" in line, line
    assert "drop --address" in line, line
    assert not out.exists(), "nothing is written for a bad --address"


def test_sweep_address_forms_that_are_allowed():
    from harness.sweep import check_ray_address

    assert check_ray_address("auto") is None
    assert check_ray_address("ray://head-1.example.org:10001") == ("head-1.example.org", 10001)
    assert check_ray_address("10.0.0.5:6379") == ("10.0.0.5", 6379)
    assert check_ray_address("[::1]:6379") == ("::1", 6379)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("scheme", ["ray://", ""])
def test_sweep_address_that_does_not_answer_is_one_line(tmp_path, capsys, scheme):
    address = f"{scheme}127.0.0.1:{_closed_port()}"
    out = tmp_path / "o"
    line = _error(capsys, ["sweep", str(_sweep_file(tmp_path)), "--out", str(out), "--address", address])
    assert f"cannot connect to the Ray cluster at --address {address!r}" in line, line
    assert "ray start --head" in line and "drop --address" in line, line
    assert not out.exists(), "the address is probed before anything is written"


def test_sweep_address_auto_without_a_cluster_is_one_line(tmp_path, monkeypatch, capsys):
    import warnings

    def no_cluster(*a, **kw):  # what ray.init(address="auto") does when no cluster runs (and a client warning)
        warnings.warn("Ray Client connection timed out. Ensure that the Ray Client port ...", UserWarning)
        raise ConnectionError("Could not find any running Ray instance. Please specify the one to connect to.")

    # a stand-in for Ray: no cluster is started or looked for (and importing the real one takes seconds)
    ray = types.SimpleNamespace(init=no_cluster, is_initialized=lambda: False, shutdown=lambda: None)
    monkeypatch.setitem(sys.modules, "ray", ray)
    line = _error(capsys, ["sweep", str(_sweep_file(tmp_path)), "--out", str(tmp_path / "o"), "--address", "auto"])
    assert "cannot connect to the Ray cluster at --address 'auto'" in line, line
    assert "Could not find any running Ray instance" in line and "ray start --head" in line, line


# ----------------------------------------------------------------------------- 4. seed axis
@pytest.mark.parametrize("seeds", ["[99999999999]", "[-1]", "[0, 4294967296]", "[1.5]", "[true]"])
def test_sweep_seed_axis_out_of_range_fails_at_load(tmp_path, capsys, seeds):
    line = _error(capsys, ["sweep", str(_sweep_file(tmp_path, f"seed = {seeds}")), "--dry-run"])
    assert "axis seed = " in line and "must list integers >= 0 and <= 4294967295" in line, line


def test_sweep_seed_axis_at_the_limit_passes(tmp_path, capsys):
    assert cli.main(["sweep", str(_sweep_file(tmp_path, "seed = [0, 4294967295]")), "--dry-run"]) == 0
    assert "seed-4294967295" in capsys.readouterr().out


# ----------------------------------------------------------------------------- 5. reproduce --runs-dir
def test_reproduce_runs_dir_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "somefile.csv"
    f.write_text("x\n")
    line = _error(capsys, ["reproduce", "--runs-dir", str(f), "--out", str(tmp_path / "r")])
    assert "--runs-dir" in line and str(f) in line and "is an existing file, not a folder" in line, line
    line = _error(capsys, ["reproduce", "--runs-dir", str(f / "sub"), "--out", str(tmp_path / "r")])
    assert "--runs-dir" in line and "is an existing file, not a folder" in line and "Errno" not in line, line


def test_reproduce_library_refuses_a_runs_dir_file(tmp_path):
    from harness.config import ConfigError
    from harness.reproduce import reproduce

    f = tmp_path / "somefile.csv"
    f.write_text("x\n")
    with pytest.raises(ConfigError, match="--runs-dir .* is an existing file, not a folder"):
        reproduce(tmp_path / "r", runs_dir=f)


# ----------------------------------------------------------------------------- 6. robustness labels
def test_robustness_duplicate_labels_are_refused(tmp_path, capsys):
    out = tmp_path / "rob"
    argv = ["robustness", "--policy", "scripted", "shipped", "--label", "a", "a", *ROB_SMALL, "--out", str(out)]
    line = _error(capsys, argv)
    assert "label(s) ['a'] given to more than one policy" in line and "its own --label" in line, line
    assert not out.exists()


def test_robustness_same_policy_twice_without_labels_is_refused(tmp_path, capsys):
    out = tmp_path / "rob"
    line = _error(capsys, ["robustness", "--policy", "scripted", "scripted", *ROB_SMALL, "--out", str(out)])
    assert "share the name(s) ['scripted']" in line and "--label" in line, line


@pytest.mark.parametrize("label", ["../../evil", "a/b", ".hidden", "..", "a b", "x;rm"])
def test_robustness_label_that_is_no_plain_name_is_refused(tmp_path, capsys, label):
    out = tmp_path / "o" / "rob"
    line = _error(capsys, ["robustness", "--policy", "scripted", "--label", label, *ROB_SMALL, "--out", str(out)])
    assert f"--label {label!r} is not allowed" in line and "no '/', no leading '.'" in line, line
    assert not (tmp_path / "o").exists() and not (tmp_path / "evil").exists()


@pytest.mark.parametrize("label", ["robust-s0", "margin_fpa-s0:curriculum", "polish_economy_15-s1:curriculum", "a+b.1"])
def test_robustness_labels_used_in_the_repo_pass(label):
    from harness.robustness import RobustnessPlan

    RobustnessPlan(policies=("scripted",), labels=(label,)).validate()


# ----------------------------------------------------------------------------- 7. export-acmi
def _results_with(tmp_path: Path, edit) -> Path:
    d = tmp_path / "res"
    shutil.copytree(FIXTURE, d)
    t = pd.read_parquet(d / "trajectories.parquet")
    edit(t).to_parquet(d / "trajectories.parquet", index=False)
    return d


def test_export_acmi_empty_table_says_the_table_is_empty(tmp_path, capsys):
    d = _results_with(tmp_path, lambda t: t.iloc[:0])
    line = _error(capsys, ["export-acmi", str(d), "--out", str(tmp_path / "x.acmi")])
    assert f"{d / 'trajectories.parquet'} has no rows" in line and "without --no-trajectories" in line, line
    assert "filters" not in line.replace("before any filter", ""), line
    assert not (tmp_path / "x.acmi").exists()


@pytest.mark.parametrize("column,value", [("t_s", np.nan), ("north_m", np.inf), ("altitude_m", np.nan)])
def test_export_acmi_refuses_non_finite_time_or_position(tmp_path, capsys, column, value):
    def edit(t: pd.DataFrame) -> pd.DataFrame:
        t[column] = value
        return t

    d = _results_with(tmp_path, edit)
    line = _error(capsys, ["export-acmi", str(d), "--out", str(tmp_path / "x.acmi"), "--scenario", "scenario1"])
    assert f"{d / 'trajectories.parquet'}:" in line and f"NaN or infinite {column}" in line, line
    assert not (tmp_path / "x.acmi").exists()


def test_export_acmi_library_refuses_nan_time(tmp_path):
    from harness.acmi import export_acmi

    t = pd.read_parquet(FIXTURE / "trajectories.parquet")
    t["t_s"] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        export_acmi(t, tmp_path / "x.acmi")
    assert not (tmp_path / "x.acmi").exists()


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))


# ----------------------------------------------------------------------------- a folder of another sweep
def test_sweep_into_the_folder_of_another_sweep_is_refused(tmp_path):
    """Writing sweep 'sw' over sweep 'other' would orphan other's cells under sw's sweep.json: refused."""
    from harness.config import ConfigError
    from harness.sweep import _write_cell_sources, expand_cells, load_sweep

    spec = load_sweep(_sweep_file(tmp_path))
    out = tmp_path / "SW"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"name": "other", "axes": [], "cells": []}))
    with pytest.raises(ConfigError, match="holds sweep 'other', not 'sw'"):
        _write_cell_sources(spec, out, expand_cells(spec))
    assert json.loads((out / "sweep.json").read_text())["name"] == "other", "the other sweep's record is kept"
    (out / "sweep.json").write_text(json.dumps({"name": "sw", "axes": [], "cells": []}))
    _write_cell_sources(spec, out, expand_cells(spec))  # its own folder: rewritten (a rerun, more seeds)
    assert json.loads((out / "sweep.json").read_text())["name"] == "sw"
