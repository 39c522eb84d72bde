"""One error path: every bad input is one line naming the value, what is allowed and the fix; no traceback.

The table has one row per bad input: the argv of ``uav-harness``, the expected exit code and a
phrase of the message. Rows run in-process through :func:`harness.cli.main` (fast); one test
runs the installed console script to show the real process prints no traceback either.
Placeholders in argv: ``{tmp}`` is the test's folder holding the fixture files below.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from harness import cli
from harness.config import REPO_ROOT, ConfigError

PAPER = str(REPO_ROOT / "curriculum" / "paper.toml")
R = ["--no-progress"]
#: a robustness run that flies little (a row it does not refuse fails fast, not after minutes)
ROB_SMALL = ["--backends", "pointmass", "--scenarios", "scenario1/a", "--trials", "1", "--wind-speeds", "0"]
ROB_SMALL += ["--turbulence-levels", "none", "--max-episode-steps", "30"]
#: an evaluation that flies little (a row it does not refuse fails fast, not after minutes)
EV_SMALL = ["--scenarios", "scenario1/a", "--trials", "1", "--max-episode-steps", "30", "--out", "{tmp}/e"]

#: (argv, exit code, phrase of the error line)
ROWS: list[tuple[list[str], int, str]] = [
    # -- the command line itself
    (["fly-to-the-moon"], 2, "invalid choice: 'fly-to-the-moon'"),
    (["evaluate", "--policy", "scripted"], 2, "the following arguments are required: --out"),
    # -- train: configs
    (["train", "--config", "{tmp}/missing.toml", "--run-dir", "{tmp}/r", *R], 2, "missing.toml' does not exist"),
    (["train", "--config", "{tmp}/syntax.toml", "--run-dir", "{tmp}/r", *R], 2, "is not valid TOML"),
    (["train", "--config", "{tmp}/unknown_key.toml", "--run-dir", "{tmp}/r", *R], 2, "unknown key(s) ['n_env']"),
    (["train", "--config", "{tmp}/wrong_type.toml", "--run-dir", "{tmp}/r", *R], 2, "n_envs='many' must be an integer"),
    (["train", "--config", "{tmp}/bad_env.toml", "--run-dir", "{tmp}/r", *R], 2, "obs_mode='sonar'"),
    (["train", "--config", "{tmp}/bad_extends.toml", "--run-dir", "{tmp}/r", *R], 2, "extends = 'nope.toml' but"),
    (["train", "--config", "{tmp}/bad_stage.toml", "--run-dir", "{tmp}/r", *R], 2, "episodes=0 must be >= 1"),
    (["train", "--config", "{tmp}/env_not_table.toml", "--run-dir", "{tmp}/r", *R], 2, "env=5 must be a table"),
    (
        ["train", "--config", "{tmp}/fuel_scalar.toml", "--run-dir", "{tmp}/r", *R],
        2,
        "start_fuel_fraction=3.0 must be a list of 2 values (float, float), in brackets",
    ),
    (
        ["train", "--config", "{tmp}/fuel_over.toml", "--run-dir", "{tmp}/r", *R],
        2,
        "initial_fuel_kg=1e+09 is more than aircraft 'f16' holds (3162.4 kg",
    ),
    (
        ["train", "--config", "{tmp}/bad_budget.toml", "--run-dir", "{tmp}/r", *R],
        2,
        "budgets.paper=-1.0 must be a positive number",
    ),
    # -- train: flags
    (["train", "--config", PAPER, "--run-dir", "{tmp}/r", "--seed", "-1", *R], 2, "--seed: -1 is not allowed"),
    (["train", "--config", PAPER, "--run-dir", "{tmp}/r", "--seed", "x", *R], 2, "'x' is not an integer"),
    (["train", "--config", PAPER, "--run-dir", "{tmp}/r", "--budget", "huge", *R], 2, "--budget 'huge' is not allowed"),
    (["train", "--config", PAPER, "--run-dir", "{tmp}/r", "--budget", "-1", *R], 2, "--budget '-1' is not allowed"),
    (["train", "--config", PAPER, "--run-dir", "{tmp}/r", "--budget", "nan", *R], 2, "--budget 'nan' is not allowed"),
    (["train", "--config", PAPER, "--run-dir", "{tmp}/r", "--n-envs", "0", *R], 2, "--n-envs: 0 is not allowed"),
    (["train", *R], 2, "give --config CONFIG.toml and --run-dir"),
    (["train", "--config", PAPER, "--run-dir", "{tmp}/file.txt", *R], 2, "is a file, not a folder"),
    (["train", "--resume", "{tmp}/run", "--config", PAPER, *R], 2, "drop --config"),
    (["train", "--resume", "{tmp}/no_such_run", *R], 2, "no_such_run' does not exist"),
    (["train", "--resume", "{tmp}/empty", *R], 2, "is not a training run folder"),
    # -- evaluate
    (["evaluate", "--policy", "scripted", "--random-subgoals", "-1", "--out", "{tmp}/e"], 2, "random-subgoals"),
    (["evaluate", "--policy", "scripted", "--seed", "-1", "--out", "{tmp}/e"], 2, "seed"),
    (["evaluate", "--policy", "scripted", "--out", "{tmp}/file.txt"], 2, "is an existing file"),
    (["evaluate", "--policy", "scripted", "--trials", "0", "--out", "{tmp}/e"], 2, "trials"),
    (["evaluate", "--policy", "scripted", "--trials", "-3", "--out", "{tmp}/e"], 2, "trials"),
    (["evaluate", "--policy", "scripted", "--workers", "0", "--out", "{tmp}/e"], 2, "workers"),
    (["evaluate", "--policy", "scripted", "--max-episode-steps", "0", "--out", "{tmp}/e"], 2, "max-episode-steps"),
    (["evaluate", "--policy", "{tmp}/missing.zip", "--out", "{tmp}/e"], 2, "missing.zip' does not exist"),
    (["evaluate", "--policy", "{tmp}/notzip.zip", "--out", "{tmp}/e"], 2, "could not be loaded as an SB3 policy"),
    (["evaluate", "--policy", "{tmp}/nan_policy.zip", "--out", "{tmp}/e"], 2, "holds non-finite weights (action_net"),
    (["evaluate", "--policy", "{tmp}/badcard/curriculum.zip", "--out", "{tmp}/e"], 2, "is not valid JSON"),
    (["evaluate", "--policy", "scripted", "--dynamics", "warp", "--out", "{tmp}/e"], 2, "'warp'"),
    (
        ["evaluate", "--policy", "scripted", "--aircraft", "sopwith", "--out", "{tmp}/e"],
        2,
        "unknown aircraft 'sopwith'",
    ),
    (["evaluate", "--policy", "scripted", "--obs-mode", "sonar", "--out", "{tmp}/e"], 2, "'sonar'"),
    (["evaluate", "--policy", "scripted", "--scenarios", "scenario9", "--out", "{tmp}/e"], 2, "unknown scenario"),
    (
        ["evaluate", "--policy", "shipped", "--obs-mode", "paper", "--scenarios", "scenario1/a", "--out", "{tmp}/e"],
        2,
        "evaluate with the obs_mode it was trained with (--obs-mode ",  # the shipped card's mode
    ),
    (
        [
            "evaluate",
            "--policy",
            "scripted",
            "--scenarios",
            "scenario1/a",
            "--random-subgoals",
            "2",
            "--out",
            "{tmp}/e",
        ],
        2,
        "--random-subgoals 2 sets the subgoal counts of random missions, and none is asked for",
    ),
    (
        ["evaluate", "--policy", "scripted", "--scenarios-file", "{tmp}/words.toml", "--out", "{tmp}/e"],
        2,
        "north_m = 'far' is not a finite number",
    ),
    (
        ["evaluate", "--policy", "scripted", "--scenarios-file", "{tmp}/outside.toml", "--out", "{tmp}/e"],
        2,
        "lies outside the world box",
    ),
    (
        ["evaluate", "--policy", "scripted", "--scenarios-file", "{tmp}/case_key.toml", "--out", "{tmp}/e"],
        2,
        "unknown key(s) ['radius_m'] in [s.cases.a]",
    ),
    (
        ["evaluate", "--policy", "scripted", "--aircraft", "{tmp}/bad_cd0.toml", "--out", "{tmp}/e"],
        2,
        "pointmass.cd0=-0.02 must be >= 0",
    ),
    (
        ["evaluate", "--policy", "scripted", "--aircraft", "{tmp}/bad_gyros.toml", "--dynamics", "jsbsim"]
        + ["--scenarios", "scenario1", "--trials", "1", "--out", "{tmp}/e"],
        2,
        "jsbsim.rate_gyros='gyro' is not known; use one of ['body', 'air']",
    ),
    # -- missions
    (["missions", "--scenarios-file", "{tmp}/scenario_key.toml"], 2, "unknown key(s) ['descriptio'] in [s]"),
    (["missions", "--scenarios-file", "{tmp}/reserved.toml"], 2, "scenario name 'random' is reserved for random"),
    (["missions", "--scenarios-file", "{tmp}/slash_scenario.toml"], 2, "scenario name 's/1' has a '/'"),
    (["missions", "--scenarios-file", "{tmp}/slash_case.toml"], 2, "case name s.cases.'a/b' has a '/'"),
    (["missions", "--preset", "paper", "--subgoals", "40"], 2, "could not draw a random mission of 40 subgoals (legs"),
    (["missions", "--n", "-1"], 2, "--n: -1 is not allowed"),
    (["missions", "--max-rows", "-1"], 2, "--max-rows: -1 is not allowed"),
    (["missions", "--seed", "-1"], 2, "--seed: -1 is not allowed"),
    (["missions", "--plot", "{tmp}/file.txt/top.png"], 2, "'{tmp}/file.txt' is a file, not a folder"),
    (["missions", "--plot", "{tmp}/empty"], 2, "is a folder; give the image file to write"),
    # -- robustness (each would otherwise fly for minutes before failing, or not fail at all)
    (["robustness", "--workers", "0"], 2, "--workers: 0 is not allowed"),
    (["robustness", "--trials", "0"], 2, "--trials: 0 is not allowed"),
    (["robustness", "--jsbsim-trials", "0"], 2, "--jsbsim-trials: 0 is not allowed"),
    (["robustness", "--seed", "-1"], 2, "--seed: -1 is not allowed"),
    (["robustness", "--out", "{tmp}/file.txt"], 2, "is an existing file"),
    (["robustness", "--wind-speeds", "500", "--out", "{tmp}/rob"], 2, "wind_mps=500.0 is above 100 m/s"),
    # -- fly
    (["fly", "--out", "{tmp}/f"], 2, "no waypoints given"),
    (["fly", "--goal", "1,2", "--out", "{tmp}/f"], 2, "'1,2' has 2 values"),
    (["fly", "--goal", "nan,0,5000", "--out", "{tmp}/f"], 2, "N 'nan' is not a finite number"),
    (["fly", "--goal", "999999999,0,5000", "--out", "{tmp}/f"], 2, "north_m 999999999 is above the limit"),
    (["fly", "--latlon", "95,0,5000", "--out", "{tmp}/f"], 2, "latitude 95 is outside the allowed -90..90 deg"),
    (["fly", "--goal", "55000,0,5000", "--ref-lat", "95", "--out", "{tmp}/f"], 2, "--ref-lat 95.0 is outside"),
    (["fly", "--goal", "55000,0,5000", "--seed", "-1", "--out", "{tmp}/f"], 2, "--seed: -1 is not allowed"),
    (["fly", "--goal", "55000,0,5000", "--out", "{tmp}/file.txt"], 2, "is an existing file"),
    (["fly", "--goal", "55000,0,5000", "--trials", "0", "--out", "{tmp}/f"], 2, "--trials 0 must be an integer >= 1"),
    (
        ["fly", "--goal", "55000,0,5000", "--script", "{tmp}/script_key.toml", "--out", "{tmp}/f"],
        2,
        "unknown key(s) ['teleport']",
    ),
    (["fly", "--waypoints", "{tmp}/file.txt", "--out", "{tmp}/f"], 2, "must end in .toml or .csv"),
    # -- sweep, finetune-gap
    (["sweep", "status"], 2, "needs the sweep folder"),
    (["sweep", "status", "{tmp}/empty"], 2, "is not a sweep folder (no sweep.json)"),
    (["sweep", "{tmp}/missing.toml", "--dry-run"], 2, "missing.toml' does not exist"),
    (["sweep", "{tmp}/sweep_axes.toml", "--dry-run"], 2, "axes = 5 must be a table"),
    (["sweep", "{tmp}/sweep_seed.toml", "--dry-run"], 2, "axis seed = [-1] must list integers >= 0"),
    (["sweep", "{tmp}/sweep_scenario.toml", "--dry-run"], 2, "evaluation 'e': unknown scenario 'scenario9'"),
    (["finetune-gap", "--init", "{tmp}/missing.zip", "--out", "{tmp}/fg"], 2, "is not a policy file"),
    (["finetune-gap", "--init", "shipped", "--out", "{tmp}/fg", "--chunks", "-1"], 2, "--chunks: -1 is not allowed"),
    # -- report
    (["report", "{tmp}/results", "--out", "{tmp}/rep", "--dpi", "0"], 2, "--dpi: 0 is not allowed"),
    (["report", "{tmp}/no_such_results", "--out", "{tmp}/rep"], 2, "does not exist"),
    (["report", "{tmp}/empty", "--out", "{tmp}/rep"], 2, "no trials.parquet or trials.csv"),
    (["report", "{tmp}/results", "--out", "{tmp}/file.txt"], 2, "is an existing file"),
    # -- export-acmi
    (["export-acmi", "{tmp}/results", "--out", "{tmp}/x.acmi", "--ref-lat", "95"], 2, "--ref-lat: 95 is not allowed"),
    (["export-acmi", "{tmp}/results", "--out", "{tmp}/x.acmi", "--ref-lon", "nan"], 2, "--ref-lon: nan is not allowed"),
    (["export-acmi", "{tmp}/results", "--out", "{tmp}/x.acmi", "--trial", "-1"], 2, "--trial: -1 is not allowed"),
    (["export-acmi", "{tmp}/no_such_results", "--out", "{tmp}/x.acmi"], 2, "does not exist"),
    (["export-acmi", "{tmp}/empty", "--out", "{tmp}/x.acmi"], 2, "no trajectories.parquet"),
    (["export-acmi", "{tmp}/results", "--out", "{tmp}/empty"], 2, "is a folder; give the .acmi file"),
    # -- bench, compare, demo, reproduce, calibrate
    (["bench", "env", "--sizes", "0"], 2, "--sizes: 0 is not allowed"),
    (["bench", "env", "--seconds", "-1"], 2, "--seconds: -1 is not allowed"),
    (["bench", "everything"], 2, "invalid choice: 'everything'"),
    (["bench", "learn", "--components"], 2, "--components belongs to `bench train`, not `bench learn`"),
    (["compare", "--trials", "0"], 2, "--trials: 0 is not allowed"),
    (["compare", "--out", "{tmp}/file.txt"], 2, "is an existing file"),
    (["demo", "--seed", "-1"], 2, "--seed: -1 is not allowed"),
    (["demo", "--jsbsim-trials", "-2"], 2, "--jsbsim-trials: -2 is not allowed"),
    (["reproduce", "--seeds", "0"], 2, "--seeds: 0 is not allowed"),
    (["calibrate", "--aircraft", "sopwith"], 2, "unknown aircraft 'sopwith'"),
    (["bench", "learn", "--out", "{tmp}/file.txt"], 2, "--out '{tmp}/file.txt' is a file, not a folder"),
    (["bench", "learn", "--out", "{tmp}/badcard"], 2, "is not empty; `bench learn` times a new run"),
    (["calibrate", "--write-twin"], 2, "--write-twin writes the lagged twin that --twin fits; add --twin"),
    (
        ["evaluate", "--policy", "scripted", "--twin", "lagged", "--aircraft", "c172p"]
        + ["--scenarios", "scenario1/a", "--trials", "1", "--out", "{tmp}/e"],
        2,
        "run `uav-harness calibrate --aircraft c172p --twin --write-twin`",
    ),
    (["calibrate", "--json", "{tmp}/empty"], 2, "is a folder; give the JSON file to write"),
    # -- files of the wrong kind: a binary file as TOML or CSV, a folder as a file, an empty scenarios file
    (["train", "--config", "{tmp}/binary.toml", "--run-dir", "{tmp}/r", *R], 2, "binary.toml' is not UTF-8 text"),
    (["fly", "--waypoints", "{tmp}/binary.csv", "--out", "{tmp}/f"], 2, "binary.csv' is not UTF-8 text"),
    (
        ["evaluate", "--policy", "scripted", "--scenarios-file", "{tmp}/empty", "--out", "{tmp}/e"],
        2,
        "config file '{tmp}/empty' is a folder, not a file",
    ),
    (["missions", "--scenarios-file", "{tmp}/empty.toml"], 2, "empty.toml' defines no scenarios"),
    (["missions", "--scenarios-file", "{tmp}/no_cases.toml"], 2, "s.cases has no cases"),
    (["missions", "--plot", "{tmp}/top.txt"], 2, "image format 'txt' is not supported"),
    # -- train --init / finetune-gap --init: a file that is not a policy, a malformed card
    (
        ["train", "--config", PAPER, "--run-dir", "{tmp}/r_init", "--init", "{tmp}/paper.toml", "--n-envs", "128", *R],
        2,
        "paper.toml' could not be loaded as an SB3 policy",
    ),
    (
        ["train", "--config", PAPER, "--run-dir", "{tmp}/r_card", "--init", "{tmp}/badcard/curriculum.zip", *R],
        2,
        "curriculum.card.json' is not valid JSON",
    ),
    # -- report / export-acmi: a malformed table is one line; a --run folder that does not exist
    (["report", "{tmp}/bad_trials", "--out", "{tmp}/rep"], 2, "malformed trials table: missing columns: ['scenario'"),
    (
        ["export-acmi", "{tmp}/bad_missions", "--out", "{tmp}/x.acmi"],
        2,
        "malformed missions table: missing columns: ['scenario'",
    ),
    (["report", "{tmp}/results", "--out", "{tmp}/rep", "--run", "{tmp}/no_such_run"], 2, "no_such_run' does not exist"),
    # -- sweep: flags, a stage no cell has, negative subgoal counts
    (["sweep", "{tmp}/sweep_stage.toml", "--dry-run"], 2, "evaluation 'e': stage 'stage9' is no stage of any cell"),
    (["sweep", "{tmp}/sweep_subgoals.toml", "--dry-run"], 2, "evaluation 'e': random_subgoals=[-1]"),
    (["sweep", "{tmp}/sweep_ok.toml", "--num-cpus", "0", "--dry-run"], 2, "--num-cpus: 0 is not allowed"),
    (["sweep", "{tmp}/sweep_ok.toml", "--max-parallel", "0", "--dry-run"], 2, "--max-parallel: 0 is not allowed"),
    (["sweep", "{tmp}/sweep_ok.toml", "--trials", "0", "--dry-run"], 2, "--trials: 0 is not allowed"),
    (["sweep", "{tmp}/sweep_ok.toml", "--out", "{tmp}/file.txt", "--dry-run"], 2, "is an existing file"),
    # -- missions --config without --stage (it would be ignored), an empty --label, fly's time-limit numbers
    (
        ["missions", "--config", PAPER],
        2,
        "only chooses the training config --stage draws from; add --stage NAME, NAME one of ['stage1', 'stage2_step1'",
    ),
    (["missions", "--config", PAPER, "--preset", "hard"], 2, "add --stage NAME, NAME one of ['stage1'"),
    (
        ["evaluate", "--policy", "scripted", "--label", "", "--scenarios", "scenario1/a", "--trials", "1"]
        + ["--max-episode-steps", "30", "--out", "{tmp}/e_label"],
        2,
        "argument --label: '' is not allowed: the policy label must be a non-empty name",
    ),
    (
        ["robustness", "--policy", "scripted", "--label", "", *ROB_SMALL, "--out", "{tmp}/rob_label"],
        2,
        "argument --label: '' is not allowed: the policy label must be a non-empty name",
    ),
    (
        ["robustness", "--policy", "scripted", "--label", *ROB_SMALL, "--out", "{tmp}/rob_nolabel"],
        2,
        "--label is given without a value; give one label per --policy (1 here) or drop --label",
    ),
    (
        ["fly", "--policy", "scripted", "--goal", "55000,0,5000", "--max-time-s", "30", "--out", "{tmp}/f"],
        2,
        "that takes 58.4 s > --max-time-s 30; raise --max-time-s (allowed range: >= 58.4 s)",
    ),
    # -- leftovers of the fuzzing run: implausible values, flags that did nothing, messages that could point better
    # (each refused before any flying; were it not, EV_SMALL / --n 3 / ROB_SMALL keep the run to seconds)
    (
        ["evaluate", "--policy", "scripted", "--aircraft", "{tmp}/thrust.toml", *EV_SMALL],
        2,
        "commands.thrust_max_n=1e+30 N is 1.28e+25 times the empty weight (78422 N of pointmass.mass_empty_kg=7996.8)"
        "; a thrust-to-weight ratio of at most 3 is plausible: give the thrust in newtons, at most 235265 N",
    ),
    (
        ["evaluate", "--policy", "scripted", "--aircraft", "{tmp}/substep.toml", *EV_SMALL],
        2,
        "aircraft 'f16' [pointmass]: substep_s=5.0 is not allowed: the integrator substep must be in (0, 1] s, at "
        "most the agent step agent_dt_s=1 s (a longer one would run as one 1 s step); set substep_s <= 1 there",
    ),
    (
        ["missions", "--config", "{tmp}/substep_options.toml", "--stage", "stage1", "--n", "3"],
        2,
        "[env] backend_options: substep_s=2.0 is not allowed: the integrator substep must be in (0, 1] s",
    ),
    (
        ["missions", "--config", "{tmp}/band.toml", "--stage", "s", "--n", "3"],
        2,
        "stage 's': altitude_band_m=[5000.0, 40000.0] leaves the world box's altitudes [0, 30000] m "
        "(world.altitude_min_m, altitude_max_m): its goals would lie outside the box; keep the band inside, "
        "e.g. [5000, 30000]",
    ),
    (
        ["missions", "--config", "{tmp}/slash_name.toml", "--stage", "stage1", "--n", "3"],
        2,
        "config name 'runs/x' is not allowed: it names the run's policies (cards, tables) and may become a folder "
        "name, so it must be non-empty, without '/' or '\\' and not start with '.'; set e.g. name = 'runs_x'",
    ),
    (
        ["missions", "--config", "{tmp}/backslash_name.toml", "--stage", "stage1", "--n", "3"],
        2,
        "config name 'a\\\\b' is not allowed",
    ),
    (["missions", "--config", "{tmp}/dot_name.toml", "--stage", "stage1", "--n", "3"], 2, "config name '.x' is not"),
    (
        ["missions", "--config", "{tmp}/slash_stage.toml", "--stage", "a/b", "--n", "3"],
        2,
        "stage name 'a/b' is not allowed: it becomes the file name policies/<stage>.zip of a run",
    ),
    (
        ["missions", "--n", "5"],
        2,
        "--n 5: this flag sets how missions are drawn, and none is drawn; add --stage NAME (missions of a training "
        "stage) or --preset NAME (random missions of curriculum/random_missions.toml), or drop it",
    ),
    (["missions", "--seed", "3", "--subgoals", "1", "2"], 2, "--seed 3 --subgoals 1 2: these flags set how missions"),
    (["missions", "--subgoals"], 2, "--subgoals: this flag sets how missions are drawn, and none is drawn"),
    (
        ["missions", "--stage", "stage1", "--subgoals", "2"],
        2,
        "--subgoals 2 sets the subgoal counts of --preset, and --stage draws its stage's own goal counts",
    ),
    (
        ["evaluate", "--policy", "{tmp}/badfield/curriculum.zip", *EV_SMALL],
        2,
        "policy card '{tmp}/badfield/curriculum.card.json': obs_mode='sonar' is not allowed; use one of ['paper'",
    ),
    (
        ["evaluate", "--policy", "{tmp}/badaircraft/curriculum.zip", *EV_SMALL],
        2,
        "policy card '{tmp}/badaircraft/curriculum.card.json': aircraft='sopwith', the policy's default airframe, "
        "does not load (unknown aircraft 'sopwith'; available: ['c172p', 'f16']",
    ),
    (
        ["fly", "--policy", "{tmp}/badaircraft/curriculum.zip", "--goal", "30000,0,5000", "--out", "{tmp}/f"],
        2,
        "policy card '{tmp}/badaircraft/curriculum.card.json': aircraft='sopwith', the policy's default airframe, "
        "does not load",
    ),
    (
        ["missions", "--bogus", "1"],
        2,
        "uav-harness missions: error: unrecognized arguments: --bogus 1 (see `uav-harness missions --help`)",
    ),
    (["--bogus", "missions"], 2, "uav-harness: error: unrecognized arguments: --bogus (see `uav-harness --help`)"),
    (
        ["robustness", "--policy", "shipped", "{tmp}/other/curriculum.zip", *ROB_SMALL, "--out", "{tmp}/rob_same"],
        2,
        "robustness: policies ['shipped', '{tmp}/other/curriculum.zip'] share the name(s) ['curriculum'] (folders "
        "['shipped', 'curriculum'], names in the tables ['curriculum', 'curriculum']), which would merge their "
        "results; give one distinct --label per --policy, e.g. --label shipped-0 curriculum-1",
    ),
]


@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    """The fixture files the rows name: bad configs, bad policies, folders that are not what a command needs."""
    d = tmp_path_factory.mktemp("bad_inputs")
    (d / "file.txt").write_text("not a folder\n")
    (d / "empty").mkdir()
    shutil.copy(PAPER, d / "paper.toml")
    (d / "syntax.toml").write_text('name = "x"\nn_envs = = 3\n')
    (d / "unknown_key.toml").write_text('extends = "paper.toml"\nn_env = 8\n')
    (d / "wrong_type.toml").write_text('extends = "paper.toml"\nn_envs = "many"\n')
    (d / "bad_env.toml").write_text('extends = "paper.toml"\n[env]\nobs_mode = "sonar"\n')
    (d / "bad_extends.toml").write_text('extends = "nope.toml"\nname = "x"\n')
    (d / "bad_stage.toml").write_text('extends = "paper.toml"\n[[curriculum.stages]]\nname = "s"\nepisodes = 0\n')
    (d / "fuel_scalar.toml").write_text('extends = "paper.toml"\n[env]\nstart_fuel_fraction = 3.0\n')
    (d / "fuel_over.toml").write_text('extends = "paper.toml"\n[env]\ninitial_fuel_kg = 1e9\n')
    (d / "env_not_table.toml").write_text('extends = "paper.toml"\nenv = 5\n')
    (d / "bad_budget.toml").write_text('extends = "paper.toml"\n[budgets]\npaper = -1.0\n')
    (d / "case_key.toml").write_text("[s.cases.a]\ngoals = [[60000.0, 0.0, 5000.0]]\nradius_m = 500.0\n")
    (d / "reserved.toml").write_text("[random.cases.a]\ngoals = [[60000.0, 0.0, 5000.0]]\n")
    (d / "slash_scenario.toml").write_text('["s/1".cases.a]\ngoals = [[60000.0, 0.0, 5000.0]]\n')
    (d / "slash_case.toml").write_text('[s.cases."a/b"]\ngoals = [[60000.0, 0.0, 5000.0]]\n')
    (d / "scenario_key.toml").write_text('[s]\ndescriptio = "x"\n[s.cases.a]\ngoals = [[60000.0, 0.0, 5000.0]]\n')
    (d / "script_key.toml").write_text("[[event]]\nat_s = 5\nteleport = [60000.0, 0.0, 5000.0]\n")
    f16 = (REPO_ROOT / "aircraft" / "f16.toml").read_text()
    assert f16.count("\ncd0 = ") == 1
    (d / "bad_cd0.toml").write_text(f16.replace("\ncd0 = ", "\ncd0 = -0.02 # ", 1))
    assert f16.count('\nrate_gyros = "body"') == 1
    (d / "bad_gyros.toml").write_text(f16.replace('\nrate_gyros = "body"', '\nrate_gyros = "gyro"', 1))
    assert f16.count("\nthrust_max_n = ") == 1 and f16.count("\nsubstep_s = 1.0") == 1
    (d / "thrust.toml").write_text(f16.replace("\nthrust_max_n = ", "\nthrust_max_n = 1e30 # ", 1))
    (d / "substep.toml").write_text(f16.replace("\nsubstep_s = 1.0", "\nsubstep_s = 5.0", 1))
    (d / "substep_options.toml").write_text('extends = "paper.toml"\n[env]\nbackend_options = {substep_s = 2.0}\n')
    (d / "band.toml").write_text(
        'extends = "paper.toml"\n[[curriculum.stages]]\nname = "s"\nepisodes = 10\nn_goals = 2\n'
        "altitude_band_m = [5000.0, 40000.0]\n"
    )
    (d / "slash_name.toml").write_text('extends = "paper.toml"\nname = "runs/x"\n')
    (d / "backslash_name.toml").write_text('extends = "paper.toml"\nname = "a\\\\b"\n')
    (d / "dot_name.toml").write_text('extends = "paper.toml"\nname = ".x"\n')
    (d / "slash_stage.toml").write_text('extends = "paper.toml"\n[[curriculum.stages]]\nname = "a/b"\nepisodes = 10\n')
    sweep = f'name = "x"\nbase = "{PAPER}"\n'
    (d / "sweep_axes.toml").write_text(sweep + "axes = 5\n")
    (d / "sweep_seed.toml").write_text(sweep + "[axes]\nseed = [-1]\n")
    evaluation = '[[evaluations]]\nname = "e"\nscenarios = ["scenario9"]\n'
    (d / "sweep_scenario.toml").write_text(sweep + "[axes]\nseed = [0]\n" + evaluation)
    (d / "words.toml").write_text('[s.cases.a]\ngoals = [["far", 0.0, 5000.0]]\n')
    (d / "outside.toml").write_text("[s.cases.a]\ngoals = [[60000.0, 0.0, 5000.0], [60000.0, 0.0, 99000.0]]\n")
    (d / "notzip.zip").write_text("this is not a zip file\n")
    from harness.algos import export_policy, load_policy

    diverged = load_policy(REPO_ROOT / "harness" / "data" / "policies" / "curriculum.zip")
    with torch.no_grad():
        diverged.action_net.weight[0, 0] = float("nan")
    export_policy(diverged, d / "nan_policy.zip")
    (d / "badcard").mkdir()
    shipped = REPO_ROOT / "harness" / "data" / "policies" / "curriculum.zip"
    shutil.copy(shipped, d / "badcard" / "curriculum.zip")
    (d / "badcard" / "curriculum.card.json").write_text('{"obs_mode": "full",')
    for folder, field in (("badfield", {"obs_mode": "sonar"}), ("badaircraft", {"aircraft": "sopwith"})):
        (d / folder).mkdir()
        shutil.copy(shipped, d / folder / "curriculum.zip")
        card = json.loads(shipped.with_suffix(".card.json").read_text())
        (d / folder / "curriculum.card.json").write_text(json.dumps({**card, **field}))
    (d / "other").mkdir()  # another policy file named like the shipped one, no card
    shutil.copy(shipped, d / "other" / "curriculum.zip")
    (d / "run").mkdir()
    (d / "binary.toml").write_bytes(b"PK\x03\x04\x80\xff\xfe not text")
    (d / "binary.csv").write_bytes(b"\xff\xfe\x00n\x00o\x00r\x00t\x00h")
    (d / "empty.toml").write_text("")
    (d / "no_cases.toml").write_text("[s.cases]\n")
    (d / "sweep_ok.toml").write_text(sweep + "[axes]\nseed = [0]\n")
    (d / "sweep_stage.toml").write_text(
        sweep + '[axes]\nseed = [0]\n[[evaluations]]\nname = "e"\nscenarios = ["scenario1"]\nstages = ["stage9"]\n'
    )
    (d / "sweep_subgoals.toml").write_text(
        sweep + '[axes]\nseed = [0]\n[[evaluations]]\nname = "e"\nrandom_missions = ["paper"]\nrandom_subgoals = [-1]\n'
    )
    # a tiny real results folder (scripted pilot, 1 trial of one case), for report/export-acmi rows
    assert (
        cli.main(
            [
                "evaluate",
                "--policy",
                "scripted",
                "--scenarios",
                "scenario1/a",
                "--trials",
                "1",
                "--max-episode-steps",
                "30",
                "--out",
                str(d / "results"),
            ]
        )
        == 0
    )
    (d / "bad_trials").mkdir()
    (d / "bad_trials" / "trials.csv").write_text("a,b\n1,2\n")
    (d / "bad_missions").mkdir()
    shutil.copy(d / "results" / "trajectories.parquet", d / "bad_missions" / "trajectories.parquet")
    (d / "bad_missions" / "missions.csv").write_text("a,b\n1,2\n")
    return d


def _argv(row: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in row]


def test_the_table_is_large_enough():
    assert len(ROWS) >= 30
    assert len({tuple(r[0]) for r in ROWS}) == len(ROWS), "one row per bad input"


@pytest.mark.parametrize("argv,code,phrase", ROWS, ids=[" ".join(r[0])[:60] for r in ROWS])
def test_bad_input_is_one_line_without_traceback(tmp, capsys, argv, code, phrase):
    rc = cli.main(_argv(argv, tmp))
    err = capsys.readouterr().err
    assert rc == code, err
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1, err
    assert err.splitlines()[-1] == errors[0], f"the error must be one line, the last one:\n{err}"
    assert errors[0].startswith("uav-harness"), errors[0]
    assert phrase.replace("{tmp}", str(tmp)) in errors[0], errors[0]


def test_unexpected_exceptions_are_one_line_and_debug_shows_the_traceback(monkeypatch, capsys):
    import harness.commands.bench as bench

    def broken(args):
        raise RuntimeError("disk on fire\nsecond line")

    monkeypatch.setattr(bench, "run", broken)
    assert cli.main(["bench", "env"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (
        "uav-harness bench: error: RuntimeError: disk on fire second line (rerun with --debug for the traceback)"
    )
    with pytest.raises(RuntimeError, match="disk on fire"):
        cli.main(["--debug", "bench", "env"])
    with pytest.raises(ConfigError, match="does not exist"):
        cli.main(["--debug", "train", "--config", "no_such.toml", "--run-dir", "r"])


def test_the_console_script_prints_no_traceback(tmp):
    exe = Path(sys.executable).with_name("uav-harness")
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "harness.cli"]
    proc = subprocess.run(
        [*cmd, "evaluate", "--policy", str(tmp / "notzip.zip"), "--out", str(tmp / "e")],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert "could not be loaded as an SB3 policy" in proc.stderr


@pytest.mark.parametrize(
    "init,phrase",
    [
        ("{tmp}/missing.zip", "is not a policy file"),
        ("{tmp}/notzip.zip", "could not be loaded as an SB3 policy"),
        ("{tmp}/paper.toml", "could not be loaded as an SB3 policy"),
        ("{tmp}/badcard/curriculum.zip", "curriculum.card.json' is not valid JSON"),
    ],
)
def test_train_with_a_bad_init_leaves_no_run_folder(tmp, capsys, init, phrase):
    init = init.replace("{tmp}", str(tmp))
    run_dir = tmp / f"r_init_{Path(init).parent.name}_{Path(init).stem}"
    argv = ["train", "--config", PAPER, "--run-dir", str(run_dir), "--init", init, "--n-envs", "128", *R]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert phrase in err[-1] and ": error: " in err[-1], err
    assert not run_dir.exists(), "the init policy is checked before the run folder is made"


def test_default_configs_resolve_outside_the_checkout(tmp, tmp_path, monkeypatch, capsys):
    """``missions --config`` and ``finetune-gap --config`` default to ``curriculum/...``: the data folder's."""
    from harness.config import data_dir, data_file

    monkeypatch.chdir(tmp_path)
    assert not Path("curriculum").exists()
    assert cli.main(["missions", "--stage", "stage1", "--n", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_missions"] == 3
    assert data_file("curriculum/finetune_full.toml") == data_dir("curriculum") / "finetune_full.toml"
    # finetune-gap gets past its default config and refuses the bad --init before making --out
    assert cli.main(["finetune-gap", "--init", str(tmp / "notzip.zip"), "--out", "fg"]) == 2
    assert "could not be loaded as an SB3 policy" in capsys.readouterr().err.splitlines()[-1]
    assert not Path("fg").exists()
    # a path that is there is taken as given; a missing one is left for the loader's "does not exist"
    (tmp_path / "curriculum").mkdir()
    (tmp_path / "curriculum" / "finetune_full.toml").write_text("")
    assert data_file("curriculum/finetune_full.toml") == Path("curriculum/finetune_full.toml")
    assert data_file("curriculum/no_such.toml") == Path("curriculum/no_such.toml")
    # $UAV_HARNESS_DATA comes first, as for aircraft/ and curriculum/ data
    (tmp_path / "data" / "curriculum").mkdir(parents=True)
    shutil.copy(PAPER, tmp_path / "data" / "curriculum" / "paper.toml")
    monkeypatch.setenv("UAV_HARNESS_DATA", str(tmp_path / "data"))
    monkeypatch.chdir(tmp)
    assert data_file("curriculum/paper.toml") == tmp_path / "data" / "curriculum" / "paper.toml"


def test_fly_time_limit_it_names_is_enough():
    """The "allowed range" of an unreachable mission is a limit that passes the same check."""
    from harness.envs.missions import StartState
    from harness.fly import check_reachable, parse_goal

    goals = [parse_goal("55000,0,5000")]
    with pytest.raises(ConfigError, match=r"takes 58\.4 s .*allowed range: >= 58\.4 s"):
        check_reachable(StartState(), goals, [], 600.0, 30.0)
    check_reachable(StartState(), goals, [], 600.0, 58.4)


# -- bad input through the Python API (no argv): the same one-line ConfigError -------------------------------


def _vec_step(actions):
    from harness.envs.vec_env import UAVGoalVecEnv

    env = UAVGoalVecEnv(3, seed=0)
    env.reset()
    env.step(np.asarray(actions))


def _env_with(mission):
    from harness.envs import UAVGoalEnv

    UAVGoalEnv(mission=mission)  # no reset: the check happens at construction


def _vec_with(mission):
    from harness.envs.vec_env import UAVGoalVecEnv

    UAVGoalVecEnv(2, mission=mission)


def _mission_goal_outside():
    from harness.envs.missions import Mission

    return Mission(((60_000.0, 0.0, 5_000.0), (60_000.0, 0.0, 45_000.0)))


API_ROWS = [
    ("float actions", lambda: _vec_step([1.5, 2.0, 3.0]), "dtype float64"),
    ("NaN actions", lambda: _vec_step([np.nan, 2.0, 3.0]), "dtype float64"),
    ("bool actions", lambda: _vec_step([True, False, True]), "dtype bool"),
    ("too few actions", lambda: _vec_step([1, 2]), "2 values"),
    ("out-of-range action", lambda: _vec_step([1, 2, 27]), "not in Discrete(27)"),
    ("non-numeric waypoint", lambda: _vec_with([["north", 0.0, 5000.0]]), "north_m = 'north' is not a finite number"),
    ("NaN waypoint", lambda: _vec_with([[60_000.0, np.nan, 5000.0]]), "east_m = nan is not a finite number"),
    ("two-value waypoint", lambda: _vec_with([[60_000.0, 0.0]]), "is not three numbers"),
    ("goal outside the box (VecEnv)", lambda: _vec_with(_mission_goal_outside()), "lies outside the world box"),
    ("goal outside the box (single env)", lambda: _env_with(_mission_goal_outside()), "lies outside the world box"),
]


@pytest.mark.parametrize("what,call,phrase", API_ROWS, ids=[r[0] for r in API_ROWS])
def test_bad_api_input_is_a_config_error(what, call, phrase):
    with pytest.raises(ConfigError) as e:
        call()
    assert phrase in str(e.value) and "\n" not in str(e.value)


def test_malformed_card_json_names_the_file(tmp_path):
    from harness.policies import _read_card

    (tmp_path / "p.card.json").write_text("[1, 2]")
    with pytest.raises(ConfigError, match="holds a JSON list"):
        _read_card(tmp_path / "p.zip")
    (tmp_path / "p.card.json").write_text(json.dumps({"obs_mode": "full"}))
    assert _read_card(tmp_path / "p.zip") == {"obs_mode": "full"}
