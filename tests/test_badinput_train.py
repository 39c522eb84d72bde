"""Bad input to train, evaluate, fly and missions: one line naming the value, what is allowed and the fix.

Every test runs ``uav-harness`` in-process through :func:`harness.cli.main` and checks the exit
code and the error line; nothing trains (each bad config is refused before the run folder is
made), nothing flies JSBSim, and the corrupt policies are refused before a trial is flown.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from harness import cli
from harness.config import REPO_ROOT

PAPER = REPO_ROOT / "curriculum" / "paper.toml"
SHIPPED = REPO_ROOT / "harness" / "data" / "policies" / "curriculum.zip"
#: a training run that would be tiny, were it not refused first
TINY = ["--budget", "0.00001", "--n-envs", "128", "--no-progress"]
POLICY_FIX = "give a final_policy.zip or policies/<stage>.zip from a run folder, or 'shipped'"


def _error(capsys, argv: list[str], code: int = 2) -> str:
    """Run ``uav-harness ARGV``; assert exit ``code`` and one error line (the last), no traceback; return it."""
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == code, err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1, err
    assert err.splitlines()[-1] == errors[0], f"the error must be one line, the last one:\n{err}"
    assert errors[0].startswith(f"uav-harness {argv[0]}: error: "), errors[0]
    return errors[0]


def _config(tmp_path: Path, text: str, name: str = "cfg.toml") -> Path:
    """A training config that extends curriculum/paper.toml with ``text`` (TOML) on top."""
    p = tmp_path / name
    p.write_text(f'extends = "{PAPER.as_posix()}"\n{text}\n')
    return p


def _train_error(capsys, tmp_path: Path, cfg: Path, *extra: str) -> str:
    run = tmp_path / "run"
    line = _error(capsys, ["train", "--config", str(cfg), "--run-dir", str(run), *TINY, *extra])
    assert not run.exists(), "a bad config is refused before the run folder is made"
    return line


# ----------------------------------------------------------------------------- 1. backend_options
@pytest.mark.parametrize(
    "dynamics,allowed",
    [
        ("pointmass", "['integrator', 'substep_s']"),
        ("jsbsim", "['autopilot', 'dt_s', 'index_offset', 'n_workers', 'reuse_exec', 'verbose']"),
    ],
)
def test_unknown_backend_option_names_key_backend_and_allowed_keys(tmp_path, capsys, dynamics, allowed):
    cfg = _config(tmp_path, f'[env]\ndynamics = "{dynamics}"\nbackend_options = {{bogus = 1.0}}')
    line = _train_error(capsys, tmp_path, cfg)
    assert f"config '{cfg}': backend_options key 'bogus' is not an option of the '{dynamics}' backend" in line, line
    assert f"allowed keys: {allowed}; remove it or fix its spelling" in line, line


def test_backend_option_set_by_the_env_config_points_to_its_key(tmp_path, capsys):
    cfg = _config(tmp_path, '[env]\nbackend_options = {twin = "lagged"}')
    line = _train_error(capsys, tmp_path, cfg)
    assert "backend_options key 'twin' is set by the env config itself" in line, line
    assert "use [env] twin instead" in line, line


def test_backend_option_table_matches_the_constructors():
    from harness.dynamics import BACKEND_OPTIONS, SET_BY_ENV
    from harness.dynamics.pointmass import PointMassBackend

    classes = {"pointmass": PointMassBackend}
    try:
        from harness.dynamics.jsbsim_backend import JSBSimBackend

        classes["jsbsim"] = JSBSimBackend
    except ImportError:  # no JSBSim wheel: its table is checked where it is installed
        pass
    for name, cls in classes.items():
        keywords = list(inspect.signature(cls.__init__).parameters)[1:]
        assert BACKEND_OPTIONS[name] == tuple(sorted(k for k in keywords if k not in SET_BY_ENV)), name


# ----------------------------------------------------------------------------- 2. seed range
@pytest.mark.parametrize("seed", [-1, 2**32])
def test_config_seed_out_of_range_is_refused(tmp_path, capsys, seed):
    cfg = tmp_path / "seed.toml"
    cfg.write_text(f"seed = {seed}\n" + PAPER.read_text())
    line = _train_error(capsys, tmp_path, cfg)
    assert f"config '{cfg}': seed={seed} is not allowed: it must be an integer in [0, 4294967295]" in line, line


def test_evaluate_seed_uses_the_shared_seed_range(tmp_path, capsys):
    line = _error(capsys, ["evaluate", "--policy", "scripted", "--seed", "99999999999", "--out", str(tmp_path / "e")])
    assert "argument --seed: 99999999999 is not allowed: a seed must be an integer in [0, 4294967295]" in line, line


# ----------------------------------------------------------------------------- 3. torch_threads
def test_torch_threads_upper_bound(tmp_path, capsys):
    cfg = _config(tmp_path, "[algo]\ntorch_threads = 100000")
    line = _train_error(capsys, tmp_path, cfg)
    assert "algo.torch_threads=100000 is not allowed: must be an integer in [1, 256]" in line, line
    assert "set it to at most" in line, line


# ----------------------------------------------------------------------------- 4. empty --budget
def test_train_refuses_an_empty_budget(tmp_path, capsys):
    run = tmp_path / "run"
    argv = ["train", "--config", str(PAPER), "--run-dir", str(run), "--budget", "", "--n-envs", "128", "--no-progress"]
    line = _error(capsys, argv)
    assert "--budget '' is not allowed: use one of ['paper', 'quick'] or a positive factor" in line, line
    assert not run.exists()


def test_train_resume_refuses_an_empty_budget(tmp_path, capsys):
    line = _error(capsys, ["train", "--resume", str(tmp_path / "run"), "--budget", ""])
    assert "--resume continues a run with its own config.resolved.toml; drop" in line, line


@pytest.mark.parametrize("flag", ["--init", "--dynamics"])
def test_train_refuses_an_empty_init_or_dynamics(tmp_path, capsys, flag):
    run = tmp_path / "run"
    line = _error(capsys, ["train", "--config", str(PAPER), "--run-dir", str(run), flag, "", *TINY])
    assert f"{flag} '' is empty; give" in line, line
    assert not run.exists()


# ----------------------------------------------------------------------------- 5. negative coordinates
@pytest.mark.parametrize(
    "flag,value",
    [("--goal", "-5000,0,5000"), ("--latlon", "-33.9,151.2,5000"), ("--goal", "-1e3,0,5e3")],
)
def test_fly_parses_a_value_starting_with_a_minus_sign(flag, value):
    args = cli.build_parser().parse_args(["fly", flag, value, "--out", "x", "--wind-from-deg", "-90"])
    assert args.waypoints == [(flag[2:], value)]
    assert args.wind_from_deg == -90.0


def test_fly_goal_with_negative_north_reaches_the_world_box_check(tmp_path, capsys):
    line = _error(capsys, ["fly", "--goal", "-5000,0,5000", "--out", str(tmp_path / "f"), "--quiet"])
    assert "--goal '-5000,0,5000': north_m -5000 is below the limit 0 m" in line, line


def test_fly_latlon_with_negative_latitude_and_abbreviated_flag(tmp_path, capsys):
    line = _error(capsys, ["fly", "--latl", "-33.9,151.2,5000", "--out", str(tmp_path / "f"), "--quiet"])
    assert "--latlon '-33.9,151.2,5000': north_m" in line and "is below the limit" in line, line


def test_a_minus_value_after_a_flag_without_value_is_left_alone(tmp_path, capsys):
    assert cli.main(["fly", "--quiet", "-5000,0,5000", "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert "error: unrecognized arguments: -5000,0,5000" in err and err.count("\n") == 1, err


# ----------------------------------------------------------------------------- 6. --max-time-s quoted
@pytest.mark.parametrize("given", ["0.4", "10.4"])
def test_fly_quotes_max_time_as_given(tmp_path, capsys, given):
    argv = ["fly", "--policy", "scripted", "--goal", "55000,0,5000", "--max-time-s", given]
    line = _error(capsys, [*argv, "--out", str(tmp_path / "f"), "--quiet"])
    assert f"that takes 58.4 s > --max-time-s {given}; raise --max-time-s (allowed range: >= 58.4 s)" in line, line


# ----------------------------------------------------------------------------- 7. --name
@pytest.mark.parametrize(
    "name,phrase",
    [
        ("", "argument --name: '' is not allowed: the mission name must be a non-empty name"),
        (" ", "argument --name: ' ' is not allowed: the mission name must be a non-empty name"),
        ("a/b", "argument --name: 'a/b' is not allowed: the mission name must not contain '/'"),
    ],
)
def test_fly_refuses_a_bad_name(tmp_path, capsys, name, phrase):
    out = tmp_path / "f"
    line = _error(capsys, ["fly", "--policy", "scripted", "--goal", "55000,0,5000", "--name", name, "--out", str(out)])
    assert phrase in line, line
    assert not out.exists()


# ----------------------------------------------------------------------------- 8. corrupt policy files
def _bad_policies(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    import torch

    files = {}
    (empty := tmp_path / "empty.zip").write_bytes(b"")
    files["empty"] = (empty, "the file is empty")
    (trunc := tmp_path / "trunc.zip").write_bytes(SHIPPED.read_bytes()[:50_000])
    files["truncated"] = (trunc, "a truncated or damaged zip archive")
    (png := tmp_path / "image.zip").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    files["png"] = (png, "not a zip archive: a PNG image")
    torch.save([1, 2], lst := tmp_path / "list.zip")
    files["list"] = (lst, "a zip archive without a saved policy's data")
    torch.save({"a": 1}, dct := tmp_path / "dict.zip")
    files["dict"] = (dct, "a zip archive without a saved policy's data")
    return files


@pytest.mark.parametrize("kind", ["empty", "truncated", "png", "list", "dict"])
@pytest.mark.parametrize("command", ["evaluate", "fly"])
def test_corrupt_policy_file_is_one_line(tmp_path, capsys, kind, command):
    path, reason = _bad_policies(tmp_path)[kind]
    out = str(tmp_path / "out")
    where = ["--scenarios", "scenario1/a", "--trials", "1"] if command == "evaluate" else ["--goal", "55000,0,5000"]
    line = _error(capsys, [command, "--policy", str(path), *where, "--out", out])
    assert (
        f"--policy {str(path)!r} could not be loaded as an SB3 policy: not a policy saved by uav-harness train or SB3 "
        f"({reason}); {POLICY_FIX}"
    ) in line, line


def test_policy_folder_is_named_a_folder(tmp_path, capsys):
    (empty := tmp_path / "emptydir").mkdir()
    line = _error(capsys, ["fly", "--policy", str(empty), "--goal", "55000,0,5000", "--out", str(tmp_path / "f")])
    assert f"--policy {str(empty)!r} is a folder, not a policy file; {POLICY_FIX}" in line, line
    (run := tmp_path / "run").mkdir()
    (run / "final_policy.zip").write_bytes(b"")
    line = _error(capsys, ["evaluate", "--policy", str(run), "--out", str(tmp_path / "e")])
    assert (
        f"is a folder, not a policy file; give a policy file inside it, e.g. {str(run / 'final_policy.zip')!r}" in line
    )


def test_empty_policy_is_named_empty(tmp_path, capsys):
    line = _error(capsys, ["evaluate", "--policy", "", "--out", str(tmp_path / "e")])
    assert f"--policy '' is empty; {POLICY_FIX}" in line, line


def test_train_init_corrupt_policy_gives_the_short_reason(tmp_path, capsys):
    (png := tmp_path / "image.zip").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    line = _train_error(capsys, tmp_path, PAPER, "--init", str(png))
    assert "could not be loaded as an SB3 policy: not a policy saved by uav-harness train or SB3 (not a zip" in line


# ----------------------------------------------------------------------------- 9. int/float flags
@pytest.mark.parametrize(
    "argv,phrase",
    [
        (["evaluate", "--trials", "abc"], "argument --trials: 'abc' is not an integer; give the number of trials"),
        (["evaluate", "--trials", "0"], "argument --trials: 0 is not allowed: the number of trials must be an integer"),
        (["evaluate", "--seed", "abc"], "argument --seed: 'abc' is not an integer; give a seed as a whole number"),
        (["evaluate", "--max-episode-steps", "abc"], "argument --max-episode-steps: 'abc' is not an integer"),
        (["evaluate", "--wind-mps", "abc"], "argument --wind-mps: 'abc' is not a number; give the wind speed"),
        (["evaluate", "--random-n", "1.5"], "argument --random-n: '1.5' is not an integer"),
        (["evaluate", "--random-subgoals", "x"], "argument --random-subgoals: 'x' is not an integer"),
        (["fly", "--trials", "abc"], "argument --trials: 'abc' is not an integer; give the number of copies"),
        (["fly", "--ref-lat", "abc"], "argument --ref-lat: 'abc' is not a number; give the reference latitude"),
        (["fly", "--max-time-s", "soon"], "argument --max-time-s: 'soon' is not a number"),
        (["fly", "--wind-mps", "inf"], "argument --wind-mps: inf is not allowed: the wind speed in m/s"),
        (["missions", "--preset", "paper", "--subgoals", "abc"], "argument --subgoals: 'abc' is not an integer"),
        (["missions", "--preset", "paper", "--subgoals", "-1"], "argument --subgoals: -1 is not allowed"),
    ],
)
def test_number_flags_use_the_shared_validators(tmp_path, capsys, argv, phrase):
    extra = {
        "evaluate": ["--policy", "scripted", "--out", str(tmp_path / "e")],
        "fly": ["--goal", "55000,0,5000", "--out", str(tmp_path / "f")],
        "missions": [],
    }[argv[0]]
    line = _error(capsys, [*argv, *extra])
    assert phrase in line, line
    assert "invalid int value" not in line and "invalid float value" not in line, line
