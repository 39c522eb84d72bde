"""Fine-tuning a point-mass policy on JSBSim, and how the transfer gap closes as it goes.

* :func:`load_init_weights` starts a new model from a trained policy file (``train --init``):
  the actor-critic weights are copied in, the RND heads, optimiser and SIL replay start fresh.
* :func:`init_policy_overrides` reads the policy card's observation mode and network so the
  config fits the weights (the shipped policy's ``obs_mode`` is the one it was trained with).
* :func:`with_dynamics` switches a training config's backend (``train --dynamics jsbsim``; JSBSim
  gets two worker processes unless the config says otherwise).
* :func:`finetune_gap` (``uav-harness finetune-gap``) alternates fine-tuning chunks on JSBSim with
  evaluations of the current policy on both backends (the same missions and seeds on each) and
  writes the table ``gap.csv``, one row per chunk boundary: JSBSim steps trained so far, success
  on each backend with Wilson intervals, and the gap in points. The figure is drawn from that
  table by :mod:`harness.reporting.finetune` (no simulation there).

Fine-tuning trains on the last curriculum stage of the config (the paper's 4-goal missions bending
back to the start) with a few batched JSBSim aircraft; a chunk of 1e5 JSBSim steps is about
5 minutes of an idle 2-core machine for the f16 (``uav-harness bench env --dynamics jsbsim``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Sequence

from harness.atomic import atomic_path
from harness.config import ConfigError, data_file
from harness.stats import wilson_interval

#: Columns of ``gap.csv`` (one row per evaluation point).
GAP_COLUMNS = (
    "jsbsim_steps",
    "policy",
    "trials",
    "pointmass_successes",
    "pointmass_success",
    "pointmass_ci_low",
    "pointmass_ci_high",
    "jsbsim_successes",
    "jsbsim_success",
    "jsbsim_ci_low",
    "jsbsim_ci_high",
    "gap_points",
    "train_wall_s",
    "eval_wall_s",
)


def init_policy_file(policy_path: str | Path) -> Path:
    """The file ``--init`` names: ``shipped`` is the packaged policy; anything else must be a file."""
    from harness.policies import shipped_policy_path

    p = shipped_policy_path() if str(policy_path) == "shipped" else Path(policy_path)
    if str(policy_path) and p.is_dir():
        from harness.policies import policy_fix_for_folder

        raise ConfigError(f"--init {str(policy_path)!r} is a folder, not a policy file; {policy_fix_for_folder(p)}")
    if not p.is_file():
        raise ConfigError(
            f"--init {str(policy_path)!r} is not a policy file; give a trained policy "
            f"(runs/NAME/final_policy.zip) or 'shipped'"
        )
    return p


def load_init_state(policy_path: str | Path, sha256: str = "") -> dict:
    """The weights (``state_dict``) of the ``--init`` policy file, or a one-line ConfigError naming it.

    With ``sha256`` (recorded in the run's resolved config when it was made) a file whose bytes
    changed since is refused: ``shipped`` and a path name a file, not its content, and a fine-tuning
    run is only reproduced from the same weights. :meth:`harness.train.Trainer.create` and
    :func:`finetune_gap` call it before making their folder, so a bad file leaves nothing behind.
    """
    from harness.algos import load_policy
    from harness.provenance import file_sha256

    p = init_policy_file(policy_path)
    if sha256 and (found := file_sha256(p)) != sha256:
        raise ConfigError(
            f"--init {str(policy_path)!r} ({p}) is not the file this config was made with (sha256 "
            f"{found[:12]}... != init_policy_sha256 {sha256[:12]}...); give that file, or clear "
            f"init_policy_sha256 to fine-tune from this one"
        )
    try:
        return load_policy(p).state_dict()
    except Exception as e:  # noqa: BLE001 - any unpickling/format problem: the file is not a policy
        from harness.policies import not_a_policy

        raise ConfigError(
            f"--init {str(policy_path)!r} {not_a_policy(p, e)}; give a trained policy (runs/NAME/final_policy.zip) "
            f"or 'shipped'"
        ) from e


def load_init_weights(model, policy_path: str | Path, sha256: str = "", state: dict | None = None) -> None:
    """Copy the actor-critic weights of ``policy_path`` (an exported policy or checkpoint) into ``model``.

    Every weight of the file must exist in ``model.policy`` with the same shape (same
    observation mode, action space and ``net_arch``); the model's RND target/predictor and
    intrinsic value head keep their fresh initialisation. ``sha256``: see :func:`load_init_state`.
    ``state``: that file's weights as :func:`load_init_state` returned them (already checked), so
    the file is not read twice; ``None`` reads it.
    """
    p = init_policy_file(policy_path)
    src = state if state is not None else load_init_state(policy_path, sha256)
    dst = model.policy.state_dict()
    bad = [
        f"{k} {tuple(v.shape)} vs {tuple(dst[k].shape) if k in dst else 'missing'}"
        for k, v in src.items()
        if k not in dst or dst[k].shape != v.shape
    ]
    if bad:
        raise ConfigError(
            f"--init {str(p)!r} does not fit this config's network ({'; '.join(bad[:3])}); use the "
            f"config the policy was trained with (same obs_mode and algo.net_arch)"
        )
    model.policy.load_state_dict(src, strict=False)


def init_policy_overrides(policy_path: str | Path) -> tuple[dict, dict]:
    """(env overrides, algo overrides) that make a config fit the policy file: its card's ``obs_mode``
    and ``algo.net_arch`` (the weights only load into the same observation and network); ``({}, {})``
    when the policy has no card."""
    from harness.policies import _read_card  # a malformed card is a one-line ConfigError naming it

    card = _read_card(init_policy_file(policy_path))
    if card is None:
        return {}, {}
    env = {"obs_mode": card["obs_mode"]} if card.get("obs_mode") else {}
    arch = (card.get("algo") or {}).get("net_arch")
    return env, ({"net_arch": tuple(int(w) for w in arch)} if arch else {})


def with_dynamics(env: dict, dynamics: str, n_workers: int = 2) -> dict:
    """Training ``[env]`` overrides with the backend replaced; JSBSim gets ``n_workers`` worker processes
    unless ``backend_options`` already names them."""
    out = {**env, "dynamics": dynamics}
    if dynamics == "jsbsim":
        out["backend_options"] = {"n_workers": n_workers, **dict(env.get("backend_options") or {})}
    else:
        out.pop("backend_options", None)
    return out


def _row(steps: int, policy: Path, runs: dict, train_wall_s: float, eval_wall_s: float) -> dict:
    row: dict = {
        "jsbsim_steps": steps,
        "policy": str(policy),
        "train_wall_s": round(train_wall_s, 1),
        "eval_wall_s": round(eval_wall_s, 1),
    }
    for backend, tdf in runs.items():
        k, n = int(tdf["success"].sum()), len(tdf)
        lo, hi = wilson_interval(k, n)
        row.update(
            {
                f"{backend}_successes": k,
                f"{backend}_success": k / n,
                f"{backend}_ci_low": float(lo),
                f"{backend}_ci_high": float(hi),
                "trials": n,
            }
        )
    row["gap_points"] = 100.0 * (row["pointmass_success"] - row["jsbsim_success"])
    return row


def _write_table(path: Path, rows: list[dict]) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(GAP_COLUMNS))
        w.writeheader()
        w.writerows(rows)


def finetune_gap(
    init: str,
    out: str | Path,
    *,
    config: str | Path = "curriculum/finetune_full.toml",
    chunks: int = 5,
    chunk_steps: int = 100_000,
    n_envs: int | None = None,
    workers: int = 2,
    scenarios: Sequence[str] | None = ("scenario1", "scenario2"),
    trials: int = 10,
    seed: int = 0,
    random_missions: Sequence[str] = (),
    random_n: int = 30,
    progress: bool = True,
) -> Path:
    """Fine-tune ``init`` on JSBSim in ``chunks`` chunks of ``chunk_steps`` env steps; evaluate before the
    first and after every chunk on both backends; return the path of ``OUT/gap.csv`` (and draw ``gap.png``).
    ``random_missions`` adds presets of ``curriculum/random_missions.toml`` (``random_n`` missions per subgoal
    count, one trial each, the same missions at every evaluation); the table pools every trial flown.

    Layout of ``out``: ``config.resolved.toml`` (the training config used), ``policies/steps_<N>.zip``
    (the policy after N JSBSim steps; ``steps_0`` is ``init``), ``eval/steps_<N>/<backend>/`` (evaluation
    folders of ``docs/data-contracts.md``), ``gap.csv``, ``gap.png``.
    """
    from harness.algos import build_model, export_policy
    from harness.algos.ppo import set_compute_threads
    from harness.config import dump_toml, to_dict
    from harness.curriculum import StageSampler
    from harness.envs.goal_env import make_env_config
    from harness.envs.vec_env import UAVGoalVecEnv
    from harness.evaluate import evaluate_policy_to
    from harness.missionscale import ScaledSampler, mission_scale, scale_env_config
    from harness.policies import card_path
    from harness.provenance import file_sha256
    from harness.reporting.finetune import plot_gap
    from harness.train import load_train_config

    if chunks < 0 or chunk_steps < 1 or trials < 1:
        raise ConfigError(f"need chunks >= 0, chunk_steps >= 1, trials >= 1; got {chunks}, {chunk_steps}, {trials}")
    cfg = load_train_config(data_file(config), seed=seed)  # curriculum/NAME from any folder
    set_compute_threads(cfg.algo.torch_threads)  # before torch's first operation, as Trainer.create
    init_state = load_init_state(init)  # a file that is not a policy fails here, before OUT is made
    env_over, algo_over = init_policy_overrides(init)
    cfg = dataclasses.replace(
        cfg,
        env=with_dynamics({**cfg.env, **env_over}, "jsbsim", workers),
        init_policy=str(init),
        init_policy_sha256=file_sha256(init_policy_file(init)),
        n_envs=n_envs or cfg.n_envs,
        algo=dataclasses.replace(cfg.algo, **algo_over),
    )
    out = Path(out)
    (out / "policies").mkdir(parents=True, exist_ok=True)
    (out / "config.resolved.toml").write_text(dump_toml(to_dict(cfg)))
    stage = cfg.curriculum.stages[-1]
    ref = make_env_config(cfg.env)  # reference geometry: the sampler draws there, ScaledSampler maps
    sampler = ScaledSampler(
        StageSampler(stage, cfg.curriculum.candidates, start=ref.start, world=ref.world), mission_scale(ref.aircraft)
    )
    env_cfg = scale_env_config(make_env_config(cfg.env, max_episode_steps=stage.max_episode_steps))
    venv = UAVGoalVecEnv(cfg.n_envs, mission=sampler, config=env_cfg, seed=seed)
    rows: list[dict] = []
    try:
        model = build_model(venv, cfg.algo, seed=seed)
        load_init_weights(model, init, state=init_state)
        steps, train_wall = 0, 0.0
        for k in range(chunks + 1):
            if k > 0:
                t0 = time.perf_counter()
                model.learn(total_timesteps=chunk_steps, reset_num_timesteps=False)
                train_wall += time.perf_counter() - t0
                steps = int(model.num_timesteps)
            pol = export_policy(model, out / "policies" / f"steps_{steps}.zip")
            card_path(pol).write_text(
                json.dumps(
                    {
                        "policy": f"finetune_{steps}",
                        "obs_mode": env_cfg.obs_mode,
                        "aircraft": env_cfg.aircraft,
                        "init": str(init),
                        "jsbsim_steps": steps,
                        "config": cfg.name,
                    },
                    indent=2,
                )
            )
            t0 = time.perf_counter()
            runs = {}
            for backend in ("pointmass", "jsbsim"):
                run = evaluate_policy_to(
                    out / "eval" / f"steps_{steps}" / backend,
                    str(pol),
                    backend,
                    scenarios=list(scenarios) if scenarios else [],
                    trials=trials,
                    seed=seed,
                    random_missions=list(random_missions),
                    random_n=random_n,
                    random_trials=1,
                    label=f"finetune_{steps}",
                    aircraft=env_cfg.aircraft,
                    workers=workers,
                    record_trajectories=False,
                    progress=False,
                )
                runs[backend] = run.trials
            rows.append(_row(steps, pol, runs, train_wall, time.perf_counter() - t0))
            _write_table(out / "gap.csv", rows)
            plot_gap(out / "gap.csv", out / "gap.png")
            if progress:
                r = rows[-1]
                print(
                    f"  {steps:>9,} JSBSim steps: point mass {r['pointmass_success']:.1%}, JSBSim "
                    f"{r['jsbsim_success']:.1%}, gap {r['gap_points']:+.1f} points ({r['trials']} trials each; "
                    f"train {train_wall:.0f} s, eval {r['eval_wall_s']:.0f} s)",
                    file=sys.stderr,
                    flush=True,
                )
    finally:
        venv.close()
    return out / "gap.csv"
