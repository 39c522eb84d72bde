"""Training runs: seeded reproducibility, resume after kill -9 / SIGTERM / damage, the run-folder lock."""

import json
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from harness import cli
from harness.config import REPO_ROOT, ConfigError, load_toml
from harness.train import Trainer, TrainingInterrupted, load_train_config
from tests.tiny_config import write_tiny_config


def tiny_config(tmp_path: Path, e1=16, e2=8, interval=1000.0, first=1000.0) -> Path:
    """A tiny two-stage config that `extends` a copy of curriculum/paper.toml by a relative path."""
    return write_tiny_config(
        tmp_path, relative_extends=True, episodes=(e1, e2), checkpoint_interval_s=interval, first_checkpoint_s=first
    )


def _latest_state(run: Path) -> dict:
    ck = json.loads((run / "checkpoints" / "latest.json").read_text())["checkpoint"]
    return json.loads((run / "checkpoints" / ck / "trainer_state.json").read_text())


def _csv_lines(run: Path) -> list[str]:
    return (run / "episodes.csv").read_text().splitlines(keepends=True)


def _params(run: Path) -> dict:
    from harness.algos import PPORNDSIL

    m = PPORNDSIL.load(
        run / "checkpoints" / json.loads((run / "checkpoints" / "latest.json").read_text())["checkpoint"] / "model.zip",
        device="cpu",
    )
    return {k: v.clone() for k, v in m.policy.state_dict().items()}


def test_run_folder_contents_and_curriculum_completes(tmp_path):
    cfg = load_train_config(tiny_config(tmp_path), seed=0, budget="paper")
    run = tmp_path / "run"
    final = Trainer.create(cfg, run, progress=False).run()
    assert final.is_file() and (run / "final_policy.card.json").is_file()
    assert (run / "config.resolved.toml").is_file() and any((run / "tb").rglob("events.*"))
    eps = pd.read_csv(run / "episodes.csv")
    assert list(eps.columns)[:4] == ["episode", "timesteps", "wall_s", "stage"]
    counted = eps.groupby("stage").size()
    assert counted["stage1"] >= 16 and counted["stage2_step1"] >= 8
    assert eps["episode"].tolist() == list(range(len(eps)))
    for stage in ("stage1", "stage2_step1"):
        assert (run / "policies" / f"{stage}.zip").is_file(), "policy exported at each stage boundary"
    assert any(p.name.endswith("end_stage1") for p in (run / "checkpoints").iterdir())
    # the resolved config re-loads to the same config (sorted and complete)
    assert load_train_config(run / "config.resolved.toml") == cfg
    # a plain-SB3-style load of the final policy predicts an action
    from harness.algos import load_policy

    pol = load_policy(final)
    action, _ = pol.predict(np.zeros(pol.observation_space.shape, np.float32), deterministic=True)
    assert 0 <= int(action) < 27
    with pytest.raises(ConfigError, match="already holds a run"):
        Trainer.create(cfg, run, progress=False)


def test_two_seeded_runs_give_identical_checkpoints(tmp_path):
    runs = []
    for k in range(2):
        cfg = load_train_config(tiny_config(tmp_path, e1=12, e2=4), seed=3, budget="paper")
        Trainer.create(cfg, tmp_path / f"r{k}", progress=False).run()
        runs.append(_params(tmp_path / f"r{k}"))
    assert runs[0].keys() == runs[1].keys()
    for key in runs[0]:
        assert torch.equal(runs[0][key], runs[1][key]), f"parameter {key} differs between seeded runs"
    e0 = pd.read_csv(tmp_path / "r0" / "episodes.csv").drop(columns="wall_s")
    e1 = pd.read_csv(tmp_path / "r1" / "episodes.csv").drop(columns="wall_s")
    pd.testing.assert_frame_equal(e0, e1)


def _cli_child(argv: list[str]) -> None:
    """A forked child: ``uav-harness ARGV`` on the parent's already imported modules, output discarded."""
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os._exit(cli.main(argv))


class _Trainer:
    """``uav-harness train ARGS`` in another process: exec'd (the real console entry) or forked (cheap start)."""

    def __init__(self, args: list[str], fork: bool) -> None:
        argv = ["train", *args, "--no-progress"]
        if fork:
            self.proc = multiprocessing.get_context("fork").Process(target=_cli_child, args=(argv,))
            self.proc.start()
        else:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "harness.cli", *argv],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                cwd=REPO_ROOT,
            )

    def exit_code(self) -> int | None:
        return self.proc.poll() if isinstance(self.proc, subprocess.Popen) else self.proc.exitcode

    def stderr(self) -> str:
        return self.proc.stderr.read().decode()[-2000:] if isinstance(self.proc, subprocess.Popen) else "(forked)"

    def kill_9(self) -> None:
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30) if isinstance(self.proc, subprocess.Popen) else self.proc.join(30)


def _run_until(args: list[str], fork: bool, run: Path, ready, what: str, timeout_s: float = 1800.0) -> None:
    """Start ``train ARGS``; once ``ready(trainer_state)`` holds for the latest checkpoint, wait a moment,
    then kill -9 it."""
    proc = _Trainer(args, fork)
    t0 = time.time()
    try:
        while time.time() - t0 < timeout_s:
            try:
                if ready(_latest_state(run)):
                    break
            except (OSError, ValueError, KeyError):
                pass  # no checkpoint yet, or latest.json mid-replace
            if proc.exit_code() is not None:
                pytest.fail(f"training exited ({proc.exit_code()}) before {what}: {proc.stderr()}")
            time.sleep(0.02)
        else:
            pytest.fail(f"no checkpoint {what} within {timeout_s} s")
        time.sleep(0.15)  # into the next rollout: rows logged after the checkpoint, maybe a checkpoint half-written
    finally:
        if proc.exit_code() is None:
            proc.kill_9()


def test_kill_9_early_after_first_checkpoint_and_mid_stage_then_resume_finishes(tmp_path):
    """Acceptance (issue 10): a config that `extends` paper.toml, kill -9 at three points, --resume to the end.

    Killed (1) early, with only the start checkpoint, (2) after the first periodic checkpoint,
    (3) in the middle of stage 2. The finished episodes.csv counts episodes 0..N-1 without gaps or
    repeats, and every row a checkpoint covered at a kill is still there, unchanged.
    """
    # each stage is long enough (300 and 240 episodes, over a second each on a fast idle machine) that a
    # periodic checkpoint lands in it; with 48 stage-1 episodes a resume on a fast machine once finished
    # stage 1 before its first periodic checkpoint (0.2 s) and the poller never saw one there (a race)
    cfg_path = tiny_config(tmp_path, e1=300, e2=240, interval=0.4, first=0.2)
    run = tmp_path / "run"
    # the first run is the real console entry (python -m harness.cli); the resumes are forked from this
    # process, so they start on modules already imported (torch imports torch._dynamo on its first optimiser)
    import torch._dynamo  # noqa: F401

    kills = [
        (["--config", str(cfg_path), "--run-dir", str(run)], False, lambda st: True, "at the start"),
        (
            ["--resume", str(run)],
            True,
            lambda st: st["curriculum"]["stage_index"] == 0 and st["timesteps"] > 0,
            "in stage 1",
        ),
        (
            ["--resume", str(run)],
            True,
            lambda st: st["curriculum"]["stage_index"] == 1 and st["curriculum"]["episodes_in_stage"] > 0,
            "in the middle of stage 2",
        ),
    ]
    kept: list[tuple[int, list[str]]] = []  # (rows the checkpoint covered, the CSV at the kill)
    for args, fork, ready, what in kills:
        _run_until(args, fork, run, ready, what)
        kept.append((_latest_state(run)["episodes_logged"], _csv_lines(run)))
    assert kept[0][0] == 0 and kept[-1][0] > kept[1][0] > 0, [k[0] for k in kept]
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 0
    eps = pd.read_csv(run / "episodes.csv")
    assert eps["episode"].tolist() == list(range(len(eps))), "episode ids 0..N-1 without gaps or repeats"
    lines = _csv_lines(run)
    for covered, before in kept:
        assert lines[: covered + 1] == before[: covered + 1], "a row the checkpoint covered was lost or changed"
    counted = eps.groupby("stage").size()
    assert counted["stage1"] >= 24 and counted["stage2_step1"] >= 16
    state = _latest_state(run)
    assert state["curriculum"]["stage_index"] == 2 and state["episodes_logged"] == len(eps)
    assert eps["timesteps"].is_monotonic_increasing and (run / "final_policy.zip").is_file()
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 0  # already finished


def _interrupt_after(monkeypatch, n_saves: int, signum=signal.SIGTERM) -> None:
    """Send ``signum`` to this process right after the ``n_saves``-th checkpoint (as `kill -TERM` would)."""
    orig, calls = Trainer.save_checkpoint, []

    def save(self, tag=""):
        path = orig(self, tag)
        calls.append(tag)
        if len(calls) == n_saves:
            os.kill(os.getpid(), signum)
        return path

    monkeypatch.setattr(Trainer, "save_checkpoint", save)


def test_sigterm_checkpoints_then_exits_non_zero_and_resume_continues(tmp_path, monkeypatch, capsys):
    # 200 stage-1 episodes (over a second on a fast machine): the run outlasts the first periodic checkpoint
    cfg_path = tiny_config(tmp_path, e1=200, e2=10, interval=0.2, first=0.2)
    run = tmp_path / "run"
    _interrupt_after(monkeypatch, 2)  # the start checkpoint, then the first periodic one
    rc = cli.main(["train", "--config", str(cfg_path), "--run-dir", str(run), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 128 + signal.SIGTERM, err
    assert f"uav-harness train --resume {run}" in err and "Traceback" not in err
    state = _latest_state(run)
    # the stop checkpoint is the one after the signal (not the one it came after) and covers every CSV row
    assert len(list((run / "checkpoints").glob("ckpt_*"))) == 3 and state["timesteps"] > 0
    assert len(_csv_lines(run)) - 1 == state["episodes_logged"]
    assert not (run / "final_policy.zip").exists()
    monkeypatch.undo()
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, "the handler is removed after the run"
    trainer = Trainer.resume(run, progress=False)
    assert (trainer.timesteps, trainer.episodes_logged) == (state["timesteps"], state["episodes_logged"])
    assert trainer.state.state_dict() == state["curriculum"]
    trainer.run()
    eps = pd.read_csv(run / "episodes.csv")
    assert eps["episode"].tolist() == list(range(len(eps))) and trainer.state.finished


def test_resume_from_the_start_checkpoint_replays_the_uninterrupted_run(tmp_path, monkeypatch):
    """Killed before the first periodic checkpoint: the resumed run is exactly the run that never stopped."""
    cfg = load_train_config(tiny_config(tmp_path, e1=12, e2=4), seed=5, budget="paper")
    Trainer.create(cfg, tmp_path / "straight", progress=False).run()
    run = tmp_path / "stopped"
    _interrupt_after(monkeypatch, 1, signal.SIGINT)
    with pytest.raises(TrainingInterrupted, match="after checkpoint ckpt_000000000000_start"):
        Trainer.create(cfg, run, progress=False).run()
    monkeypatch.undo()
    (run / "episodes.csv").write_text((run / "episodes.csv").read_text() + "0,32,0.1,stage1,0,Fal")  # torn row
    trainer = Trainer.resume(run, progress=False)
    assert trainer.timesteps == 0 and trainer.episodes_logged == 0
    trainer.run()
    a = pd.read_csv(tmp_path / "straight" / "episodes.csv").drop(columns="wall_s")
    b = pd.read_csv(run / "episodes.csv").drop(columns="wall_s")
    pd.testing.assert_frame_equal(a, b)


def test_first_periodic_checkpoint_comes_within_first_checkpoint_s(tmp_path, monkeypatch):
    cfg = load_train_config(tiny_config(tmp_path, e1=40, e2=4, interval=1000.0, first=0.01), seed=0, budget="paper")
    tags = []
    orig = Trainer.save_checkpoint
    monkeypatch.setattr(Trainer, "save_checkpoint", lambda self, tag="": (tags.append(tag), orig(self, tag))[1])
    Trainer.create(cfg, tmp_path / "run", progress=False).run()
    # start, the first periodic one after min(first_checkpoint_s, interval), none after that (interval 1000 s)
    assert tags[0] == "start" and tags[1] == "" and tags.count("") == 1, tags


def test_damaged_latest_checkpoint_falls_back_with_a_warning(tmp_path, capsys):
    cfg = load_train_config(tiny_config(tmp_path, e1=16, e2=8), seed=0, budget="paper")
    run = tmp_path / "run"
    Trainer.create(cfg, run, progress=False).run()
    ck_root = run / "checkpoints"
    final_ck = next(ck_root.glob("ckpt_*_final"))
    (final_ck / "model.zip").write_bytes((final_ck / "model.zip").read_bytes()[:500])  # a torn write
    (ck_root / "latest.json").write_text("{not json")
    (run / "final_policy.zip").unlink()
    before = _csv_lines(run)
    trainer = Trainer.resume(run, progress=False)
    err = capsys.readouterr().err
    assert f"skipping checkpoint {final_ck.name}" in err and "model.zip" in err
    assert (ck_root / "damaged" / final_ck.name).is_dir(), "the damaged checkpoint is kept aside, not deleted"
    end1 = json.loads((next(ck_root.glob("ckpt_*_end_stage1")) / "trainer_state.json").read_text())
    assert trainer.episodes_logged == end1["episodes_logged"] and trainer.timesteps == end1["timesteps"]
    assert _csv_lines(run) == before[: end1["episodes_logged"] + 1], "cut to exactly the rows the fallback covers"
    trainer.run()
    eps = pd.read_csv(run / "episodes.csv")
    assert eps["episode"].tolist() == list(range(len(eps))) and (run / "final_policy.zip").is_file()


def test_all_checkpoints_damaged_is_an_error_and_leaves_the_csv_alone(tmp_path):
    cfg = load_train_config(tiny_config(tmp_path, e1=4, e2=2), seed=0, budget="paper")
    run = tmp_path / "run"
    Trainer.create(cfg, run, progress=False).run()
    (run / "final_policy.zip").unlink()
    for ck in (run / "checkpoints").glob("ckpt_*"):
        (ck / "trainer_state.json").write_text("")
    before = _csv_lines(run)
    with pytest.raises(ConfigError, match="no intact checkpoint left"):
        Trainer.resume(run, progress=False)
    assert _csv_lines(run) == before


def test_run_folder_lock_stops_a_second_writer(tmp_path, capsys):
    cfg_path = tiny_config(tmp_path, e1=4, e2=2)
    run = tmp_path / "run"
    first = Trainer.create(load_train_config(cfg_path, budget="paper"), run, progress=False)
    with pytest.raises(ConfigError, match=r"is in use by another training process \(pid \d+"):
        Trainer.resume(run, progress=False)
    # the CLI: one line, exit 2, whether a second --config or --resume
    assert cli.main(["train", "--config", str(cfg_path), "--run-dir", str(run), "--no-progress"]) == 2
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("is in use by another training process" in line for line in err), err
    first.run()  # the lock goes with the run
    assert Trainer.resume(run, progress=False).already_finished


def test_resume_of_a_finished_run_says_already_finished(tmp_path, capsys):
    cfg = load_train_config(tiny_config(tmp_path, e1=4, e2=2), seed=0, budget="paper")
    run = tmp_path / "run"
    Trainer.create(cfg, run, progress=False).run()
    mtime = (run / "final_policy.zip").stat().st_mtime_ns
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert "already finished" in capsys.readouterr().out
    assert (run / "final_policy.zip").stat().st_mtime_ns == mtime
    # finished but killed before the final policy was exported: resume exports it
    (run / "final_policy.zip").unlink()
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert (run / "final_policy.zip").is_file()


def test_resolved_config_is_self_contained_and_old_ones_still_resume(tmp_path):
    cfg_path = tiny_config(tmp_path, e1=4, e2=2)
    cfg = load_train_config(cfg_path, seed=1, budget="paper")
    run = tmp_path / "elsewhere" / "run"
    Trainer.create(cfg, run, progress=False).run()
    resolved = load_toml(run / "config.resolved.toml")
    assert "extends" not in resolved and resolved["derived_from"] == [str(cfg_path), str(tmp_path / "paper.toml")]
    (tmp_path / "paper.toml").unlink()  # the base config is gone: the run folder alone must suffice
    (run / "final_policy.zip").unlink()
    # as written before this fix: the base config's relative `extends`, no derived_from
    text = (run / "config.resolved.toml").read_text().replace("derived_from = ", "# derived_from = ")
    (run / "config.resolved.toml").write_text('extends = "paper.toml"\n' + text)
    t = Trainer.resume(run, progress=False)
    assert t.config.curriculum == cfg.curriculum and t.config.algo == cfg.algo
    t.close()


def _training_configs() -> list[str]:
    return sorted(
        p.name for p in (REPO_ROOT / "curriculum").glob("*.toml") if {"curriculum", "extends"} & set(load_toml(p))
    )


@pytest.mark.parametrize("name", _training_configs())
def test_every_shipped_config_resumes(tmp_path, monkeypatch, capsys, name):
    """`train --config curriculum/NAME.toml`, stopped, then `train --resume`: what users run."""
    assert {"paper.toml", "baseline.toml"} <= set(_training_configs())
    run = tmp_path / "run"
    _interrupt_after(monkeypatch, 1, signal.SIGINT)  # Ctrl-C right after the start checkpoint
    rc = cli.main(
        [
            "train",
            "--config",
            str(REPO_ROOT / "curriculum" / name),
            "--budget",
            "0.0005",
            "--n-envs",
            "128",
            "--run-dir",
            str(run),
            "--no-progress",
        ]
    )
    assert rc == 130, capsys.readouterr().err
    monkeypatch.undo()
    orig = Trainer._restore

    def restore_then_stop(self, ckpt, tstate):
        import numba

        want = self.config.algo.torch_threads
        torch.set_num_threads(want + 1)  # a fresh process: torch and numba start on every core, not the config's
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        orig(self, ckpt, tstate)
        assert torch.get_num_threads() == want  # resumed at the config's threads: the same sums as before the kill
        assert numba.get_num_threads() == min(want, numba.config.NUMBA_NUM_THREADS)
        self.request_stop(signal.SIGINT)  # Ctrl-C right after the restore: resume got that far

    monkeypatch.setattr(Trainer, "_restore", restore_then_stop)
    assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error" not in err and f"--resume {run}" in err, err
    assert load_train_config(run / "config.resolved.toml").n_envs == 128


def test_resume_refuses_other_format(tmp_path):
    cfg = load_train_config(tiny_config(tmp_path, e1=4, e2=2), seed=0, budget="paper")
    run = tmp_path / "run"
    Trainer.create(cfg, run, progress=False).run()
    ck = run / "checkpoints" / json.loads((run / "checkpoints" / "latest.json").read_text())["checkpoint"]
    st = json.loads((ck / "trainer_state.json").read_text())
    st["format"] = 999
    (ck / "trainer_state.json").write_text(json.dumps(st))
    with pytest.raises(ConfigError, match="has format 999.*reads format 1"):
        Trainer.resume(run, progress=False)
    with pytest.raises(ConfigError, match="does not exist"):
        Trainer.resume(tmp_path / "nothing", progress=False)
    with pytest.raises(ConfigError, match="is not a training run folder"):
        Trainer.resume(tmp_path, progress=False)


def test_a_stage_scales_the_entropy_bonus_and_learning_rate_while_it_trains(tmp_path):
    """Issue 9 (curriculum/full_polish.toml): a stage's ent_coef_scale / learning_rate_scale reach the
    model when the stage starts, survive its checkpoints, and a stage without them keeps [algo]'s values."""
    from harness.algos import PPORNDSIL

    base = write_tiny_config(tmp_path, episodes=None, checkpoint_interval_s=1000.0)
    cfg_path = tmp_path / "polish.toml"
    cfg_path.write_text(
        f'extends = "{base.name}"\nname = "polish"\n'
        '[[curriculum.stages]]\nname = "stage1"\nepisodes = 12\nn_goals = 1\nmax_episode_steps = 60\n'
        '[[curriculum.stages]]\nname = "polish"\nepisodes = 6\nn_goals = 1\nmax_episode_steps = 60\n'
        "ent_coef_scale = 0.1\nlearning_rate_scale = 0.25\n"
    )
    cfg = load_train_config(cfg_path, seed=0, budget="paper")
    run = tmp_path / "run"
    Trainer.create(cfg, run, progress=False).run()
    ckpts = {p.name.split("_", 2)[-1]: p for p in (run / "checkpoints").iterdir() if p.is_dir()}
    start = PPORNDSIL.load(ckpts["start"] / "model.zip", device="cpu")
    final = PPORNDSIL.load(ckpts["final"] / "model.zip", device="cpu")
    assert start.ent_coef == cfg.algo.ent_coef and start.learning_rate == cfg.algo.learning_rate
    assert final.ent_coef == pytest.approx(0.1 * cfg.algo.ent_coef)
    assert final.learning_rate == pytest.approx(0.25 * cfg.algo.learning_rate)
    assert final.lr_schedule(0.5) == pytest.approx(0.25 * cfg.algo.learning_rate)
    with pytest.raises(ConfigError, match="learning_rate_scale=0.0 must be a finite factor > 0"):
        from dataclasses import replace

        replace(cfg.curriculum.stages[1], learning_rate_scale=0.0).validate()


def test_shipped_margin_config_trains_inside_the_narrowed_envelope_and_evaluation_does_not(tmp_path, monkeypatch):
    """curriculum/polish_economy_15.toml, the shipped policy's config (polish_wide.toml's seed 2, itself
    full_margin_fpa.toml's seed 0 fine-tuned on wider missions, fine-tuned again with a price on fuel, with their
    margins): its training envs end a flight below 70 + 20 m/s or above 80 - 35 deg of flight-path angle and price
    each kg of fuel; the shipped policy is evaluated on the aircraft's own envelope (no margin) and the paper's
    rewards (no price)."""
    from harness import evaluate as ev
    from harness.envs.core import GoalCore

    cfg = load_train_config(REPO_ROOT / "curriculum" / "polish_economy_15.toml")
    card = json.loads((REPO_ROOT / "harness" / "data" / "policies" / "curriculum.card.json").read_text())
    assert card["config"] == "polish_economy_15"  # the shipped policy comes from this file
    train_env = Trainer(cfg, tmp_path)._stage_env_config()
    assert (train_env.airspeed_margin_mps, train_env.flight_path_margin_deg) == (20.0, 35.0)
    assert train_env.rewards.fuel_per_kg == -0.15
    prm = GoalCore(train_env, n=1)._prm
    assert prm.airspeed_floor_mps == pytest.approx(90.0)
    assert prm.flight_path_ceiling_rad == pytest.approx(1.4 - math.radians(35.0))
    seen = []
    real = ev.evaluate

    def recording(policy, cases, trials, env_config, *args, **kwargs):
        seen.append(env_config)
        return real(policy, cases, trials, env_config, *args, **kwargs)

    monkeypatch.setattr(ev, "evaluate", recording)
    ev.evaluate_policy_to(tmp_path / "ev", "shipped", scenarios=["scenario1/a"], trials=1, progress=False)
    assert [(c.airspeed_margin_mps, c.flight_path_margin_deg, c.rewards.fuel_per_kg) for c in seen] == [(0.0, 0.0, 0.0)]
