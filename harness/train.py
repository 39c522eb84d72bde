"""Training runs: config -> batched envs -> PPO(+RND+SIL) -> curriculum -> run folder; resumable.

``uav-harness train --config curriculum/paper.toml --run-dir runs/NAME --seed S [--budget quick]``
``uav-harness train --resume runs/NAME``

Run folder (``docs/data-contracts.md``)::

    config.resolved.toml     complete, sorted, self-contained config (seed and budget applied, no `extends`)
    episodes.csv             one row per finished episode
    run.lock                 fcntl lock of the one process writing the folder (its pid)
    tb/                      TensorBoard logs (SB3 losses + curriculum/*)
    checkpoints/latest.json  pointer to the newest complete checkpoint (for people; resume scans the folders)
    checkpoints/ckpt_<steps>[_tag]/{model.zip, trainer_state.json, torch_rng.pt}
    checkpoints/damaged/     checkpoints a resume could not use (kept, never deleted)
    policies/<stage>.zip     the policy at the end of each stage (Figure 14 evaluations)
    final_policy.zip         the final policy (+ final_policy.card.json)

Checkpoints are taken before training starts (``start``), at the start of a rollout (after
the previous PPO/SIL/RND update): the first after ``min(first_checkpoint_s,
checkpoint_interval_s)``, then every ``checkpoint_interval_s`` of wall-clock, at every stage
boundary, and when SIGINT/SIGTERM asks the run to stop (then :meth:`Trainer.run` raises
:class:`TrainingInterrupted` and the command exits 128 + the signal). A checkpoint is
written into a temporary folder that is renamed into place, then ``latest.json`` is
replaced atomically, so a kill at any moment leaves the previous checkpoint intact.

What resume restores: networks, optimisers, RND normalisers and the SIL replay
(``PPORNDSIL.save``), curriculum position and recent outcomes, episode counters, the
per-env mission generators, numpy's and torch's global RNG states. What it rebuilds: the
episodes in flight at the checkpoint are discarded and the envs reset (their generators
continue), so a resumed run is deterministic but not bit-identical to an uninterrupted one
(except from the ``start`` checkpoint, which replays the uninterrupted run exactly). Resume
uses the newest intact checkpoint (damaged ones move to ``checkpoints/damaged/`` with a
warning), and only then cuts ``episodes.csv`` to the rows that checkpoint covers.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import shutil
import signal
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from harness import __version__
from harness.algos.config import AlgoConfig
from harness.atomic import atomic_path, atomic_write_text
from harness.config import (
    SEED_MAX,
    ConfigError,
    RunInterrupted,
    check_plain_name,
    dump_toml,
    from_mapping,
    load_toml,
    repo_relative,
    require,
    to_dict,
)
from harness.curriculum import CurriculumConfig, CurriculumState, StageSampler
from harness.envs.goal_env import make_env_config
from harness.policies import card_path
from harness.provenance import provenance
from harness.runfolder import (
    RUN_CONFIG_NAME,
    SET_ASIDE_DIR,
    DamagedCheckpoint,
    RunLock,
    checkpoint_candidates,
    episode_rows,
    fsync_file,
    is_training_run,
    read_trainer_state,
    remove_partial_checkpoints,
    set_aside,
    truncate_episodes,
    warn,
)

if TYPE_CHECKING:  # torch and the env are imported where they are first needed
    from harness.algos import PPORNDSIL
    from harness.envs.missions import MissionSampler
    from harness.envs.vec_env import UAVGoalVecEnv

#: Bump when the checkpoint layout changes; older run folders then fail to resume with a reason.
CHECKPOINT_FORMAT = 1

EPISODE_COLUMNS = [
    "episode",
    "timesteps",
    "wall_s",
    "stage",
    "stage_index",
    "success",
    "subgoals_reached",
    "n_goals",
    "return",
    "length",
    "termination_reason",
]


def extra_episode_columns(config: "TrainConfig") -> tuple[str, ...]:
    """Columns ``episodes.csv`` adds after :data:`EPISODE_COLUMNS` for this config: the drawn
    per-episode values (:data:`harness.randomize.EPISODE_PARAMETER_COLUMNS`) when ``[env.randomize]``
    is on, none otherwise (so a calm run's file is exactly what it always was)."""
    from harness.randomize import EPISODE_PARAMETER_COLUMNS

    return EPISODE_PARAMETER_COLUMNS if make_env_config(config.env).randomize.enabled else ()


def episode_header(config: "TrainConfig") -> list[str]:
    """The header of ``episodes.csv`` for a run of ``config``."""
    return EPISODE_COLUMNS + list(extra_episode_columns(config))


@dataclass(frozen=True)
class TrainConfig:
    """A training run: env overrides, algorithm, curriculum and run-time settings."""

    name: str
    curriculum: CurriculumConfig
    description: str = ""
    n_envs: int = 256  #: batched aircraft
    checkpoint_interval_s: float = 300.0  #: wall-clock checkpoint interval
    first_checkpoint_s: float = 60.0  #: the first periodic checkpoint comes after min(this, the interval)
    budgets: dict = field(default_factory=lambda: {"paper": 1.0})  #: name -> episode-budget factor
    only_stages: tuple[str, ...] = ()  #: train only these stages (empty: all); the baseline uses ["stage1"]
    env: dict = field(default_factory=dict)  #: harness.envs.EnvConfig overrides
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    seed: int = 0
    budget: str = "paper"  #: the budget applied (a key of ``budgets`` or a number)
    budget_scale: float = 1.0  #: the factor applied to the stage budgets of ``curriculum``
    #: the config files this one was resolved from, most derived first (informational: a resolved
    #: config is complete and never follows them again)
    derived_from: tuple[str, ...] = ()
    #: policy file the networks start from (``--init``, fine-tuning; empty: fresh networks)
    init_policy: str = ""
    #: SHA-256 of that file when the run's config was made (``with_overrides``); a changed file is refused
    init_policy_sha256: str = ""

    def validate(self) -> None:
        check_plain_name(
            "config name", self.name, "it names the run's policies (cards, tables) and may become a folder name"
        )
        require(self.n_envs >= 1, f"n_envs={self.n_envs} must be >= 1")
        require(self.checkpoint_interval_s > 0, f"checkpoint_interval_s={self.checkpoint_interval_s} must be > 0")
        require(self.first_checkpoint_s > 0, f"first_checkpoint_s={self.first_checkpoint_s} must be > 0")
        require(
            0 <= self.seed <= SEED_MAX,
            f"seed={self.seed} is not allowed: it must be an integer in [0, {SEED_MAX}] (the seeds numpy accepts); "
            f"set e.g. seed = 0, or give --seed",
        )
        names = [s.name for s in self.curriculum.stages]
        for s in self.only_stages:
            require(s in names, f"only_stages entry {s!r} is not a stage of the curriculum; stages: {names}")
        world = make_env_config(self.env).world  # validates the env overrides
        self.curriculum.check_world(world)
        check_budgets(self.budgets)


def check_budgets(budgets: object) -> dict[str, float]:
    """The ``[budgets]`` table (name -> positive factor on every stage's episode budget), checked."""
    if not isinstance(budgets, dict):
        raise ConfigError(f"budgets={budgets!r} must be a table: [budgets] NAME = FACTOR, e.g. quick = 0.1")
    for name, factor in budgets.items():
        ok = isinstance(factor, (int, float)) and not isinstance(factor, bool) and math.isfinite(factor) and factor > 0
        require(ok, f"budgets.{name}={factor!r} must be a positive number (the factor on every stage's episode budget)")
    return dict(budgets)


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _load_with_extends(p: Path, chain: tuple[Path, ...] = ()) -> tuple[dict, tuple[Path, ...]]:
    """The TOML at ``p`` merged over the configs it ``extends`` (paths relative to its folder).

    Returns the merged data (without ``extends``) and the chain of files, most derived first.
    """
    if p.resolve() in {c.resolve() for c in chain}:
        raise ConfigError(f"config {str(chain[0])!r}: `extends` loops back to {str(p)!r}; remove the cycle")
    data = load_toml(p)
    chain = chain + (p,)
    if "extends" not in data:
        return data, chain
    ext = data.pop("extends")
    if not isinstance(ext, str) or not ext:
        if ext == "":
            return data, chain  # resolved configs of older versions wrote `extends = ""`
        raise ConfigError(f"config {str(p)!r}: extends={ext!r} must be the path of a base config TOML")
    base_path = Path(ext) if Path(ext).is_absolute() else p.parent / ext
    if not base_path.is_file():
        raise ConfigError(
            f"config {str(p)!r}: extends = {ext!r} but {str(base_path)!r} does not exist; give a path "
            f"relative to the config's folder or an absolute one"
        )
    base, chain = _load_with_extends(base_path, chain)
    return _merge(base, data), chain


def load_train_config(path: str | Path, seed: int | None = None, budget: str | None = None) -> TrainConfig:
    """Load a training TOML (following ``extends``), apply seed and budget, validate.

    The result is self-contained: ``to_dict`` of it (``config.resolved.toml``) holds every
    value and no ``extends``; ``derived_from`` records the files it came from.
    """
    p = Path(path)
    data, chain = _load_with_extends(p)
    if len(chain) > 1 or "derived_from" not in data:
        data["derived_from"] = [str(c) for c in chain]
    if seed is not None:
        data["seed"] = seed
    if budget is not None:
        try:
            budgets = check_budgets(data.get("budgets", {"paper": 1.0}))
        except ConfigError as e:
            raise ConfigError(f"config {str(p)!r}: {e}") from None
        try:
            scale = float(budgets[budget] if budget in budgets else budget)
        except (TypeError, ValueError):
            scale = math.nan
        if not (math.isfinite(scale) and scale > 0):
            raise ConfigError(
                f"--budget {budget!r} is not allowed: use one of {sorted(budgets)} or a positive factor "
                f"on every stage's episode budget (e.g. 0.1)"
            )
        data["budget"], data["budget_scale"] = budget, scale
    try:
        cfg = from_mapping(TrainConfig, data)
    except ConfigError as e:
        raise ConfigError(f"config {str(p)!r}: {e}") from None
    cur = cfg.curriculum
    if cfg.only_stages:
        cur = replace(cur, stages=tuple(s for s in cur.stages if s.name in cfg.only_stages))
    if budget is not None:
        cur = cur.scaled(cfg.budget_scale)
    return replace(cfg, curriculum=cur, only_stages=())


def load_resolved_config(path: str | Path) -> TrainConfig:
    """Load a run's ``config.resolved.toml`` as it is: complete, never following ``extends``.

    Resolved configs written before ``derived_from`` existed kept the base config's
    ``extends`` (``""`` for curriculum/paper.toml, ``"paper.toml"`` for baseline.toml); the
    values are complete, so the key is read as information only.
    """
    p = Path(path)
    data = load_toml(p)
    ext = data.pop("extends", None)
    if ext and "derived_from" not in data:
        data["derived_from"] = [str(ext)]
    try:
        return from_mapping(TrainConfig, data)
    except ConfigError as e:
        raise ConfigError(f"config {str(p)!r}: {e}") from None


def warn_if_no_cuda(device: str) -> None:
    """Warn (one line) when ``algo.device`` asks for CUDA on a machine without it: SB3 then trains on the CPU
    without a word. A warning, not an error: a run trained on a GPU machine must still resume on a CPU one."""
    if device.split(":")[0] != "cuda":
        return
    import torch

    if not torch.cuda.is_available():
        warn(
            f"algo.device = {device!r} but this machine has no CUDA device (torch.cuda.is_available() is False), "
            f'so the run trains on the CPU; set algo.device = "cpu" (or "auto") to train there without this warning'
        )


class TrainingInterrupted(RunInterrupted):
    """SIGINT/SIGTERM stopped training after a checkpoint; the message says how to resume."""


class Trainer:
    """Owns one run folder (under its :class:`~harness.runfolder.RunLock`); :meth:`run` trains to the end.

    Build it with :meth:`create` (new run) or :meth:`resume` (continue from the newest
    intact checkpoint). SIGINT/SIGTERM during :meth:`run` (or :meth:`request_stop`) end
    training at the next safe point, the start of a rollout, with a checkpoint, and
    :meth:`run` then raises :class:`TrainingInterrupted`.
    """

    def __init__(
        self, config: TrainConfig, run_dir: str | Path, progress: bool = True, lock: RunLock | None = None
    ) -> None:
        self.config = config
        self.run_dir = Path(run_dir)
        self.progress = progress
        self.lock = lock
        self.state = CurriculumState(config.curriculum)
        self.timesteps = 0
        self.wall_s = 0.0
        self.episodes_logged = 0
        #: info keys logged after EPISODE_COLUMNS in episodes.csv (the randomised values; empty when off)
        self.extra_episode_columns = extra_episode_columns(config)
        self.model: PPORNDSIL | None = None
        self.venv: UAVGoalVecEnv | None = None
        self.already_finished = False  #: resume found a finished run with its final policy: nothing to do
        self.stop_signal: int | None = None  #: set by SIGINT/SIGTERM: checkpoint and stop at the next safe point
        self.last_checkpoint: Path | None = None
        #: the ``--init`` weights :meth:`create` loaded to check them, used once by :meth:`_setup_new`
        self._init_state: dict | None = None
        warn_if_no_cuda(config.algo.device)

    # -- construction --------------------------------------------------------------------
    @classmethod
    def create(cls, config: TrainConfig, run_dir: str | Path, progress: bool = True) -> "Trainer":
        """Start a new run in ``run_dir`` (created if needed): resolved config, CSV header, lock."""
        run = Path(run_dir)
        if run.exists() and not run.is_dir():
            raise ConfigError(f"--run-dir {str(run)!r} is a file, not a folder; choose a new folder such as runs/NAME")
        if config.init_policy:  # a file that is not that policy fails now, not after the folder, envs and model
            from harness.algos.ppo import set_compute_threads
            from harness.finetune import load_init_state

            # torch's first operation must run at the config's thread count: loading the policy at the default
            # count first changed every later result of the run (tests/test_finetune.py)
            set_compute_threads(config.algo.torch_threads)
            init_state = load_init_state(config.init_policy, config.init_policy_sha256)
        run.mkdir(parents=True, exist_ok=True)
        lock = RunLock(run).acquire()
        try:
            if checkpoint_candidates(run / "checkpoints") or (run / "checkpoints" / "latest.json").exists():
                raise ConfigError(
                    f"run folder {str(run)!r} already holds a run; continue it with "
                    f"`uav-harness train --resume {run}` or choose a new --run-dir"
                )
            atomic_write_text(run / "config.resolved.toml", dump_toml(to_dict(config)))
            with atomic_path(run / "episodes.csv") as tmp, open(tmp, "w", newline="") as f:
                csv.writer(f).writerow(episode_header(config))
        except BaseException:
            lock.release()
            raise
        trainer = cls(config, run, progress, lock=lock)
        if config.init_policy:
            trainer._init_state = init_state  # checked above: _setup_new copies these weights, not a second load
        return trainer

    @classmethod
    def resume(cls, run_dir: str | Path, progress: bool = True) -> "Trainer":
        """Continue the run in ``run_dir`` from its newest intact checkpoint.

        Damaged checkpoints (a missing or unreadable file) are moved to
        ``checkpoints/damaged/`` with a warning and the next older one is used; only then
        is ``episodes.csv`` cut back to the rows that checkpoint covers. A folder killed
        before its first checkpoint starts over from its ``config.resolved.toml``. A
        finished run with its final policy comes back with :attr:`already_finished` set.
        """
        run = Path(run_dir)
        if not run.is_dir():
            raise ConfigError(
                f"run folder {str(run)!r} does not exist; give the --run-dir of an earlier "
                f"`uav-harness train --config ...`"
            )
        if not is_training_run(run):
            raise ConfigError(
                f"{str(run)!r} is not a training run folder (no {RUN_CONFIG_NAME}); give the "
                f"--run-dir of an earlier `uav-harness train --config ...`"
            )
        lock = RunLock(run).acquire()
        try:
            t = cls(load_resolved_config(run / "config.resolved.toml"), run, progress, lock=lock)
            t._resume_from_checkpoints()
        except BaseException:
            lock.release()
            raise
        return t

    def _resume_from_checkpoints(self) -> None:
        ck_root = self.run_dir / "checkpoints"
        remove_partial_checkpoints(ck_root)
        csv_path = self.run_dir / "episodes.csv"
        candidates = checkpoint_candidates(ck_root)
        if not candidates:
            if (ck_root / SET_ASIDE_DIR).is_dir() or (ck_root / "latest.json").exists():
                raise ConfigError(
                    f"run folder {str(self.run_dir)!r} has no intact checkpoint left (see "
                    f"{str(ck_root / SET_ASIDE_DIR)!r}); start a new run with --config ... --run-dir NEW"
                )
            warn(
                f"{self.run_dir} has no checkpoint yet (stopped before the first one); starting it over "
                f"from its config.resolved.toml"
            )
            with atomic_path(csv_path) as tmp, open(tmp, "w", newline="") as f:
                csv.writer(f).writerow(episode_header(self.config))
            return
        n_rows = episode_rows(csv_path, episode_header(self.config))
        for ckpt in candidates:
            try:
                tstate = read_trainer_state(ckpt, CHECKPOINT_FORMAT, __version__)
                covered = int(tstate["episodes_logged"])
                if covered > n_rows:
                    raise DamagedCheckpoint(f"it covers {covered} episodes but episodes.csv holds only {n_rows}")
                self.state.load_state_dict(tstate["curriculum"])
                if self.state.finished and (self.run_dir / "final_policy.zip").is_file():
                    self._restore_counters(tstate)
                    self.already_finished = True
                else:
                    self._restore(ckpt, tstate)
            except DamagedCheckpoint as e:
                set_aside(ckpt, str(e))
                continue
            break
        else:
            raise ConfigError(
                f"run folder {str(self.run_dir)!r} has no intact checkpoint left (all moved to "
                f"{str(ck_root / SET_ASIDE_DIR)!r}); start a new run with --config ... --run-dir NEW"
            )
        dropped = truncate_episodes(csv_path, self.episodes_logged)
        if dropped:
            print(
                f"uav-harness train: resuming from {ckpt.name}: dropped {dropped} episodes.csv rows logged after it",
                file=sys.stderr,
            )
        self.last_checkpoint = ckpt
        atomic_write_text(ck_root / "latest.json", json.dumps({"checkpoint": ckpt.name, "timesteps": self.timesteps}))

    def _stage(self):
        """The current stage, or the last one once the curriculum is finished."""
        st = self.state
        return st.stage if not st.finished else self.config.curriculum.stages[-1]

    def _stage_env_config(self):
        from harness.missionscale import scale_env_config  # the aircraft's [missions] (identity for the f16)

        return scale_env_config(make_env_config(self.config.env, max_episode_steps=self._stage().max_episode_steps))

    def stage_sampler(self) -> MissionSampler:
        """The mission sampler of the current stage (the last one once the curriculum is finished).

        Stages are drawn in the reference (f16) geometry; another airframe's missions are mapped by
        its ``[missions]`` table (:class:`harness.missionscale.ScaledSampler`).
        """
        from harness.missionscale import ScaledSampler, mission_scale

        env_cfg = make_env_config(self.config.env)
        sampler = StageSampler(
            self._stage(), self.config.curriculum.candidates, start=env_cfg.start, world=env_cfg.world
        )
        scale = mission_scale(env_cfg.aircraft)
        return sampler if scale.is_identity else ScaledSampler(sampler, scale)

    def apply_stage(self, venv) -> None:
        """Push the current stage into ``venv`` (its missions for future episodes and its time limit)
        and into the model (its entropy bonus and learning rate)."""
        venv.set_sampler(self.stage_sampler())
        venv.set_max_episode_steps(self._stage().max_episode_steps)
        self._apply_stage_algo()

    def _apply_stage_algo(self) -> None:
        """The current stage's ``ent_coef_scale`` / ``learning_rate_scale`` times the ``[algo]`` values.

        The learning-rate schedule is replaced only when the rate changes, so a curriculum without
        the factors trains (and checkpoints) exactly as before; a resumed model gets its stage's
        values again.
        """
        from stable_baselines3.common.utils import ConstantSchedule

        assert self.model is not None, "_apply_stage_algo needs a set-up trainer"
        stage, algo = self._stage(), self.config.algo
        self.model.ent_coef = algo.ent_coef * stage.ent_coef_scale
        lr = algo.learning_rate * stage.learning_rate_scale
        if self.model.learning_rate != lr:
            self.model.learning_rate = lr
            self.model.lr_schedule = ConstantSchedule(lr)

    def _build_env(self, seed: int | None):
        from harness.envs.vec_env import UAVGoalVecEnv

        return UAVGoalVecEnv(
            self.config.n_envs, mission=self.stage_sampler(), config=self._stage_env_config(), seed=seed
        )

    def _setup_new(self) -> None:
        from harness.algos import build_model

        self.venv = self._build_env(self.config.seed)
        self.model = build_model(
            self.venv, self.config.algo, seed=self.config.seed, tensorboard_log=str(self.run_dir / "tb")
        )
        if self.config.init_policy:  # fine-tuning: start from a trained policy's actor-critic
            from harness.finetune import load_init_weights

            state, self._init_state = self._init_state, None
            load_init_weights(self.model, self.config.init_policy, self.config.init_policy_sha256, state=state)

    def _restore_counters(self, tstate: dict) -> None:
        self.timesteps, self.wall_s = int(tstate["timesteps"]), float(tstate["wall_s"])
        self.episodes_logged = int(tstate["episodes_logged"])

    def _restore(self, ckpt: Path, tstate: dict) -> None:
        """Networks, optimisers, replay, env generators and global RNGs from ``ckpt`` (episodes.csv untouched).

        Raises :class:`DamagedCheckpoint` when a file cannot be loaded.
        """
        import torch

        from harness.algos import PPORNDSIL, set_compute_threads

        set_compute_threads(self.config.algo.torch_threads)  # as build_model: a resumed run sums as the original
        self.venv = self._build_env(None)
        try:
            self.model = PPORNDSIL.load(ckpt / "model.zip", env=self.venv, device=self.config.algo.device)
            torch_rng = torch.load(ckpt / "torch_rng.pt")
            numpy_rng = _np_state_from_json(tstate["numpy_rng"])
        except Exception as e:  # noqa: BLE001 - any unpickling or shape problem means this checkpoint is unusable
            self.venv.close()
            self.venv, self.model = None, None
            raise DamagedCheckpoint(f"cannot load it: {type(e).__name__}: {e}") from e
        # after load: SB3's load re-seeds the env for its next reset; the checkpoint's streams win. The start
        # checkpoint was taken before the first reset (no streams yet): the env then starts from the run's seed.
        if tstate["env_rng_states"]:
            self.venv.set_rng_states(tstate["env_rng_states"])
        else:
            self.venv.seed(self.config.seed)
        self.model.tensorboard_log = str(self.run_dir / "tb")
        np.random.set_state(numpy_rng)
        torch.set_rng_state(torch_rng)
        self._restore_counters(tstate)

    # -- checkpoints ---------------------------------------------------------------------
    def save_checkpoint(self, tag: str = "") -> Path:
        """Write a complete checkpoint atomically and point ``latest.json`` at it."""
        import torch

        ck_root = self.run_dir / "checkpoints"
        ck_root.mkdir(exist_ok=True)
        csv_path = self.run_dir / "episodes.csv"
        if csv_path.is_file():
            fsync_file(csv_path)  # the rows this checkpoint covers are on disk before it exists
        name = f"ckpt_{self.timesteps:012d}" + (f"_{tag}" if tag else "")
        final = ck_root / name
        tmp = ck_root / f".{name}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        assert self.model is not None and self.venv is not None, "save_checkpoint needs a set-up trainer"
        self.model.save(tmp / "model.zip")
        torch.save(torch.get_rng_state(), tmp / "torch_rng.pt")
        tstate = {
            "format": CHECKPOINT_FORMAT,
            "harness_version": __version__,
            "timesteps": self.timesteps,
            "wall_s": self.wall_s,
            "episodes_logged": self.episodes_logged,
            "curriculum": self.state.state_dict(),
            "env_rng_states": self.venv.rng_states(),
            "numpy_rng": _np_state_to_json(np.random.get_state()),
        }
        (tmp / "trainer_state.json").write_text(json.dumps(tstate))
        for f in tmp.iterdir():
            fsync_file(f)
        if final.exists():
            shutil.rmtree(final)
        os.rename(tmp, final)
        atomic_write_text(ck_root / "latest.json", json.dumps({"checkpoint": name, "timesteps": self.timesteps}))
        self._prune(ck_root, keep=name)
        self.last_checkpoint = final
        return final

    @staticmethod
    def _prune(ck_root: Path, keep: str, n_keep: int = 2) -> None:
        """Keep stage-boundary checkpoints, the newest ``n_keep`` periodic ones and ``keep``."""
        periodic = sorted(p for p in ck_root.glob("ckpt_*") if p.is_dir() and p.name.count("_") == 1)
        for p in periodic[:-n_keep]:
            if p.name != keep:
                shutil.rmtree(p, ignore_errors=True)

    def export_stage_policy(self, stage_name: str) -> Path:
        from harness.algos import export_policy

        (self.run_dir / "policies").mkdir(exist_ok=True)
        path = self.run_dir / "policies" / f"{stage_name}.zip"
        assert self.model is not None, "export_stage_policy needs a set-up trainer"
        export_policy(self.model, path)
        self._write_card(path, stage_name)
        return path

    def _write_card(self, policy_path: Path, stage_name: str) -> None:
        env_cfg = make_env_config(self.config.env)
        card = {
            "policy": self.config.name,
            "stage": stage_name,
            "config": self.config.name,
            "seed": self.config.seed,
            "budget": self.config.budget,
            "budget_scale": self.config.budget_scale,
            **provenance(),
            "harness_version": __version__,
            "timesteps": self.timesteps,
            "episodes": self.state.total_episodes,
            "train_wall_s": round(self.wall_s, 1),
            "obs_mode": env_cfg.obs_mode,
            "aircraft": env_cfg.aircraft,
            "dynamics": env_cfg.dynamics,
            "algo": {
                "rnd": self.config.algo.rnd,
                "sil": self.config.algo.sil,
                "net_arch": list(self.config.algo.net_arch),
            },
        }
        if self.config.init_policy:  # fine-tuned: the weights it started from, by name (repo-relative) and content
            card["init_policy"] = {
                "path": repo_relative(self.config.init_policy),
                "sha256": self.config.init_policy_sha256,
            }
        atomic_write_text(card_path(policy_path), json.dumps(card, indent=2, sort_keys=True))

    # -- stopping --------------------------------------------------------------------------
    def request_stop(self, signum: int = signal.SIGINT) -> None:
        """Ask :meth:`run` to checkpoint and stop at the next safe point (what SIGINT/SIGTERM do)."""
        self.stop_signal = signum

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self.stop_signal is not None:  # second signal: give up on the checkpoint
            raise KeyboardInterrupt
        self.request_stop(signum)
        print(
            f"\nuav-harness train: got {signal.Signals(signum).name}; saving a checkpoint at the end of this "
            f"rollout, then stopping (send it again to stop at once without one)",
            file=sys.stderr,
            flush=True,
        )

    def _interrupted(self) -> TrainingInterrupted:
        name = signal.Signals(self.stop_signal or signal.SIGINT).name
        ck = self.last_checkpoint.name if self.last_checkpoint else "none"
        return TrainingInterrupted(
            f"stopped by {name} after checkpoint {ck} ({self.timesteps:,} steps, {self.episodes_logged:,} episodes "
            f"logged); resume with `uav-harness train --resume {self.run_dir}`",
            exit_code=128 + int(self.stop_signal or signal.SIGINT),
        )

    def close(self) -> None:
        """Close the envs and release the run-folder lock (idempotent)."""
        if self.venv is not None:
            self.venv.close()
            self.venv = None
        if self.lock is not None:
            self.lock.release()

    # -- the loop ------------------------------------------------------------------------
    def run(self) -> Path:
        """Train until every stage's budget is spent; returns the final policy path.

        SIGINT/SIGTERM (main thread only) make it checkpoint at the next rollout start and
        raise :class:`TrainingInterrupted`; the lock is released however it ends.
        """
        final = self.run_dir / "final_policy.zip"
        if self.already_finished:
            self.close()
            return final
        installed: dict[signal.Signals, Any] = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                installed[sig] = signal.signal(sig, self._on_signal)
        except ValueError:  # not the main thread: no handlers, request_stop still works
            pass
        try:
            return self._run(final)
        finally:
            for sig, handler in installed.items():
                signal.signal(sig, handler)
            self.close()

    def _run(self, final: Path) -> Path:
        if self.model is None:
            self._setup_new()
            self.save_checkpoint("start")
        assert self.model is not None  # set up above or restored by resume()
        self._apply_stage_algo()
        if self.stop_signal is not None:
            raise self._interrupted()
        from harness.train_callback import CurriculumCallback

        cb = CurriculumCallback(self)
        try:
            if not self.state.finished:
                self.model.learn(
                    total_timesteps=10**12,
                    callback=cb,
                    reset_num_timesteps=False,
                    tb_log_name="run",
                    log_interval=10**9,
                )
        except KeyboardInterrupt:
            cb.close()
            print(
                f"\ninterrupted without a checkpoint: resume from the last one with "
                f"`uav-harness train --resume {self.run_dir}`",
                file=sys.stderr,
            )
            raise
        cb.close()
        if cb.stopped_by_signal:
            raise self._interrupted()
        self.save_checkpoint("final")
        from harness.algos import export_policy

        export_policy(self.model, final)
        self._write_card(final, "final")
        return final


def _np_state_to_json(st) -> dict:
    name, keys, pos, has_gauss, cached = st
    return {"name": name, "keys": keys.tolist(), "pos": int(pos), "has_gauss": int(has_gauss), "cached": float(cached)}


def _np_state_from_json(d: dict):
    return (d["name"], np.array(d["keys"], dtype=np.uint32), d["pos"], d["has_gauss"], d["cached"])


def with_overrides(
    cfg: TrainConfig, *, n_envs: int | None = None, dynamics: str | None = None, init: str | None = None
) -> TrainConfig:
    """``cfg`` with a run's own changes (``uav-harness train --n-envs/--dynamics/--init``), validated.

    * ``n_envs``: batched aircraft per rollout;
    * ``dynamics``: the backend to train on (:func:`harness.finetune.with_dynamics`; JSBSim gets workers);
    * ``init``: ``shipped`` or a policy file to start from; its card fixes the observation mode and the
      network (the weights only load into the same ones); a file is stored as its absolute path, and
      its SHA-256 beside it (``init_policy_sha256``: the run refuses a file changed since).
    """
    if n_envs is not None:
        cfg = replace(cfg, n_envs=n_envs)
    if dynamics or init:
        from harness.finetune import with_dynamics

        if dynamics:
            cfg = replace(cfg, env=with_dynamics(cfg.env, dynamics))
        if init:  # the weights fix the observation and network: take them from the policy card
            from harness.finetune import init_policy_file, init_policy_overrides
            from harness.provenance import file_sha256

            env_over, algo_over = init_policy_overrides(init)
            cfg = replace(
                cfg,
                init_policy=init if init == "shipped" else str(Path(init).resolve()),
                init_policy_sha256=file_sha256(init_policy_file(init)),
                env={**cfg.env, **env_over},
                algo=replace(cfg.algo, **algo_over),
            )
        cfg.validate()
    return cfg
