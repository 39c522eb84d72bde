"""Training runs: seeded reproducibility, resumable after a kill, run-folder contents."""

import json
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

from harness.config import REPO_ROOT, ConfigError
from harness.train import Trainer, load_train_config

TINY = """
extends = "{paper}"
name = "tiny"
n_envs = 8
checkpoint_interval_s = {interval}
[algo]
n_steps = 32
batch_size = 128
n_epochs = 1
net_arch = [16, 16]
rnd_net_arch = [16]
rnd_output_dim = 8
rnd_obs_warmup_steps = 2
sil_batch_size = 32
sil_updates_per_iteration = 2
sil_min_buffer_size = 16
torch_threads = 1
[[curriculum.stages]]
name = "stage1"
episodes = {e1}
n_goals = 1
max_episode_steps = 60
[[curriculum.stages]]
name = "stage2_step1"
episodes = {e2}
n_goals = 2
max_episode_steps = 80
"""


def tiny_config(tmp_path: Path, e1=16, e2=8, interval=1000.0) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.format(paper=(REPO_ROOT / "curriculum" / "paper.toml").as_posix(), e1=e1, e2=e2,
                             interval=interval))
    return p


def _params(run: Path) -> dict:
    from harness.algos import PPORNDSIL

    m = PPORNDSIL.load(run / "checkpoints" / json.loads((run / "checkpoints" / "latest.json").read_text())["checkpoint"]
                       / "model.zip", device="cpu")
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


def test_resume_after_kill_continues(tmp_path):
    """Start a run in a subprocess, SIGKILL it mid-stage, resume: counts continue, not restart."""
    cfg_path = tiny_config(tmp_path, e1=400, e2=50, interval=0.2)
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "harness.cli", "train", "--config", str(cfg_path), "--run-dir", str(run),
           "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO_ROOT)
    latest = run / "checkpoints" / "latest.json"
    t0 = time.time()
    try:
        while time.time() - t0 < 120:
            if latest.is_file() and json.loads(latest.read_text())["timesteps"] > 0:
                tstate = json.loads((run / "checkpoints" / json.loads(latest.read_text())["checkpoint"]
                                     / "trainer_state.json").read_text())
                if tstate["curriculum"]["episodes_in_stage"] >= 20:
                    break
            if proc.poll() is not None:
                pytest.fail(f"training exited early: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.05)
        else:
            pytest.fail("no mid-stage checkpoint within 120 s")
        time.sleep(0.3)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    pointer = json.loads(latest.read_text())
    ck = run / "checkpoints" / pointer["checkpoint"]
    state = json.loads((ck / "trainer_state.json").read_text())
    assert state["curriculum"]["stage_index"] == 0 and 0 < state["curriculum"]["episodes_in_stage"] < 400
    # latest.json only ever points at a complete checkpoint (a kill mid-write leaves a .tmp folder behind)
    assert {"model.zip", "trainer_state.json", "torch_rng.pt"} <= {p.name for p in ck.iterdir()}
    trainer = Trainer.resume(run, progress=False)
    assert trainer.state.stage_index == 0
    assert trainer.state.episodes_in_stage == state["curriculum"]["episodes_in_stage"]
    assert trainer.timesteps == state["timesteps"]
    # the env's mission generators continue the checkpoint's streams (not re-seeded by SB3's load)
    assert trainer.venv.rng_states() == state["env_rng_states"] and trainer.venv._seed is None
    n_before = trainer.episodes_logged
    trainer.run()
    eps = pd.read_csv(run / "episodes.csv")
    assert eps["episode"].tolist() == list(range(len(eps))), "episode ids continue without gaps or repeats"
    assert len(eps) > n_before
    assert eps["timesteps"].is_monotonic_increasing, "timesteps continue from the checkpoint"
    assert trainer.state.finished and (run / "final_policy.zip").is_file()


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
    with pytest.raises(ConfigError, match="no checkpoint to resume"):
        Trainer.resume(tmp_path / "nothing", progress=False)
