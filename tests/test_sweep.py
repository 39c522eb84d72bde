"""Sweeps: sweep-file validation, cell expansion, and a kill-and-rerun sweep on the embedded Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from harness import sweep as sweep_mod
from harness.config import REPO_ROOT, ConfigError
from harness.sweep import cell_id, expand_cells, format_status, load_sweep, sweep_status, train_cell
from tests.tiny_config import write_tiny_config

SWEEP = """
name = "kill-rerun"
base = "tiny.toml"
budget = "paper"
[axes]
"algo.batch_size" = {batch_sizes}
[[evaluations]]
name = "smoke"
scenarios = ["scenario1/a"]
trials = 2
max_episode_steps = 200
"""


def _write(tmp_path: Path, batch_sizes=(128, 64), e1: int = 60, e2: int = 20) -> Path:
    write_tiny_config(tmp_path, episodes=(e1, e2), checkpoint_interval_s=0.2)
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP.format(batch_sizes=json.dumps(list(batch_sizes))))
    return p


def test_cells_expand_in_file_order_with_dotted_and_special_axes(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        'base = "paper"\n[axes]\ncurriculum = ["baseline", "paper"]\nenv.obs_mode = ["paper", "full"]\n'
        'seed = [0, 1]\n[[evaluations]]\nname = "t"\nscenarios = ["scenario2"]\nstages = ["final", "stage1"]\n'
    )
    spec = load_sweep(p)
    cells = expand_cells(spec)
    assert len(cells) == 8
    assert cells[0].id == "curriculum-baseline_obs_mode-paper_seed-0" and cells[1].axes["seed"] == 1
    assert [c.config_name for c in cells[:4]] == ["baseline"] * 4 and cells[4].config_name == "paper"
    assert cells[2].data["env"]["obs_mode"] == "full" and cells[1].seed == 1
    # the stage-1-only baseline has no stage2 policies; both curricula have stage1 and final
    assert [k for k, *_ in cells[0].evaluations] == ["t-pointmass-final", "t-pointmass-stage1"]
    assert cell_id({"algo.rnd": True, "env.rnd": 1}) == "algo-rnd-true_env-rnd-1"


@pytest.mark.parametrize(
    "body, match",
    [
        ('base = "paper"\n[axes]\n"algo.rnd.enabled" = [true, false]\n', r"algo\.rnd is a value .* not a table"),
        ('base = "paper"\n[axes]\n"algo.rnd_typo" = [true]\n', r"unknown key\(s\) \['algo\.rnd_typo'\]"),
        ('base = "paper"\n[axes]\nseed = []\n', r"axis 'seed' = \[\] must be a non-empty list"),
        ('base = "nope"\n[axes]\nseed = [0]\n', r"base config 'nope': no .*nope\.toml; use one of"),
        (
            'base = "paper"\n[axes]\nseed = [0]\n[[evaluations]]\nname = "x"\nscenarios = ["scenario1"]\n'
            'backends = ["xplane"]\n',
            r"backend 'xplane' is not allowed",
        ),
    ],
)
def test_bad_sweep_files_fail_with_one_line(tmp_path, body, match):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(ConfigError, match=match) as e:
        load_sweep(p)
    assert "\n" not in str(e.value)


def test_failed_training_is_recorded_with_its_error(tmp_path):
    run = tmp_path / "cell"
    run.mkdir()
    (run / "cell.toml").write_text("name = 'broken'\n")  # no curriculum: the config cannot load
    res = train_cell(str(run), 0, "paper")
    assert res["ok"] is False and "curriculum" in res["error"]
    st = json.loads((run / "train.json").read_text())
    assert st["state"] == "failed" and "curriculum" in st["error"] and "Traceback" in st["traceback"]


def test_a_cell_trained_elsewhere_is_kept_unless_a_training_key_differs(tmp_path):
    """The finished-cell check ignores labels and provenance (``name``, ``description``, ``derived_from``:
    the latter holds the checkout's absolute paths, so a moved checkout or another clone must still resume),
    and refuses any key that changes training."""
    import dataclasses

    from harness.config import dump_toml, to_dict
    from harness.sweep import _temporary_toml, _write_cell_sources
    from harness.train import load_train_config

    spec = load_sweep(_write(tmp_path, batch_sizes=(128,)))
    (cell,) = expand_cells(spec)
    run = tmp_path / "out" / "cells" / cell.id
    run.mkdir(parents=True)
    with _temporary_toml(cell.data) as tmp:
        cfg = load_train_config(tmp, seed=cell.seed, budget=cell.budget)
    moved = dataclasses.replace(
        cfg, name="renamed", description="trained elsewhere", derived_from=["/elsewhere/x.toml"]
    )
    (run / "config.resolved.toml").write_text(dump_toml(to_dict(moved)))
    _write_cell_sources(spec, tmp_path / "out", [cell])  # accepted
    (run / "config.resolved.toml").write_text(dump_toml(to_dict(dataclasses.replace(moved, n_envs=16))))
    with pytest.raises(ConfigError, match=r"trained with another config \(differs in \['n_envs'\]\)"):
        _write_cell_sources(spec, tmp_path / "out", [cell])


def _sweep_cmd(sweep: Path, out: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "harness.cli",
        "sweep",
        str(sweep),
        "--out",
        str(out),
        "--num-cpus",
        "2",
        "--max-parallel",
        "1",
    ]


def _killpg(proc: subprocess.Popen) -> None:
    """SIGKILL the driver's whole process group (the embedded Ray's processes share it)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


# In the default suite: two embedded Ray start-ups and three tiny cells (117 s at nice 19 on the shared,
# busy 2-core machine; less when idle). On a machine so loaded that Ray's agents miss its fixed start-up
# deadline, the sweep command fails to start: run it again when the machine is quieter.
def test_sweep_killed_midway_and_rerun_trains_no_cell_twice(tmp_path):
    """Cells 128 and 64 train; 4096 exceeds the 256-sample rollout and fails; SIGKILL mid-cell-3, rerun."""
    # 240 stage-1 episodes: the third cell is still training when the poller sees its first periodic checkpoint
    sweep = _write(tmp_path, batch_sizes=(128, 4096, 64), e1=240)
    out = tmp_path / "out"
    first, failing, third = (out / "cells" / f"batch_size-{b}" for b in (128, 4096, 64))
    proc = subprocess.Popen(
        _sweep_cmd(sweep, out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO_ROOT, start_new_session=True
    )
    killed_at = None
    try:
        t0 = time.time()
        while time.time() - t0 < 900:  # a guard against a hang; seconds on an idle machine
            ev = first / "eval" / "smoke-pointmass-final" / "eval.json"
            latest = third / "checkpoints" / "latest.json"
            if ev.is_file() and json.loads(ev.read_text())["state"] == "done" and latest.is_file():
                ts = json.loads(latest.read_text())["timesteps"]
                if ts > 0:
                    os.kill(proc.pid, signal.SIGKILL)  # the driver dies without any cleanup
                    killed_at = ts
                    break
            if proc.poll() is not None:
                pytest.fail(f"sweep ended before the kill: {proc.stderr.read().decode()[-3000:]}")
            time.sleep(0.05)
        else:
            pytest.fail("the third cell never checkpointed within 900 s")
    finally:
        _killpg(proc)
    assert not (third / "final_policy.zip").exists(), "the kill came too late to interrupt the third cell"
    status = sweep_status(out).set_index("cell")
    assert status.loc["batch_size-128", "state"] == "done"
    assert status.loc["batch_size-4096", "state"] == "failed"
    assert "batch_size=4096 exceeds the rollout size" in status.loc["batch_size-4096", "error"]
    # interrupted: its heartbeat is fresh for up to STALE_AFTER_S (running), then it counts as pending
    assert status.loc["batch_size-64", "state"] in ("running", "pending")
    first_policy_mtime = (first / "final_policy.zip").stat().st_mtime_ns

    rerun = subprocess.Popen(
        _sweep_cmd(sweep, out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO_ROOT, start_new_session=True
    )
    try:
        _, err = rerun.communicate(timeout=900)
    finally:
        _killpg(rerun)  # and whatever of the embedded Ray outlived it
    assert rerun.returncode == 1, err.decode()[-3000:]  # 1: a cell failed (the others still ran)
    status = sweep_status(out).set_index("cell")
    assert list(status["state"]) == ["done", "failed", "done"]
    assert "done 2, running 0, failed 1, pending 0" in format_status(sweep_status(out))

    # none trained twice: the first cell was skipped, the third resumed from its checkpoint
    starts_first = json.loads((first / "train.json").read_text())["starts"]
    assert [s["mode"] for s in starts_first] == ["new"]
    assert (first / "final_policy.zip").stat().st_mtime_ns == first_policy_mtime
    assert json.loads((first / "eval" / "smoke-pointmass-final" / "eval.json").read_text())["attempts"] == 1
    starts_third = json.loads((third / "train.json").read_text())["starts"]
    modes = [s["mode"] for s in starts_third]
    # the rerun resumed it from its checkpoint; or (on a fast idle machine) the killed driver's Ray worker
    # outlived it for the second the tiny cell needed and finished it, and the rerun skipped it: trained once
    # either way, never started anew
    assert modes in (["new", "resume"], ["new"]), modes
    if modes == ["new", "resume"]:
        assert starts_third[1]["from_timesteps"] >= killed_at > 0
    eps = pd.read_csv(third / "episodes.csv")
    assert eps["episode"].tolist() == list(range(len(eps))) and eps["timesteps"].is_monotonic_increasing
    assert [s["mode"] for s in json.loads((failing / "train.json").read_text())["starts"]] == ["new", "new"]  # retried

    # one merged table with both trained cells, axis values as columns
    res = pd.read_parquet(out / "results.parquet")
    assert sorted(res["cell"].unique()) == ["batch_size-128", "batch_size-64"]
    assert sorted(res["algo.batch_size"].unique()) == [64, 128]
    assert set(res["case"]) == {"a"} and (res["trials"] == 2).all()
    assert {"success_rate", "ci_low", "ci_high", "train_wall_s", "train_timesteps", "eval_wall_s"} <= set(res.columns)
    assert (res["train_timesteps"] > 0).all() and res["ci_low"].le(res["success_rate"]).all()
    pd.testing.assert_frame_equal(pd.read_csv(out / "results.csv"), res, check_dtype=False)
    ep_all = pd.read_parquet(out / "episodes.parquet")
    assert set(ep_all["cell"]) == {"batch_size-128", "batch_size-64"}
    # failure reasons per cell: every failed trial of the merged evaluations, counted once, by reason
    why = pd.read_parquet(out / "reasons.parquet")
    for cell, r in res.groupby("cell"):
        w = why[why["cell"] == cell]
        assert w["failures"].sum() == (r["trials"] - r["successes"]).sum()
        assert (w["trials"] == r["trials"].sum()).all() and (w["algo.batch_size"] == r["algo.batch_size"].iloc[0]).all()
    assert "success" not in set(why["reason"])  # a failure that ended "success" skipped a subgoal
    # every cell is an ordinary run folder
    assert (third / "config.resolved.toml").is_file() and (third / "checkpoints" / "latest.json").is_file()


def test_a_training_task_checkpoints_and_stops_when_its_driver_dies(tmp_path):
    """The driver-watch: a cell trained for a driver process that then dies stops at a checkpoint,
    is recorded ``interrupted`` (pending again: the next run of the sweep resumes it), not failed."""
    write_tiny_config(tmp_path, episodes=(20_000, 20), checkpoint_interval_s=0.2)  # minutes: longer than the test
    run = tmp_path / "cell"
    run.mkdir()
    (run / "cell.toml").write_text(f'extends = "{(tmp_path / "tiny.toml").as_posix()}"\nname = "cell"\n')
    driver = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        threading.Timer(8.0, driver.kill).start()  # the "driver" dies while the cell trains (a zombie: not reaped)
        t0 = time.time()
        res = train_cell(str(run), 0, "paper", driver=(os.uname().nodename, driver.pid), poll_s=0.2)
    finally:
        driver.kill()
        driver.wait()
    assert time.time() - t0 < 120, "training did not stop after its driver died"
    assert res["ok"] is False and res["interrupted"] and "resume" in res["error"]
    st = json.loads((run / "train.json").read_text())
    assert st["state"] == "interrupted" and st["error"] is None
    from harness.sweep import task_state

    assert task_state(st) == "pending"
    latest = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert latest["timesteps"] >= 0 and not (run / "final_policy.zip").exists()  # stopped at a checkpoint
    assert sweep_mod._driver_alive((os.uname().nodename, os.getpid()))
    assert not sweep_mod._driver_alive((os.uname().nodename, driver.pid))  # reaped now: no such process
    assert sweep_mod._driver_alive(("another-host", driver.pid))  # not ours to judge
