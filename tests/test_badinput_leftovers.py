"""Leftovers of the fuzzing run: output folders reused without a word, settings that did nothing, names
that point better. The one-line rows live in ``tests/test_cli_errors.py``; these need a guard or a look at
the folder afterwards.

Nothing here flies, trains or benchmarks: where a command would start real work if its check were
reverted, the work is monkeypatched to raise at once (``_never``), so the test fails in milliseconds.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from harness import cli
from harness.config import REPO_ROOT

PAPER = REPO_ROOT / "curriculum" / "paper.toml"
FIXTURE = REPO_ROOT / "tests" / "fixtures" / "results_pointmass"  # an evaluation folder (trials.parquet, meta.json)


def _never(what: str):
    """A stand-in for real work that fails the test at once, should a refusal no longer happen first."""

    def fail(*args, **kwargs):
        raise AssertionError(f"{what} started: the check before it is gone")

    return fail


def _error(capsys, argv: list[str]) -> str:
    """Run ``uav-harness ARGV``; assert exit 2 and one error line (the last), no traceback; return it."""
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1 and err.splitlines()[-1] == errors[0], err
    assert errors[0].startswith(f"uav-harness {argv[0]}: error: "), errors[0]
    return errors[0]


def _evaluation(tmp_path: Path) -> Path:
    out = tmp_path / "evaluated"
    shutil.copytree(FIXTURE, out)
    meta = {"policy": "scripted", "backend": "pointmass", "created_utc": "2026-01-02T03:04:05+00:00"}
    (out / "meta.json").write_text(json.dumps(meta))
    return out


def _training_run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.resolved.toml").write_text('name = "x"\n')  # what marks a training run folder
    return run


def _files(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}


# ----------------------------------------------------------------------------- 1. output folders
@pytest.fixture
def no_flying(monkeypatch):
    """``evaluate_policy_to`` stopping the command with a one-line error at once: nothing is flown or written."""
    from harness import evaluate
    from harness.config import ConfigError

    def stop(*args, **kwargs):
        raise ConfigError("(test) stopped where the evaluation would fly")

    monkeypatch.setattr(evaluate, "evaluate_policy_to", stop)


def test_evaluate_onto_an_earlier_evaluation_says_it_replaces_it(tmp_path, capsys, no_flying):
    out = _evaluation(tmp_path)
    assert cli.main(["evaluate", "--policy", "scripted", "--scenarios", "scenario1/a", "--out", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"uav-harness evaluate: warning: --out '{out}' holds an earlier evaluation (policy 'scripted' on pointmass, "
        f"made 2026-01-02T03:04:05+00:00); this evaluation replaces its results (give another --out to keep them)",
        "uav-harness evaluate: error: (test) stopped where the evaluation would fly",
    ], "one warning line, before the evaluation starts"


def test_evaluate_into_a_new_folder_warns_nothing(tmp_path, capsys, no_flying):
    assert cli.main(["evaluate", "--policy", "scripted", "--out", str(tmp_path / "new")]) == 2
    assert "warning" not in capsys.readouterr().err


def test_evaluate_into_a_training_run_is_refused(tmp_path, capsys, no_flying):
    out = _training_run(tmp_path)
    before = _files(out)
    line = _error(capsys, ["evaluate", "--policy", "scripted", "--out", str(out)])
    assert line == (
        f"uav-harness evaluate: error: --out '{out}' holds a training run (config.resolved.toml); "
        f"`uav-harness evaluate` would mix its files into it; give another --out, e.g. results/NAME"
    )
    assert _files(out) == before, "nothing written into the run folder"


@pytest.mark.parametrize("kind", ["evaluation", "training run"])
def test_fly_into_an_evaluation_or_a_run_folder_is_refused(tmp_path, capsys, monkeypatch, kind):
    import harness.fly

    monkeypatch.setattr(harness.fly, "fly", _never("fly"))
    out = _evaluation(tmp_path) if kind == "evaluation" else _training_run(tmp_path)
    before = _files(out)
    line = _error(capsys, ["fly", "--policy", "scripted", "--goal", "55000,0,5000", "--out", str(out)])
    holds = (
        "an evaluation (trials.parquet and meta.json: policy 'scripted' on pointmass, made 2026-01-02T03:04:05+00:00)"
        if kind == "evaluation"
        else "a training run (config.resolved.toml)"
    )
    assert line == (
        f"uav-harness fly: error: --out '{out}' holds {holds}; `uav-harness fly` would mix its files into it; "
        f"give another --out, e.g. flights/x"
    )
    assert _files(out) == before, "nothing written into the folder"


def test_fly_into_its_own_earlier_folder_is_fine(tmp_path):
    """An earlier flight's folder (trials.csv, summary.json; no meta.json) is neither kind: fly replaces it."""
    from harness.runfolder import is_evaluation, is_training_run

    (tmp_path / "trials.csv").write_text("trial\n0\n")
    (tmp_path / "summary.json").write_text("{}")
    assert not is_evaluation(tmp_path) and not is_training_run(tmp_path)


@pytest.mark.parametrize("kind", ["evaluation", "training run"])
def test_demo_into_a_run_or_evaluation_folder_is_refused(tmp_path, capsys, monkeypatch, kind):
    import harness.evaluate
    import harness.reporting

    monkeypatch.setattr(harness.evaluate, "evaluate_policy_to", _never("the demo's evaluations"))
    monkeypatch.setattr(harness.reporting, "build_report", _never("the demo's report"))
    out = _training_run(tmp_path) if kind == "training run" else _evaluation(tmp_path)
    before = _files(out)
    line = _error(capsys, ["demo", "--trials", "1", "--jsbsim-trials", "0", "--out", str(out)])
    assert f"--out '{out}' holds a" in line and "`uav-harness demo` would mix its files into it" in line, line
    assert line.endswith("give another --out, e.g. reports/demo"), line
    assert _files(out) == before


def test_the_folder_rules_are_the_ones_the_commands_use(tmp_path):
    """One rule each: what ``train --resume`` and ``reproduce`` accept is what fly and demo refuse."""
    from harness.reproduce import result_folders
    from harness.runfolder import is_evaluation, is_training_run

    ev = _evaluation(tmp_path)
    assert is_evaluation(ev) and not is_training_run(ev)
    assert result_folders(tmp_path) == [ev]
    (ev / "meta.json").unlink()
    assert not is_evaluation(ev) and result_folders(tmp_path) == []
    assert is_training_run(_training_run(tmp_path))


# ----------------------------------------------------------------------------- 2. implausible values (API)
def test_thrust_bound_is_a_named_constant_both_aircraft_pass():
    from harness.atmosphere import G0_MPS2
    from harness.config import THRUST_TO_WEIGHT_MAX, available_aircraft, load_aircraft

    assert THRUST_TO_WEIGHT_MAX == 3.0
    for name in available_aircraft():
        ac = load_aircraft(name)
        weight = ac.pointmass.mass_empty_kg * G0_MPS2
        assert max(ac.pointmass.thrust_max_sl_n, ac.commands.thrust_max_n) < THRUST_TO_WEIGHT_MAX * weight


def test_sea_level_thrust_is_bounded_too(tmp_path):
    from harness.config import ConfigError, load_aircraft

    f16 = (REPO_ROOT / "aircraft" / "f16.toml").read_text()
    assert f16.count("\nthrust_max_sl_n = ") == 1
    p = tmp_path / "rocket.toml"
    p.write_text(f16.replace("\nthrust_max_sl_n = ", "\nthrust_max_sl_n = 1e7 # ", 1))
    with pytest.raises(ConfigError, match=r"rocket.toml.*pointmass.thrust_max_sl_n=1e\+07 N is 128 times the empty"):
        load_aircraft(p)


def test_substep_longer_than_the_agent_step_is_refused_at_the_backend():
    from harness.config import ConfigError
    from harness.dynamics import make_backend

    with pytest.raises(ConfigError, match=r"backend option: substep_s=1\.5 is not allowed: .* must be in \(0, 1\] s"):
        make_backend("pointmass", "f16", n=1, substep_s=1.5)
    with pytest.raises(ConfigError, match=r"substep_s=0 is not allowed"):
        make_backend("pointmass", "f16", n=1, substep_s=0)
    assert make_backend("pointmass", "f16", n=1, substep_s=1.0).n_substeps == 1
    assert make_backend("pointmass", "f16", n=1, substep_s=0.25).n_substeps == 4


def test_a_path_like_config_name_stops_train_before_the_run_folder(tmp_path, capsys, monkeypatch):
    from harness.train import Trainer

    monkeypatch.setattr(Trainer, "create", _never("training"))
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(f'extends = "{PAPER.as_posix()}"\nname = "../escape"\n')
    run = tmp_path / "r"
    line = _error(capsys, ["train", "--config", str(cfg), "--run-dir", str(run), "--no-progress"])
    assert "config name '../escape' is not allowed" in line and "set e.g. name = '_escape'" in line, line
    assert not run.exists()


def test_names_in_the_shipped_configs_pass():
    from harness.config import check_plain_name

    for name in ("Our Method", "Goal-Conditioned Only", "full_margin_fpa_t2", "stage2_step1", "polish_economy_15"):
        check_plain_name("config name", name, "it names things")


def test_altitude_band_inside_the_box_passes(tmp_path):
    from harness.train import load_train_config

    cfg = tmp_path / "band.toml"
    cfg.write_text(
        f'extends = "{PAPER.as_posix()}"\n[[curriculum.stages]]\nname = "s"\nepisodes = 10\n'
        "altitude_band_m = [3000.0, 30000.0]\n"
    )
    assert load_train_config(cfg).curriculum.stages[0].altitude_band_m == (3000.0, 30000.0)


def test_cuda_device_without_cuda_warns_once(tmp_path, capsys, monkeypatch):
    import torch

    from harness.train import Trainer, load_train_config

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    cfg = load_train_config(PAPER)
    Trainer(dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, device="cuda")), tmp_path / "r")
    err = capsys.readouterr().err
    assert err.splitlines() == [
        "uav-harness train: warning: algo.device = 'cuda' but this machine has no CUDA device "
        '(torch.cuda.is_available() is False), so the run trains on the CPU; set algo.device = "cpu" '
        '(or "auto") to train there without this warning'
    ], err
    Trainer(cfg, tmp_path / "r")  # the default "cpu": nothing to say
    assert capsys.readouterr().err == ""
    assert not (tmp_path / "r").exists(), "building a Trainer touches no folder"


# ----------------------------------------------------------------------------- 3. flags that did nothing
@pytest.mark.parametrize("what", ["env", "train"])
def test_bench_seed_outside_bench_learn_is_refused(capsys, monkeypatch, what):
    import harness.bench
    import harness.bench_train

    monkeypatch.setattr(harness.bench, "bench_env_pointmass", _never("bench env"))
    monkeypatch.setattr(harness.bench_train, "bench_train", _never("bench train"))
    line = _error(capsys, ["bench", what, "--seed", "3"])
    assert line == (
        f"uav-harness bench: error: --seed 3 belongs to `bench learn` (its training seed), not `bench {what}`, "
        f"which always measures the same seeded workload; drop it"
    )


# ----------------------------------------------------------------------------- 4. messages that point better
def test_card_with_a_bad_net_arch_names_the_card(tmp_path):
    import json

    from harness.config import ConfigError
    from harness.policies import _read_card

    card = tmp_path / "p.card.json"
    card.write_text(json.dumps({"obs_mode": "full", "algo": {"net_arch": [128, "wide"]}}))
    with pytest.raises(ConfigError) as e:
        _read_card(tmp_path / "p.zip")
    assert str(e.value).startswith(f"policy card '{card}': algo.net_arch[1]='wide' must be an integer; fix that")
    card.write_text(json.dumps({"obs_mode": "full", "aircraft": "c172p", "algo": {"net_arch": [64, 64]}}))
    assert _read_card(tmp_path / "p.zip")["aircraft"] == "c172p"


def test_every_subcommand_points_to_its_own_help(capsys):
    """An unknown flag (or, first, a missing required one) is the subcommand's error, with its own help."""
    unknown = 0
    for name in cli.COMMANDS:
        rc = cli.main([name, "--no-such-flag"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and err[0].startswith(f"uav-harness {name}: error: "), err
        assert err[0].endswith(f" (see `uav-harness {name} --help`)"), err
        unknown += "unrecognized arguments: --no-such-flag" in err[0]
    assert unknown >= 5, "subcommands without required arguments report the unknown flag itself"


# ----------------------------------------------------------------------------- 5. robustness names
def test_robustness_names_are_the_table_names():
    from harness.policies import make_policy, policy_name
    from harness.robustness import RobustnessPlan

    assert policy_name("shipped") == "curriculum" and policy_name("runs/x/final_policy.zip") == "final_policy"
    assert policy_name("scripted") == make_policy("scripted").name
    assert RobustnessPlan(policies=("shipped", "x/curriculum.zip"), labels=("a", "b")).names() == ["a", "b"]
    RobustnessPlan(policies=("shipped", "x/curriculum.zip"), labels=("a", "b")).validate()
