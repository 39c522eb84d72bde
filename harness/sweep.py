"""Sweeps: one TOML file -> a grid of ordinary training runs, their evaluations and one tidy table, on Ray.

A sweep file names a base training config, axes whose cartesian product gives the cells,
fixed overrides, the evaluations to run on each trained policy and the budget::

    name = "ablation-rnd-sil"
    base = "paper"                    # curriculum/paper.toml (a name, or a path relative to this file)
    budget = "paper"                  # as `uav-harness train --budget`
    [axes]
    "algo.rnd" = [true, false]        # dotted keys of the training config (harness.train.TrainConfig)
    "algo.sil" = [true, false]
    seed = [0, 1]                     # special axes: seed, budget, curriculum (= the base config's name)
    [overrides]                       # applied to every cell (dotted keys or nested tables)
    "algo.torch_threads" = 1
    [resources]
    train_cpus = 1                    # Ray num_cpus per training cell (default: the cell's algo.torch_threads)
    [[evaluations]]
    name = "tables"
    scenarios = ["scenario1", "scenario2", "random"]
    trials = 100

Output folder (``--out sweeps/NAME``)::

    sweep.toml, sweep.json         the sweep file as given and the expanded cells (axes, ids)
    cells/<cell>/                  an ordinary run folder (config.resolved.toml, checkpoints/, episodes.csv,
                                   final_policy.zip; `uav-harness train --resume` works on it) plus
                                   cell.toml (the cell's complete source config), train.json (status),
                                   train.log, eval/<evaluation>-<backend>-<stage>/ (evaluation results
                                   folders of docs/data-contracts.md, each with eval.json)
    results.parquet, results.csv   one row per cell x evaluation x backend x policy stage x scenario/case
    episodes.parquet               every cell's episodes.csv with the cell's axis values (learning curves)
    cells.csv                      one row per cell: axis values, state, steps, wall-clock

Cells run as Ray tasks with declared CPUs (a training task, then one task per evaluation,
backend and policy stage); see :func:`run_sweep`. Status files are written atomically by
the task that owns them, so a killed driver or worker leaves a consistent folder and a
rerun of the same command skips finished work and resumes interrupted cells from their
last checkpoint. This module does no plotting (``harness.reporting.sweep`` reads its tables).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import datetime as _dt
import fcntl
import io
import itertools
import json
import os
import re
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from harness.atomic import atomic_path, atomic_write_text
from harness.config import SEED_MAX, ConfigError, RunInterrupted, data_dir, dump_toml, load_toml, require
from harness.runfolder import is_training_run

#: A running task rewrites its status file this often (seconds) ...
HEARTBEAT_S = 5.0
#: ... and counts as interrupted when its heartbeat is older than this (seconds).
STALE_AFTER_S = 30.0
#: Axes with a meaning of their own; every other axis is a dotted key of the training config.
SPECIAL_AXES = ("seed", "budget", "curriculum")
#: Columns of ``results.parquet`` besides the axis columns (an axis may not use these names).
RESULT_COLUMNS = [
    "sweep",
    "cell",
    "config",
    "evaluation",
    "backend",
    "policy_stage",
    "scenario",
    "case",
    "n_subgoals",
    "trials",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
    "train_wall_s",
    "train_timesteps",
    "train_episodes",
    "eval_wall_s",
]
STATES = ("done", "running", "failed", "pending")
#: Tries to start the embedded Ray instance (its agents can miss Ray's fixed start-up deadline on a busy machine).
STARTUP_ATTEMPTS = 3


# ----------------------------------------------------------------------------- the sweep file
@dataclass(frozen=True)
class EvaluationSpec:
    """One ``[[evaluations]]`` entry: what to fly with every trained policy of the sweep."""

    name: str  #: label of this evaluation group (a column of results.parquet)
    scenarios: tuple[str, ...] = ()  #: scenario or scenario/case names, and/or "random" (5 legacy random missions)
    random_subgoals: tuple[int, ...] = ()  #: subgoal counts of random missions (empty: 1-3, or the preset's)
    random_missions: tuple[str, ...] = ()  #: presets of curriculum/random_missions.toml (e.g. "paper", "hard")
    random_n: int = 100  #: missions drawn per subgoal count and preset
    random_trials: int = 0  #: trials per preset mission (0: ``trials``)
    backends: tuple[str, ...] = ("pointmass",)  #: "pointmass" and/or "jsbsim"
    trials: int = 30  #: trials per case (the paper used 30)
    seed: int = 0  #: seed of trial 0 (trial t uses seed + t); the same for every cell: paired comparisons
    stages: tuple[str, ...] = ("final",)  #: policies to fly: "final", stage names (policies/<stage>.zip), "each"
    workers: int = 2  #: JSBSim worker processes per evaluation task (each declares jsbsim_worker_cpus)
    deterministic: bool = False  #: greedy actions instead of sampling
    max_episode_steps: int = 2000  #: time limit of an evaluation trial, agent steps
    trajectories: bool = False  #: also write trajectories.parquet (large; the sweep report does not need it)

    def validate(self) -> None:
        require(
            re.fullmatch(r"[A-Za-z0-9_.-]+", self.name) is not None,
            f"evaluations.name={self.name!r} must be letters, digits, '_', '.', '-' (it names a folder)",
        )
        require(
            len(self.scenarios) + len(self.random_missions) >= 1,
            f'evaluation {self.name!r} flies nothing: give scenarios = ["scenario1", "scenario2"] '
            'and/or random_missions = ["paper"]',
        )
        require(
            self.random_n >= 1 and self.random_trials >= 0,
            f"evaluation {self.name!r}: random_n must be >= 1 and random_trials >= 0 (0: trials)",
        )
        require(self.trials >= 1, f"evaluation {self.name!r}: trials={self.trials} must be >= 1 (the paper used 30)")
        for b in self.backends:
            require(
                b in ("pointmass", "jsbsim"),
                f'evaluation {self.name!r}: backend {b!r} is not allowed; use "pointmass" or "jsbsim"',
            )
        require(len(self.backends) >= 1, f'evaluation {self.name!r}: backends is empty; use ["pointmass"]')
        require(len(self.stages) >= 1, f'evaluation {self.name!r}: stages is empty; use ["final"]')
        require(self.workers >= 1, f"evaluation {self.name!r}: workers={self.workers} must be >= 1")
        require(self.max_episode_steps >= 1, f"evaluation {self.name!r}: max_episode_steps must be >= 1")
        require(
            0 <= self.seed <= SEED_MAX,
            f"evaluation {self.name!r}: seed={self.seed} must be >= 0 and <= {SEED_MAX} (0 .. 2**32 - 1)",
        )
        require(
            all(k >= 0 for k in self.random_subgoals),
            f"evaluation {self.name!r}: random_subgoals={list(self.random_subgoals)} must list subgoal counts >= 0, "
            "e.g. [1, 2, 3]",
        )
        # names checked now, not after the first cell has trained for hours
        from harness.scenarios import load_scenarios, random_preset, select_cases

        try:
            select_cases(load_scenarios(), [s for s in self.scenarios if s != "random"] or ["scenario1"])
            for preset in self.random_missions:
                random_preset(preset)
        except ConfigError as e:
            raise ConfigError(f"evaluation {self.name!r}: {e}") from None


@dataclass(frozen=True)
class ResourceSpec:
    """``[resources]``: Ray CPUs declared per task."""

    train_cpus: int = 0  #: CPUs of one training cell; 0 means the cell's algo.torch_threads
    eval_cpus: int = 1  #: CPUs of one point-mass evaluation task
    jsbsim_worker_cpus: int = 1  #: CPUs per JSBSim worker process of an evaluation task

    def validate(self) -> None:
        require(self.train_cpus >= 0, f"resources.train_cpus={self.train_cpus} must be >= 0 (0: algo.torch_threads)")
        require(self.eval_cpus >= 1, f"resources.eval_cpus={self.eval_cpus} must be >= 1")
        require(self.jsbsim_worker_cpus >= 1, f"resources.jsbsim_worker_cpus={self.jsbsim_worker_cpus} must be >= 1")


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep file (see the module docstring)."""

    name: str
    path: Path  #: the sweep file (relative bases are resolved beside it)
    base: str  #: base training config: a curriculum name or a .toml path ("" with a curriculum axis)
    budget: str  #: budget name or factor, as `uav-harness train --budget`
    axes: tuple[tuple[str, tuple[Any, ...]], ...]  #: (dotted key, values) in file order
    overrides: dict  #: dotted key -> value, applied to every cell before the axis values
    evaluations: tuple[EvaluationSpec, ...] = ()
    resources: ResourceSpec = field(default_factory=ResourceSpec)
    description: str = ""


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """``{"algo": {"rnd": x}}`` -> ``{"algo.rnd": x}`` (quoted dotted keys stay as they are)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _scalar(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool))


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Read and validate a sweep file; raises :class:`ConfigError` naming the bad entry and the fix."""
    from harness.config import from_mapping

    p = Path(path)
    data = load_toml(p)
    known = {"name", "description", "base", "budget", "axes", "overrides", "evaluations", "resources"}
    unknown = sorted(set(data) - known)
    require(not unknown, f"sweep file {str(p)!r}: unknown key(s) {unknown}; allowed: {sorted(known)}")
    for table in ("axes", "overrides", "resources"):
        require(
            isinstance(data.get(table, {}), dict),
            f"sweep file {str(p)!r}: {table} = {data.get(table)!r} must be a table: [{table}] KEY = VALUE",
        )
    axes_raw = _flatten(data.get("axes", {}))
    require(bool(axes_raw), f"sweep file {str(p)!r} has no [axes]; add e.g. seed = [0, 1, 2]")
    axes = []
    for key, values in axes_raw.items():
        require(
            isinstance(values, list) and len(values) >= 1 and all(_scalar(v) for v in values),
            f"axis {key!r} = {values!r} must be a non-empty list of values; write e.g. {key} = [true, false]",
        )
        shown = [json.dumps(v) for v in values]
        require(len(set(shown)) == len(shown), f"axis {key!r} = {values!r} repeats a value; list each once")
        require(key not in RESULT_COLUMNS, f"axis {key!r} clashes with a results column; rename it")
        if key == "seed":
            bad = [v for v in values if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= SEED_MAX]
            require(
                not bad,
                f"axis seed = {values!r} must list integers >= 0 and <= {SEED_MAX} (0 .. 2**32 - 1); "
                f"change {bad} in the sweep file {str(p)!r}",
            )
        if key == "curriculum":
            require(
                all(isinstance(v, str) for v in values),
                f"axis curriculum = {values!r} must list config names (curriculum/<name>.toml) or .toml paths",
            )
        axes.append((key, tuple(values)))
    base = data.get("base", "")
    has_cur = any(k == "curriculum" for k, _ in axes)
    require(
        isinstance(base, str) and (bool(base) or has_cur),
        f'sweep file {str(p)!r} needs base = "paper" (a curriculum/<name>.toml) or a curriculum axis',
    )
    budget = data.get("budget", "paper")
    require(
        isinstance(budget, (str, int, float)) and not isinstance(budget, bool),
        f"budget = {budget!r} must be a budget name (paper, quick) or a factor",
    )
    evals_raw = data.get("evaluations", [])
    require(isinstance(evals_raw, list), "evaluations must be an array of tables: [[evaluations]]")
    evals = tuple(from_mapping(EvaluationSpec, e, where="evaluations") for e in evals_raw)
    names = [e.name for e in evals]
    require(len(set(names)) == len(names), f"evaluation names {names} must be unique")
    resources = from_mapping(ResourceSpec, data.get("resources", {}), where="resources")
    name = str(data.get("name", p.stem))
    require(re.fullmatch(r"[A-Za-z0-9_.-]+", name) is not None, f"name={name!r} must be letters, digits, '_.-'")
    spec = SweepSpec(
        name=name,
        path=p.resolve(),
        base=base,
        budget=str(budget),
        axes=tuple(axes),
        overrides=_flatten(data.get("overrides", {})),
        evaluations=evals,
        resources=resources,
        description=str(data.get("description", "")),
    )
    expand_cells(spec)  # every cell's config must build: errors now, not hours into the sweep
    return spec


def scaled_sweep(
    spec: SweepSpec, budget: str | None = None, trials: int | None = None, random_n: int | None = None
) -> SweepSpec:
    """The same sweep with another budget and fewer trials / random missions (a smoke test of a big study)."""
    evals = tuple(
        dataclasses.replace(
            e, trials=e.trials if trials is None else trials, random_n=e.random_n if random_n is None else random_n
        )
        for e in spec.evaluations
    )
    for e in evals:
        e.validate()
    out = dataclasses.replace(spec, budget=str(budget) if budget is not None else spec.budget, evaluations=evals)
    expand_cells(out)
    return out


# ----------------------------------------------------------------------------- cells
@dataclass(frozen=True)
class Cell:
    """One point of the grid: its id (folder name), axis values and the config it trains."""

    id: str
    axes: dict  #: axis key -> value
    config_name: str  #: the base config's name
    data: dict  #: complete training-config data (base + overrides + axis values), no ``extends``
    seed: int  #: the training seed (the seed axis, else the config's)
    budget: str
    train_cpus: int
    evaluations: tuple[tuple[str, EvaluationSpec, str, str], ...]  #: (key, spec, backend, stage)

    def eval_cpus(self, ev: EvaluationSpec, backend: str, resources: ResourceSpec) -> int:
        return ev.workers * resources.jsbsim_worker_cpus if backend == "jsbsim" else resources.eval_cpus


def _resolve_base(name: str, sweep_dir: Path) -> Path:
    """A config name (``paper`` -> curriculum/paper.toml) or a .toml path (relative to the sweep file)."""
    if name.endswith(".toml"):
        for p in (sweep_dir / name, Path(name)):
            if p.is_file():
                return p.resolve()
        raise ConfigError(f"base config {name!r} not found beside the sweep file ({sweep_dir}) or here")
    p = data_dir("curriculum") / f"{name}.toml"
    if not p.is_file():
        found = sorted(q.stem for q in data_dir("curriculum").glob("*.toml"))
        raise ConfigError(f"base config {name!r}: no {p}; use one of {found} or a path ending in .toml")
    return p


def load_config_data(path: Path) -> tuple[dict, list[str]]:
    """A training TOML with its ``extends`` chain merged in (no ``extends`` left), and that chain of files."""
    from harness.train import _load_with_extends

    data, chain = _load_with_extends(path)
    return data, [str(c) for c in chain]


def _set_dotted(data: dict, key: str, value: Any, what: str) -> None:
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            bad = ".".join(parts[: i + 1])
            raise ConfigError(
                f"{what} {key!r}: {bad} is a value ({nxt!r}), not a table; set {bad} itself, e.g. {bad} = [true, false]"
            )
        node = nxt
    node[parts[-1]] = copy.deepcopy(value)


def _slug(v: Any) -> str:
    s = json.dumps(v) if isinstance(v, bool) else str(v)
    return re.sub(r"[^A-Za-z0-9.-]+", "_", s).strip("_") or "x"


def cell_id(axes: dict) -> str:
    """Folder name of a cell: ``rnd-true_sil-false_seed-0`` (last part of each key; full key on a clash)."""
    shorts = [k.split(".")[-1] for k in axes]
    parts = []
    for k, short in zip(axes, shorts):
        name = short if shorts.count(short) == 1 else k.replace(".", "-")
        parts.append(f"{_slug(name)}-{_slug(axes[k])}")
    return "_".join(parts)


def expand_cells(spec: SweepSpec) -> list[Cell]:
    """The cartesian product of the axes, in file order (the last axis varies fastest)."""
    from harness.train import load_train_config

    keys = [k for k, _ in spec.axes]
    cells, sweep_dir = [], spec.path.parent
    cell_stages: dict[str, None] = {}  # every cell's stage names, in order
    for combo in itertools.product(*(v for _, v in spec.axes)):
        axes = dict(zip(keys, combo))
        base_name = str(axes.get("curriculum", spec.base))
        data, chain = load_config_data(_resolve_base(base_name, sweep_dir))
        data["derived_from"] = [str(spec.path), *chain]  # the same for every run of this cell, wherever it runs
        for k, v in spec.overrides.items():
            _set_dotted(data, k, v, "override")
        for k, v in axes.items():
            if k not in SPECIAL_AXES:
                _set_dotted(data, k, v, "axis")
        seed = axes.get("seed")
        budget = str(axes.get("budget", spec.budget))
        cid = cell_id(axes)
        # build it once now: a typo in an axis or override fails before anything runs
        with _temporary_toml(data) as tmp:
            try:
                cfg = load_train_config(tmp, seed=seed, budget=budget)
            except ConfigError as e:
                raise ConfigError(
                    f"sweep {spec.name!r}, cell {cid}: {e}".replace(f"config {str(tmp)!r}: ", "")
                ) from None
        stages = [s.name for s in cfg.curriculum.stages]
        cell_stages.update(dict.fromkeys(stages))
        evals = []
        for ev in spec.evaluations:
            wanted = stages + ["final"] if "each" in ev.stages else list(ev.stages)
            for stage in dict.fromkeys(wanted):
                if stage != "final" and stage not in stages:
                    continue  # e.g. stage2_* of a stage-1-only baseline cell
                for backend in ev.backends:
                    evals.append((f"{ev.name}-{backend}-{stage}", ev, backend, stage))
        cpus = spec.resources.train_cpus or cfg.algo.torch_threads
        cells.append(Cell(cid, axes, str(data.get("name", base_name)), data, cfg.seed, budget, cpus, tuple(evals)))
    ids = [c.id for c in cells]
    require(len(set(ids)) == len(ids), f"sweep {spec.name!r}: cell ids {ids} collide; use distinct axis values")
    # a stage missing from some cells is skipped there (a stage-1-only baseline); missing from all, it is a typo
    for ev in spec.evaluations:
        for stage in ev.stages:
            require(
                stage in ("final", "each") or stage in cell_stages,
                f'evaluation {ev.name!r}: stage {stage!r} is no stage of any cell\'s curriculum; use "final", '
                f'"each" or one of {list(cell_stages)}',
            )
    return cells


@contextlib.contextmanager
def _temporary_toml(data: dict) -> Iterator[Path]:
    import tempfile

    with tempfile.TemporaryDirectory(prefix="uav-sweep-") as d:
        p = Path(d) / "cell.toml"
        p.write_text(dump_toml(data))
        yield p


# ----------------------------------------------------------------------------- status files
def _utc() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None


def _write_json(path: Path, obj: dict) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=str))


class _StatusFile:
    """A task's status file (``train.json`` / ``eval.json``): atomic rewrites plus a heartbeat thread."""

    def __init__(self, path: Path, initial: dict) -> None:
        self.path = path
        self.data = initial
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def update(self, **kw: Any) -> None:
        with self._lock:
            self.data.update(kw)
            self.data["heartbeat_utc"] = _utc()
            self.data["heartbeat_unix"] = time.time()
            _write_json(self.path, self.data)

    def failed(self, e: BaseException) -> dict:
        """Record the task as failed (exception type, message, traceback tail): the Ray task's result.

        Call it from the ``except`` block that caught ``e``; a KeyboardInterrupt is recorded, then re-raised.
        """
        self.update(
            state="failed",
            error=f"{type(e).__name__}: {e}",
            traceback=traceback.format_exc()[-4000:],
            finished_utc=_utc(),
        )
        if isinstance(e, KeyboardInterrupt):
            raise e
        return {"ok": False, "error": self.data["error"]}

    def __enter__(self) -> "_StatusFile":
        self.update()

        def beat() -> None:
            while not self._stop.wait(HEARTBEAT_S):
                if self.data.get("state") == "running":
                    self.update()

        self._thread = threading.Thread(target=beat, daemon=True, name="sweep-heartbeat")
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2 * HEARTBEAT_S)


def task_state(status: dict | None, now: float | None = None) -> str:
    """``done``, ``failed``, ``running`` (fresh heartbeat) or ``pending`` (never started, or interrupted)."""
    if not status:
        return "pending"
    st = status.get("state")
    if st in ("done", "failed"):
        return st
    if st == "running":
        age = (now or time.time()) - float(status.get("heartbeat_unix", 0.0))
        return "running" if age <= STALE_AFTER_S else "pending"
    return "pending"


@contextlib.contextmanager
def _file_lock(path: Path, what: str) -> Iterator[None]:
    """An exclusive ``flock`` on ``path``; a second holder gets a ConfigError instead of waiting."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            raise ConfigError(f"{what} is in use by {holder}; wait for it to finish or stop it") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {os.uname().nodename}".encode(), 0)
        yield
    finally:
        os.close(fd)  # closing releases the lock


class _Tee(io.TextIOBase):
    def __init__(self, f: io.TextIOBase) -> None:
        self.f = f

    def write(self, s: str) -> int:
        self.f.write(s)
        self.f.flush()
        return len(s)


@contextlib.contextmanager
def _log_to(path: Path) -> Iterator[None]:
    """Send this task's Python-level stdout/stderr to ``path`` (appending: reruns keep the history)."""
    with open(path, "a") as f:
        f.write(f"\n--- {_utc()} pid {os.getpid()} on {os.uname().nodename}\n")
        tee = _Tee(f)
        with contextlib.redirect_stdout(tee), contextlib.redirect_stderr(tee):
            yield


# ----------------------------------------------------------------------------- the tasks
#: How often a training task checks that the sweep's driver process is still alive.
DRIVER_POLL_S = 2.0


def _driver_alive(driver: tuple[str, int]) -> bool:
    """True unless ``driver`` (host name, pid) is a process on this host that no longer exists."""
    host, pid = driver
    if host != os.uname().nodename:  # a cluster node: Ray itself ends the tasks of a dead driver
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user
        return True
    try:  # a killed driver not yet reaped by its parent is a zombie: dead all the same
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):  # no /proc (macOS): the signal test above is all there is
        return True


@contextlib.contextmanager
def _stop_with_driver(
    driver: tuple[str, int] | None, stop: Callable[[], None], poll_s: float = DRIVER_POLL_S
) -> Iterator[None]:
    """Call ``stop()`` once if the driver process dies while the block runs (a daemon thread polls it).

    A sweep driver killed with SIGKILL cannot tell its Ray workers; without this a training
    task would go on writing its run folder while a rerun of the sweep starts the same cell.
    """
    if driver is None:
        yield
        return
    watched, done = driver, threading.Event()

    def watch() -> None:
        while not done.wait(poll_s):
            if not _driver_alive(watched):
                stop()
                return

    threading.Thread(target=watch, name="sweep-driver-watch", daemon=True).start()
    try:
        yield
    finally:
        done.set()


def train_cell(
    cell_dir: str, seed: int | None, budget: str, driver: tuple[str, int] | None = None, poll_s: float = DRIVER_POLL_S
) -> dict:
    """Train one cell in its run folder: skip if trained, resume from its checkpoint, else start.

    Runs inside a Ray task (or directly). ``cell_dir/cell.toml`` must hold the cell's config.
    Writes ``train.json``: state, heartbeat, ``starts`` (one entry per training start, with
    ``mode`` new/resume and the step count it resumed from), and at the end the steps,
    episodes and wall-clock. Never raises: a failure is recorded with its traceback.
    ``driver`` (host, pid of the sweep's driver): if that process dies, the training saves a
    checkpoint at the end of its rollout and stops, recorded as ``interrupted`` (the cell is
    pending again and the next run of the sweep resumes it).
    """
    from harness.train import Trainer, load_train_config

    run = Path(cell_dir)
    prev = _read_json(run / "train.json") or {}
    if prev.get("state") == "done" and (run / "final_policy.zip").is_file():
        return {"ok": True, "skipped": True, **prev}
    starts = list(prev.get("starts", []))
    try:
        lock = _file_lock(run / ".train.lock", f"cell {run}")
        lock.__enter__()
    except ConfigError as e:  # another process trains this cell: leave its status file alone
        return {"ok": False, "error": str(e)}
    status = _StatusFile(
        run / "train.json",
        {**prev, "state": "running", "error": None, "starts": starts, "host": os.uname().nodename, "pid": os.getpid()},
    )
    try:
        with contextlib.ExitStack() as stack:
            stack.callback(lock.__exit__, None, None, None)
            stack.enter_context(status)
            stack.enter_context(_log_to(run / "train.log"))
            cfg = load_train_config(run / "cell.toml", seed=seed, budget=budget)
            if is_training_run(run):  # resumes from the newest intact checkpoint, if any
                trainer = Trainer.resume(run, progress=False)
            else:
                trainer = Trainer.create(cfg, run, progress=False)
            starts.append(
                {
                    "mode": "resume" if trainer.timesteps > 0 else "new",
                    "from_timesteps": trainer.timesteps,
                    "utc": _utc(),
                }
            )
            status.update(starts=starts, started_utc=_utc())
            with _stop_with_driver(driver, lambda: trainer.request_stop(signal.SIGTERM), poll_s):
                trainer.run()
            status.update(
                state="done",
                finished_utc=_utc(),
                timesteps=trainer.timesteps,
                episodes=trainer.state.total_episodes,
                wall_s=round(trainer.wall_s, 2),
            )
        return {"ok": True, "skipped": False, **status.data}
    except RunInterrupted as e:  # stopped on purpose after a checkpoint: pending, not failed
        status.update(state="interrupted", error=None, interrupted=str(e), finished_utc=_utc())
        return {"ok": False, "interrupted": True, "error": str(e)}
    except BaseException as e:  # noqa: BLE001 - recorded, never lost; KeyboardInterrupt re-raised
        return status.failed(e)


def policy_file(cell_dir: Path, stage: str) -> Path:
    """The policy a cell's evaluation flies: ``final_policy.zip`` or ``policies/<stage>.zip``."""
    return cell_dir / ("final_policy.zip" if stage == "final" else f"policies/{stage}.zip")


def evaluate_policy(out: Path, policy_path: Path, label: str, stage: str, backend: str, ev: EvaluationSpec) -> Path:
    """Fly ``ev``'s cases with one policy on one backend into an evaluation results folder.

    Through the project's one evaluation entry point, ``harness.evaluate.evaluate_policy_to``
    (fixed scenarios, the legacy ``random`` missions and random-mission presets).
    """
    from harness.evaluate import evaluate_policy_to

    evaluate_policy_to(
        out,
        str(policy_path),
        backend,
        scenarios=list(ev.scenarios),
        random_missions=list(ev.random_missions),
        random_subgoals=list(ev.random_subgoals) or None,
        random_n=ev.random_n,
        random_trials=ev.random_trials or None,
        trials=ev.trials,
        seed=ev.seed,
        label=label,
        policy_stage=stage,
        deterministic=ev.deterministic,
        max_episode_steps=ev.max_episode_steps,
        workers=ev.workers,
        record_trajectories=ev.trajectories,
        extra_meta={"evaluation": ev.name},
        progress=False,
    )
    return out


def eval_cell(cell_dir: str, key: str, ev: EvaluationSpec, backend: str, stage: str, label: str) -> dict:
    """Run one evaluation of a trained cell into ``cell_dir/eval/<key>/`` (``eval.json`` is its status).

    Never raises: a failure is recorded with its traceback.
    """
    run = Path(cell_dir)
    out = run / "eval" / key
    prev = _read_json(out / "eval.json") or {}
    if prev.get("state") == "done" and (out / "trials.parquet").is_file():
        return {"ok": True, "skipped": True, **prev}
    out.mkdir(parents=True, exist_ok=True)
    status = _StatusFile(
        out / "eval.json",
        {
            "state": "running",
            "error": None,
            "evaluation": ev.name,
            "backend": backend,
            "policy_stage": stage,
            "attempts": int(prev.get("attempts", 0)) + 1,
            "host": os.uname().nodename,
            "pid": os.getpid(),
        },
    )
    try:
        with status, _log_to(out / "eval.log"):
            t0 = time.perf_counter()
            evaluate_policy(out, policy_file(run, stage), label, stage, backend, ev)
            status.update(state="done", wall_s=round(time.perf_counter() - t0, 2), finished_utc=_utc())
        return {"ok": True, "skipped": False, **status.data}
    except BaseException as e:  # noqa: BLE001
        return status.failed(e)


# ----------------------------------------------------------------------------- status of a sweep folder
def _sweep_json(out: Path) -> dict:
    path = out / "sweep.json"
    if not path.is_file():
        raise ConfigError(
            f"{out} is not a sweep folder (no sweep.json); run `uav-harness sweep SWEEP.toml --out {out}`"
        )
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        meta, why = None, f"{type(e).__name__}: {e}"
    else:
        why = "it does not list the sweep's axes and cells"
    ok = (
        isinstance(meta, dict)
        and "name" in meta
        and isinstance(meta.get("axes"), list)
        and isinstance(meta.get("cells"), list)
        and all(isinstance(a, dict) and "key" in a for a in meta["axes"])
        and all(isinstance(c, dict) and {"id", "axes", "evaluations"} <= set(c) for c in meta["cells"])
    )
    if not ok:
        raise ConfigError(
            f"{path} is corrupt ({why}); rerun `uav-harness sweep SWEEP.toml --out {out}` with the same sweep "
            f"file to rewrite it (finished cells are kept), or remove the folder {out}"
        )
    assert isinstance(meta, dict)
    return meta


def cell_status(out: Path, cell: dict, now: float | None = None) -> dict:
    """Derived state of one cell from its status files: done / running / failed / pending, and why."""
    run = out / "cells" / cell["id"]
    train = _read_json(run / "train.json")
    tstate = task_state(train, now)
    row: dict[str, Any] = {"cell": cell["id"], **cell["axes"], "train": tstate, "error": ""}
    ckpt = _read_json(run / "checkpoints" / "latest.json")
    row["checkpoint_timesteps"] = int(ckpt["timesteps"]) if ckpt else 0
    row["timesteps"] = int((train or {}).get("timesteps", row["checkpoint_timesteps"]))
    row["train_wall_s"] = float((train or {}).get("wall_s", float("nan")))
    row["starts"] = len((train or {}).get("starts", []))
    evals = {k: task_state(_read_json(run / "eval" / k / "eval.json"), now) for k in cell["evaluations"]}
    row["evals_done"] = sum(s == "done" for s in evals.values())
    row["evals_total"] = len(evals)
    if tstate == "failed":
        row["error"] = (train or {}).get("error", "")
    failed = [k for k, s in evals.items() if s == "failed"]
    if failed:
        row["error"] = f"{failed[0]}: " + str((_read_json(run / "eval" / failed[0] / "eval.json") or {}).get("error"))
    if tstate == "failed" or failed:
        state = "failed"
    elif tstate == "running" or any(s == "running" for s in evals.values()):
        state = "running"
    elif tstate == "done" and all(s == "done" for s in evals.values()):
        state = "done"
    else:
        state = "pending"
    row["state"] = state
    return row


def sweep_status(out: str | os.PathLike) -> "Any":
    """One row per cell (pandas DataFrame): axis values, state, steps, wall-clock, evaluations, error."""
    import pandas as pd

    o = Path(out)
    meta = _sweep_json(o)
    now = time.time()
    return pd.DataFrame([cell_status(o, c, now) for c in meta["cells"]])


def format_status(df: "Any") -> str:
    """``done 3, running 1, failed 0, pending 4`` plus one line per cell."""
    counts = {s: int((df["state"] == s).sum()) for s in STATES}
    lines = [", ".join(f"{s} {n}" for s, n in counts.items()) + f" (of {len(df)} cells)"]
    for _, r in df.iterrows():
        extra = ""
        if r["state"] == "pending" and r["checkpoint_timesteps"] > 0 and r["train"] != "done":
            extra = f", resumes from its checkpoint at {int(r['checkpoint_timesteps']):,} steps"
        elif r["train"] == "done":
            extra = f", trained {int(r['timesteps']):,} steps in {r['train_wall_s']:.0f} s"
        ev = f", evaluations {r['evals_done']}/{r['evals_total']}"
        err = f"\n      error: {r['error']}" if r["error"] else ""
        lines.append(f"  {r['state']:<8} {r['cell']}{extra}{ev}{err}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- merging
def _axis_frame_value(values: list) -> list:
    """Axis values as one column type (mixed types become text, so parquet can store them)."""
    kinds = {type(v) for v in values}
    return values if len(kinds) <= 1 or kinds <= {int, float} else [str(v) for v in values]


def merge_results(out: str | os.PathLike) -> tuple["Any", "Any"]:
    """Merge every finished evaluation and training log of the sweep into its tidy tables (atomically).

    Writes ``results.parquet`` / ``results.csv`` (one row per cell x evaluation x backend x
    policy stage x scenario x case), ``episodes.parquet`` (all cells' episodes.csv with the
    cell and axis columns) and ``cells.csv`` (``sweep status`` as a table). Returns
    (results, episodes) DataFrames.
    """
    import pandas as pd

    from harness.stats import wilson_interval

    o = Path(out)
    meta = _sweep_json(o)
    axis_keys = [a["key"] for a in meta["axes"]]
    rows, eps, reasons = [], [], []
    for cell in meta["cells"]:
        run = o / "cells" / cell["id"]
        train = _read_json(run / "train.json") or {}
        card = _read_json(run / "final_policy.card.json") or {}
        common = {
            "sweep": meta["name"],
            "cell": cell["id"],
            **{k: cell["axes"][k] for k in axis_keys},
            "config": cell["config"],
            "train_wall_s": float(card.get("train_wall_s", train.get("wall_s", "nan"))),
            "train_timesteps": int(card.get("timesteps", train.get("timesteps", 0))),
            "train_episodes": int(card.get("episodes", train.get("episodes", 0))),
        }
        if "seed" not in common:
            common["seed"] = cell.get("seed")
        for key in cell["evaluations"]:
            folder = run / "eval" / key
            st = _read_json(folder / "eval.json") or {}
            if st.get("state") != "done" or not (folder / "trials.parquet").is_file():
                continue
            t = pd.read_parquet(folder / "trials.parquet")
            labels = {k: common[k] for k in ("sweep", "cell", *axis_keys, "seed")}
            reasons.append(_failure_counts(t, {**labels, "evaluation": st.get("evaluation", key)}))
            g = (
                t.groupby(["backend", "policy_stage", "scenario", "case"], sort=True)
                .agg(n_subgoals=("n_subgoals", "max"), trials=("success", "size"), successes=("success", "sum"))
                .reset_index()
            )
            for r in g.itertuples(index=False):
                rows.append(
                    {
                        **common,
                        "evaluation": st.get("evaluation", key),
                        "backend": r.backend,
                        "policy_stage": r.policy_stage,
                        "scenario": r.scenario,
                        "case": r.case,
                        "n_subgoals": int(r.n_subgoals),
                        "trials": int(r.trials),
                        "successes": int(r.successes),
                        "eval_wall_s": float(st.get("wall_s", float("nan"))),
                    }
                )
        if (run / "episodes.csv").is_file() and train.get("state") == "done":
            e = pd.read_csv(run / "episodes.csv")
            for k in reversed(["cell", *axis_keys] + ([] if "seed" in axis_keys else ["seed"])):
                e.insert(0, k, common[k])
            eps.append(e)
    cols = (
        ["sweep", "cell", *axis_keys]
        + ([] if "seed" in axis_keys else ["seed"])
        + [c for c in RESULT_COLUMNS if c not in ("sweep", "cell")]
    )
    res = pd.DataFrame(rows, columns=[c for c in cols if c not in ("success_rate", "ci_low", "ci_high")])
    if len(res):
        for k in axis_keys:
            res[k] = _axis_frame_value(list(res[k]))
        res["success_rate"] = res["successes"] / res["trials"]
        lo, hi = wilson_interval(res["successes"].to_numpy(), res["trials"].to_numpy())
        res["ci_low"], res["ci_high"] = lo, hi
    else:
        res = res.assign(
            success_rate=pd.Series(dtype=float), ci_low=pd.Series(dtype=float), ci_high=pd.Series(dtype=float)
        )
    res = res[cols]
    episodes = pd.concat(eps, ignore_index=True) if eps else pd.DataFrame(columns=["cell", *axis_keys])
    for k in axis_keys:
        if len(episodes):
            episodes[k] = _axis_frame_value(list(episodes[k]))
    with atomic_path(o / "results.parquet") as tmp:
        res.to_parquet(tmp, index=False)
    with atomic_path(o / "results.csv") as tmp:
        res.to_csv(tmp, index=False)
    with atomic_path(o / "episodes.parquet") as tmp:
        episodes.to_parquet(tmp, index=False)
    reason_cols = ["sweep", "cell", *axis_keys] + ([] if "seed" in axis_keys else ["seed"]) + REASON_COLUMNS
    why = pd.concat(reasons, ignore_index=True) if reasons else pd.DataFrame(columns=reason_cols)
    for k in axis_keys:
        if len(why):
            why[k] = _axis_frame_value(list(why[k]))
    why = why[reason_cols]
    with atomic_path(o / "reasons.parquet") as tmp:
        why.to_parquet(tmp, index=False)
    with atomic_path(o / "reasons.csv") as tmp:
        why.to_csv(tmp, index=False)
    with atomic_path(o / "cells.csv") as tmp:
        sweep_status(o).to_csv(tmp, index=False)
    return res, episodes


#: Columns of ``reasons.parquet`` after the sweep, cell and axis columns.
REASON_COLUMNS = ["evaluation", "backend", "policy_stage", "scenario", "reason", "failures", "trials"]


def _failure_counts(trials: "Any", labels: dict) -> "Any":
    """Failed trials of one evaluation per (backend, policy stage, scenario, reason), with the group's trial count.

    ``reason`` is the trial's termination reason, except that a failed trial which ended
    ``success`` (final goal reached, a subgoal skipped) reads :data:`harness.reasons.SUBGOAL_MISSED`,
    as on the report's failure page. ``labels`` (cell, axis values, evaluation) become constant columns.
    """
    from harness.reasons import failure_reasons_of

    by = ["backend", "policy_stage", "scenario"]
    totals = trials.groupby(by).size().rename("trials")
    fail = trials[~trials["success"].astype(bool)].copy()
    fail["reason"] = failure_reasons_of(fail["termination_reason"])
    out = fail.groupby([*by, "reason"]).size().rename("failures").reset_index().join(totals, on=by)
    for k, v in labels.items():
        out[k] = v
    return out


# ----------------------------------------------------------------------------- the driver
@dataclass
class SweepPlan:
    """What a run of the sweep will do: the cells and, per cell, its state before the run."""

    spec: SweepSpec
    out: Path
    cells: list[Cell]
    states: dict[str, dict] = dataclasses.field(default_factory=dict)

    def describe(self) -> str:
        lines = [
            f"sweep {self.spec.name}: {len(self.cells)} cells -> {self.out}",
            "axes: " + "; ".join(f"{k} = {json.dumps(list(v))}" for k, v in self.spec.axes),
        ]
        for c in self.cells:
            st = self.states.get(c.id, {})
            evals = ", ".join(k for k, *_ in c.evaluations) or "none"
            lines.append(
                f"  [{st.get('state', 'pending'):<7}] {c.id}: {c.config_name} seed={c.seed} "
                f"budget={c.budget}, train {c.train_cpus} CPU(s); evaluations: {evals}"
            )
        return "\n".join(lines)


#: Config keys that label a run rather than change its training (the cell check ignores them).
_LABEL_KEYS = frozenset({"name", "description", "derived_from"})


def _write_cell_sources(spec: SweepSpec, out: Path, cells: list[Cell]) -> None:
    """sweep.toml, sweep.json and each cell's cell.toml; refuses cells whose finished config differs."""
    from harness.config import to_dict
    from harness.train import load_resolved_config, load_train_config

    # a folder of another sweep: its cells would be orphaned under this sweep's sweep.json (none there, or
    # corrupt: rewritten below, as its message says)
    meta = _read_json(out / "sweep.json")
    other = meta.get("name") if isinstance(meta, dict) else None
    if isinstance(other, str) and other != spec.name:
        raise ConfigError(
            f"{out} holds sweep {other!r}, not {spec.name!r} ({spec.path}); use a new --out for this sweep, "
            f"or remove {out} to replace that sweep"
        )
    for c in cells:
        run = out / "cells" / c.id
        resolved = run / "config.resolved.toml"
        if resolved.is_file():
            with _temporary_toml(c.data) as tmp:
                new = load_train_config(tmp, seed=c.seed, budget=c.budget)
            old = load_resolved_config(resolved)
            a, b = _flatten(to_dict(old)), _flatten(to_dict(new))
            # labels and provenance (absolute paths of the sweep file's checkout) do not change what trains
            diff = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k) and k not in _LABEL_KEYS][:4]
            if diff:
                raise ConfigError(
                    f"cell {c.id} in {out} was trained with another config (differs in {diff}); "
                    f"use a new --out, or delete {run} to retrain it"
                )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sweep.toml", spec.path.read_text())
    _write_json(
        out / "sweep.json",
        {
            "name": spec.name,
            "description": spec.description,
            "sweep_file": str(spec.path),
            "budget": spec.budget,
            "axes": [{"key": k, "values": list(v)} for k, v in spec.axes],
            "evaluations": [dataclasses.asdict(e) for e in spec.evaluations],
            "cells": [
                {
                    "id": c.id,
                    "axes": c.axes,
                    "config": c.config_name,
                    "seed": c.seed,
                    "budget": c.budget,
                    "evaluations": [k for k, *_ in c.evaluations],
                }
                for c in cells
            ],
        },
    )
    for c in cells:
        run = out / "cells" / c.id
        run.mkdir(parents=True, exist_ok=True)
        atomic_write_text(
            run / "cell.toml", f"# sweep {spec.name}, cell {c.id}: {json.dumps(c.axes)}\n" + dump_toml(c.data)
        )


def plan_sweep(spec: SweepSpec, out: str | os.PathLike) -> SweepPlan:
    """Expand the cells and read their current states (nothing is written)."""
    o = Path(out)
    cells = expand_cells(spec)
    plan = SweepPlan(spec, o, cells)
    if (o / "sweep.json").is_file():
        now = time.time()
        for c in cells:
            plan.states[c.id] = cell_status(
                o, {"id": c.id, "axes": c.axes, "evaluations": [k for k, *_ in c.evaluations]}, now
            )
    return plan


_ADDRESS_RE = re.compile(
    r"(?:ray://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?):(?P<port>[0-9]{1,5})"
)
_ADDRESS_FORMS = (
    "`auto` (the Ray cluster this machine belongs to), ray://HOST:PORT (a Ray client, e.g. ray://head:10001) "
    "or HOST:PORT (the cluster's head, e.g. 10.0.0.5:6379)"
)
#: seconds to wait for the TCP port of ``--address HOST:PORT`` before giving up
ADDRESS_PROBE_S = 5.0


def check_ray_address(address: str) -> tuple[str, int] | None:
    """Validate the form of a ``--address``; returns (host, port), or None for ``auto``.

    Raises :class:`ConfigError` naming the value, the allowed forms and the fix.
    """
    if address == "auto":
        return None
    m = _ADDRESS_RE.fullmatch(address)
    if m is None or not 1 <= int(m["port"]) <= 65535:
        raise ConfigError(
            f"--address {address!r} is not allowed: give {_ADDRESS_FORMS}, or drop --address to start a local "
            f"Ray instance"
        )
    return m["host"].strip("[]"), int(m["port"])


def _address_error(address: str, why: str) -> ConfigError:
    return ConfigError(
        f"cannot connect to the Ray cluster at --address {address!r} ({why}); start one with `ray start --head` "
        f"(then use --address auto), check the host and port, or drop --address to use a local Ray instance"
    )


def probe_ray_address(address: str, timeout_s: float = ADDRESS_PROBE_S) -> None:
    """Check the form of ``address`` and, for HOST:PORT forms, that its TCP port answers (fast failure)."""
    import socket

    hp = check_ray_address(address)
    if hp is None:
        return
    try:
        socket.create_connection(hp, timeout=timeout_s).close()
    except OSError as e:
        raise _address_error(address, f"{hp[0]}:{hp[1]} does not answer: {e.strerror or e}") from None


def _init_ray(address: str | None, num_cpus: int | None) -> bool:
    """Connect to ``address`` or start the embedded local instance; True if this call started Ray."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports (and no network) from a sweep
    import ray

    if ray.is_initialized():
        return False
    kw: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": "WARNING",
        "configure_logging": True,
    }
    if address:
        import warnings

        check_ray_address(address)
        # Ray warns (with its source line) before raising on a client timeout: keep only our one line then
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                ray.init(address=address, **kw)
            except (ConnectionError, TimeoutError) as e:
                ray.shutdown()
                raise _address_error(address, " ".join(str(e).split()) or type(e).__name__) from None
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return True
    for attempt in range(1, STARTUP_ATTEMPTS + 1):
        try:
            ray.init(num_cpus=num_cpus, **kw)
            return True
        except Exception as e:  # noqa: BLE001 - Ray raises a bare Exception when its processes start too slowly
            ray.shutdown()
            if "during startup" not in str(e) or attempt == STARTUP_ATTEMPTS:
                raise
            print(
                f"[sweep] the local Ray instance did not start in time (busy machine?); retry {attempt + 1} of "
                f"{STARTUP_ATTEMPTS}",
                file=sys.stderr,
            )
    return True


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    max_parallel: int | None = None,
    retry_failed: bool = True,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> "Any":
    """Run (or continue) the sweep into ``out`` on Ray; returns the merged results table.

    Training tasks declare ``train_cpus`` CPUs, point-mass evaluations ``eval_cpus`` and
    JSBSim evaluations ``workers * jsbsim_worker_cpus``. At most ``max_parallel`` tasks are
    in flight (default: as many as Ray's resources allow). Finished training and
    evaluations are skipped, interrupted training resumes from its checkpoint, failed
    tasks are retried unless ``retry_failed`` is false; a failure never stops other cells.
    The tables are merged after every finished evaluation.
    """
    import ray

    o = Path(out).resolve()
    require(max_parallel is None or max_parallel >= 1, f"--max-parallel {max_parallel} must be >= 1")
    if address:
        probe_ray_address(address)  # before anything is written
    o.mkdir(parents=True, exist_ok=True)
    with _file_lock(o / ".driver.lock", f"sweep folder {o}"):
        plan = plan_sweep(spec, o)
        _write_cell_sources(spec, o, plan.cells)
        started = _init_ray(address, num_cpus)
        try:
            total_cpus = int(ray.cluster_resources().get("CPU", 0))
            if not address:
                biggest = max(
                    [c.train_cpus for c in plan.cells]
                    + [c.eval_cpus(ev, b, spec.resources) for c in plan.cells for _, ev, b, _ in c.evaluations]
                )
                require(
                    biggest <= total_cpus,
                    f"a task needs {biggest} CPUs but the local Ray instance has "
                    f"{total_cpus}; lower resources.train_cpus / evaluation workers "
                    f"or raise --num-cpus",
                )
            return _drive(spec, o, plan, max_parallel, retry_failed, log)
        finally:
            if started:
                ray.shutdown()


def _drive(
    spec: SweepSpec, o: Path, plan: SweepPlan, max_parallel: int | None, retry_failed: bool, log: Callable[[str], None]
) -> "Any":
    import ray

    train_task = ray.remote(max_retries=0)(train_cell)
    eval_task = ray.remote(max_retries=0)(eval_cell)
    todo_train: list[Cell] = []
    todo_eval: list[tuple[Cell, tuple]] = []
    for c in plan.cells:
        st = plan.states.get(c.id, {})
        if st.get("state") == "done":
            continue
        if st.get("train") == "failed" and not retry_failed:
            continue
        run = o / "cells" / c.id
        if st.get("train") == "done":
            for e in c.evaluations:
                es = task_state(_read_json(run / "eval" / e[0] / "eval.json"))
                if es == "pending" or (es == "failed" and retry_failed):
                    todo_eval.append((c, e))
        else:
            todo_train.append(c)
    n_cells = len(plan.cells)
    log(
        f"[sweep {spec.name}] {n_cells} cells: {n_cells - len(todo_train)} trained, "
        f"{len(todo_train)} to train, {len(todo_eval)} evaluations of trained cells to run"
    )
    inflight: dict[Any, tuple[str, Cell, tuple | None]] = {}
    limit = max_parallel or 10**9

    def submit() -> None:
        while len(inflight) < limit and (todo_eval or todo_train):
            if todo_eval:  # finish cells before starting new ones
                c, (key, ev, backend, stage) = todo_eval.pop(0)
                ref = eval_task.options(
                    num_cpus=c.eval_cpus(ev, backend, spec.resources), name=f"eval:{c.id}:{key}"
                ).remote(str(o / "cells" / c.id), key, ev, backend, stage, c.id)
                inflight[ref] = ("eval", c, (key, ev, backend, stage))
            else:
                c = todo_train.pop(0)
                ref = train_task.options(num_cpus=c.train_cpus, name=f"train:{c.id}").remote(
                    str(o / "cells" / c.id), c.seed, c.budget, (os.uname().nodename, os.getpid())
                )
                inflight[ref] = ("train", c, None)
                log(f"[sweep {spec.name}] training {c.id} ({c.train_cpus} CPU)")

    submit()
    while inflight:
        ready, _ = ray.wait(list(inflight), num_returns=1)
        for ref in ready:
            kind, c, job = inflight.pop(ref)
            eval_key = job[0] if job is not None else ""  # the evaluation's key; "" for a training
            run = o / "cells" / c.id
            try:
                res = ray.get(ref)
            except Exception as exc:  # noqa: BLE001 - the worker died (OOM kill, node lost): record it
                path = run / "train.json" if kind == "train" else run / "eval" / eval_key / "eval.json"
                prev = _read_json(path) or {}
                _write_json(
                    path,
                    {
                        **prev,
                        "state": "failed",
                        "error": f"worker lost: {type(exc).__name__}: {exc}"[:2000],
                        "finished_utc": _utc(),
                    },
                )
                res = {"ok": False, "error": str(exc)}
            what = c.id if kind == "train" else f"{c.id} {eval_key}"
            if res.get("ok"):
                log(f"[sweep {spec.name}] {kind} {what}: {'already done' if res.get('skipped') else 'done'}")
                if kind == "train":
                    todo_eval.extend((c, ev) for ev in c.evaluations)
                else:
                    merge_results(o)
            elif res.get("interrupted"):
                log(f"[sweep {spec.name}] {kind} {what} interrupted (rerun the sweep to resume): {res.get('error')}")
            else:
                log(f"[sweep {spec.name}] {kind} {what} FAILED: {res.get('error')}")
        submit()
    res_df, _ = merge_results(o)
    log(f"[sweep {spec.name}] " + format_status(sweep_status(o)).splitlines()[0] + f"; tables in {o}")
    return res_df
