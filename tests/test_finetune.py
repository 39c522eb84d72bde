"""Fine-tuning pieces: starting a model from a trained policy (train --init), switching the backend
(train --dynamics), and the gap figure drawn from its table."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from harness.config import REPO_ROOT, ConfigError
from harness.finetune import GAP_COLUMNS, init_policy_overrides, load_init_weights, with_dynamics
from harness.train import load_train_config

TINY = """
extends = "paper.toml"
name = "tiny"
n_envs = 4
[algo]
n_steps = 16
batch_size = 64
n_epochs = 1
net_arch = [{width}, {width}]
rnd_net_arch = [8]
rnd_output_dim = 4
rnd_obs_warmup_steps = 0
torch_threads = 1
"""


def _model(tmp_path, width: int, seed: int):
    from harness.algos import build_model
    from harness.curriculum import StageSampler
    from harness.envs.vec_env import UAVGoalVecEnv

    shutil.copy(REPO_ROOT / "curriculum" / "paper.toml", tmp_path / "paper.toml")
    (tmp_path / f"tiny{width}.toml").write_text(TINY.format(width=width))
    cfg = load_train_config(tmp_path / f"tiny{width}.toml", seed=seed)
    venv = UAVGoalVecEnv(
        cfg.n_envs, mission=StageSampler(cfg.curriculum.stages[0], cfg.curriculum.candidates), seed=seed
    )
    return build_model(venv, cfg.algo, seed=seed), venv


def test_init_copies_the_actor_critic_and_keeps_fresh_rnd(tmp_path):
    from harness.algos import export_policy

    src, v1 = _model(tmp_path, 16, seed=1)
    dst, v2 = _model(tmp_path, 16, seed=2)
    rnd_before = {k: t.clone() for k, t in dst.policy.state_dict().items() if k.startswith("rnd.")}
    path = export_policy(src, tmp_path / "p.zip")
    load_init_weights(dst, path)
    s, d = src.policy.state_dict(), dst.policy.state_dict()
    ac = [k for k in s if not k.startswith(("rnd.", "value_net_int."))]
    assert ac and all(np.array_equal(s[k].numpy(), d[k].numpy()) for k in ac), "every actor-critic weight copied"
    assert all(np.array_equal(t.numpy(), d[k].numpy()) for k, t in rnd_before.items()), "RND untouched"
    obs = v2.reset()
    assert np.array_equal(
        src.policy.predict(obs, deterministic=True)[0], dst.policy.predict(obs, deterministic=True)[0]
    )
    other, v3 = _model(tmp_path, 8, seed=3)
    with pytest.raises(ConfigError, match="does not fit this config's network"):
        load_init_weights(other, path)
    with pytest.raises(ConfigError, match="is not a policy file"):
        load_init_weights(other, tmp_path / "missing.zip")
    # a run's config pins the file's content: the same bytes load, changed bytes are refused
    from harness.provenance import file_sha256

    pinned = file_sha256(path)
    load_init_weights(dst, path, pinned)
    path.write_bytes(path.read_bytes() + b"\0")
    with pytest.raises(ConfigError, match="is not the file this config was made with"):
        load_init_weights(dst, path, pinned)
    for v in (v1, v2, v3):
        v.close()


def test_with_dynamics_gives_jsbsim_two_workers_unless_set():
    assert with_dynamics({"obs_mode": "full"}, "jsbsim") == {
        "obs_mode": "full",
        "dynamics": "jsbsim",
        "backend_options": {"n_workers": 2},
    }
    assert with_dynamics({"backend_options": {"n_workers": 4}}, "jsbsim")["backend_options"] == {"n_workers": 4}
    assert with_dynamics({"dynamics": "jsbsim", "backend_options": {"n_workers": 2}}, "pointmass") == {
        "dynamics": "pointmass"
    }


@pytest.mark.parametrize("config", ["finetune.toml", "finetune_full.toml", "finetune_c172p.toml"])
def test_train_cli_records_init_and_dynamics(tmp_path, monkeypatch, config):
    """`train --init P --dynamics jsbsim` resolves into the run's config (checked before any env is built)."""
    from harness import train as train_mod
    from harness.commands import train as train_cmd

    seen = {}

    def fake_create(cfg, run_dir, progress=True):
        seen["cfg"] = cfg
        raise SystemExit(0)

    monkeypatch.setattr(train_mod.Trainer, "create", staticmethod(fake_create))
    policy = tmp_path / "p.zip"
    policy.write_bytes(b"")
    args = type(
        "A",
        (),
        dict(
            resume=None,
            config=str(REPO_ROOT / "curriculum" / config),
            run_dir=str(tmp_path / "r"),
            seed=None,
            budget="finetune",
            n_envs=None,
            init=str(policy),
            dynamics="jsbsim",
            no_progress=True,
        ),
    )()
    with pytest.raises(SystemExit):
        train_cmd.run(args)
    cfg = seen["cfg"]
    assert cfg.init_policy == str(policy.resolve()) and cfg.env["dynamics"] == "jsbsim"
    assert cfg.init_policy_sha256 == hashlib.sha256(b"").hexdigest(), "the file's content is pinned too"
    assert cfg.env["backend_options"] == {"n_workers": 2} and [s.name for s in cfg.curriculum.stages] == [
        "stage2_step3"
    ]


def test_gap_figure_from_its_table(tmp_path):
    from harness.reporting.finetune import draw_gap, plot_gap

    rows = [
        dict(
            zip(
                GAP_COLUMNS,
                [s, f"p{s}", 70, 60, pm, pm - 0.05, pm + 0.03, 40, js, js - 0.1, js + 0.1, 100 * (pm - js), 0.0, 1.0],
            )
        )
        for s, pm, js in ((0, 0.86, 0.57), (100_000, 0.87, 0.70), (200_000, 0.86, 0.80))
    ]
    pd.DataFrame(rows).to_csv(tmp_path / "gap.csv", index=False)
    out = plot_gap(tmp_path / "gap.csv", tmp_path / "gap.png")
    assert out.is_file() and out.stat().st_size > 5_000
    fig = draw_gap(pd.read_csv(tmp_path / "gap.csv"))
    gap_line = fig.axes[1].get_lines()[-1]
    assert np.allclose(gap_line.get_ydata(), [29.0, 17.0, 6.0]) and np.allclose(gap_line.get_xdata(), [0, 1, 2])
    with pytest.raises(ValueError, match="lacks columns"):
        draw_gap(pd.DataFrame({"jsbsim_steps": [0]}))


def test_init_overrides_come_from_the_policy_card(tmp_path):

    from harness.policies import shipped_policy_path

    card = json.loads(shipped_policy_path().with_suffix(".card.json").read_text())
    env, algo = init_policy_overrides("shipped")
    assert env == {"obs_mode": card["obs_mode"]} and algo == {"net_arch": tuple(card["algo"]["net_arch"])}
    (tmp_path / "bare.zip").write_bytes(b"")
    assert init_policy_overrides(tmp_path / "bare.zip") == ({}, {})


def _train_init_in_a_new_process(tmp_path, name: str, prelude: str) -> dict:
    """`train --init shipped` of a tiny config in a fresh Python process (``prelude`` runs first); its weights."""
    import subprocess
    import sys

    import torch

    from tests.tiny_config import write_tiny_config

    cfg = write_tiny_config(tmp_path, n_envs=64, episodes=(200, 100))
    run = tmp_path / name
    argv = ["train", "--config", str(cfg), "--init", "shipped", "--run-dir", str(run), "--seed", "3", "--no-progress"]
    code = f"{prelude}\nfrom harness.cli import main\nraise SystemExit(main({argv!r}))"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO_ROOT, capture_output=True)
    return torch.load(run / "final_policy.zip", map_location="cpu", weights_only=False)["state_dict"]


def test_train_init_is_reproduced_whatever_ran_torch_first(tmp_path):
    """A `train --init` run gives the same weights whether or not the process set the config's torch threads
    before anything else. Trainer.create checks the --init file by loading it before the model is built; when
    that first torch operation ran at the default thread count, every later result of the run changed (the
    shipped policy's fine-tuning no longer reproduced its file). Fresh processes: in this one torch has run."""
    import torch

    plain = _train_init_in_a_new_process(tmp_path, "plain", "")
    threads_first = _train_init_in_a_new_process(
        tmp_path, "threads_first", "from harness.algos.ppo import set_compute_threads; set_compute_threads(1)"
    )
    assert plain.keys() == threads_first.keys()
    assert all(torch.equal(plain[k], threads_first[k]) for k in plain)


def test_train_init_reads_the_policy_file_once(tmp_path, monkeypatch):
    """Trainer.create loads the --init file to check it; the new model gets those weights without a second read."""
    import dataclasses

    import torch

    import harness.algos
    from harness.train import Trainer, with_overrides

    shipped = REPO_ROOT / "reports" / "full-curriculum" / "policies" / "polish_wide_s2.zip"
    reads = []
    real_load = harness.algos.load_policy

    def counting_load(path, *args, **kwargs):
        reads.append(str(path))
        return real_load(path, *args, **kwargs)

    monkeypatch.setattr(harness.algos, "load_policy", counting_load)
    cfg = load_train_config(REPO_ROOT / "curriculum" / "polish_wide.toml", seed=0)
    cfg = with_overrides(
        dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, batch_size=64)), n_envs=4, init=str(shipped)
    )
    trainer = Trainer.create(cfg, tmp_path / "run", progress=False)
    try:
        trainer._setup_new()
        assert len(reads) == 1, f"the --init file was read {len(reads)} times: {reads}"
        want = real_load(shipped).state_dict()
        got = trainer.model.policy.state_dict()
        assert all(torch.equal(got[k], v) for k, v in want.items()), "the model starts from the file's weights"
        trainer._write_card(tmp_path / "p.zip", "final")
        card = json.loads((tmp_path / "p.card.json").read_text())
        # the card names the start by its repo path, the same in every clone (the config keeps it absolute for --resume)
        assert cfg.init_policy == str(shipped)
        assert card["init_policy"]["path"] == "reports/full-curriculum/policies/polish_wide_s2.zip"
    finally:
        trainer.close()


def test_repo_relative_only_rewrites_paths_inside_the_checkout(tmp_path):
    from harness.config import REPO_ROOT, repo_relative

    assert repo_relative(REPO_ROOT / "curriculum" / "full.toml") == "curriculum/full.toml"
    assert repo_relative(str(tmp_path / "x.zip")) == str(tmp_path / "x.zip")  # outside: unchanged
    assert repo_relative("runs/a/final_policy.zip") == "runs/a/final_policy.zip"  # already relative
    assert repo_relative("shipped") == "shipped"


def test_train_init_says_when_the_card_replaces_the_config_observation(tmp_path, monkeypatch, capsys):
    """`train --config paper_ecv.toml --init shipped`: the card's obs_mode replaces the config's; the CLI says so."""
    from harness import train as train_mod
    from harness.commands import train as train_cmd
    from harness.policies import shipped_policy_path

    def fake_create(cfg, run_dir, progress=True):
        raise SystemExit(0)

    monkeypatch.setattr(train_mod.Trainer, "create", staticmethod(fake_create))
    card = json.loads(shipped_policy_path().with_suffix(".card.json").read_text())
    fields = dict(resume=None, seed=None, budget="quick", n_envs=None, dynamics=None, no_progress=True)
    args = type(
        "A",
        (),
        dict(
            fields, config=str(REPO_ROOT / "curriculum" / "paper_ecv.toml"), run_dir=str(tmp_path / "r"), init="shipped"
        ),
    )()
    with pytest.raises(SystemExit):
        train_cmd.run(args)
    err = capsys.readouterr().err
    assert f"--init shipped: its policy card sets obs_mode 'paper' -> {card['obs_mode']!r}" in err, err
