"""Training run folders: the single-writer lock, checkpoint discovery and ``episodes.csv`` repair.

Also the one rule each for recognising a finished command's folder: :func:`is_training_run`
(``config.resolved.toml``, written first by ``train``) and :func:`is_evaluation` (``trials.parquet``
and ``meta.json``, written by :func:`harness.evaluate.write_results`); :func:`refuse_foreign_folder`
stops a command (``fly``, ``demo``) from mixing its files into either.

No torch or SB3 here: these helpers decide *which* checkpoint a resume uses and bring
``episodes.csv`` in line with it; :mod:`harness.train` loads the networks.

* :class:`RunLock`: an exclusive ``fcntl.flock`` on ``<run>/run.lock``, held for as long
  as a trainer writes the folder, so a second ``train`` into the same folder stops with
  one line instead of interleaving checkpoints and CSV rows. The kernel drops the lock
  when the process dies (also on ``kill -9``), so a stale lock file never blocks a resume.
* :func:`checkpoint_candidates`: the complete checkpoints (``checkpoints/ckpt_*``, newest
  first); :func:`read_trainer_state` checks one and raises :class:`DamagedCheckpoint`
  with the reason when a file is missing or unreadable.
* :func:`episode_rows` / :func:`truncate_episodes`: how many complete rows
  ``episodes.csv`` holds, and cutting it back to exactly the rows a checkpoint covers
  (dropping rows logged after it and a half-written last line).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import sys
import zipfile
from pathlib import Path
from typing import IO, Any

from harness.config import ConfigError

#: Lock file inside a run folder (held with ``fcntl.flock`` by the writing process).
LOCK_NAME = "run.lock"
#: Checkpoints a resume could not use are moved here (never deleted).
SET_ASIDE_DIR = "damaged"
#: Files every checkpoint folder holds.
CHECKPOINT_FILES = ("model.zip", "trainer_state.json", "torch_rng.pt")
#: The file that marks a training run folder: ``Trainer.create`` writes it before anything else.
RUN_CONFIG_NAME = "config.resolved.toml"
#: The files that mark an evaluation folder (``harness.evaluate.write_results`` writes both, with the tables).
EVALUATION_FILES = ("trials.parquet", "meta.json")
#: Keys ``trainer_state.json`` must hold.
TRAINER_STATE_KEYS = ("format", "timesteps", "wall_s", "episodes_logged", "curriculum", "env_rng_states", "numpy_rng")


class DamagedCheckpoint(Exception):
    """A checkpoint folder is incomplete or unreadable (the message says which file and why)."""


def warn(message: str, command: str = "train") -> None:
    """One warning line on stderr (``uav-harness COMMAND: warning: ...``)."""
    print(f"uav-harness {command}: warning: {message}", file=sys.stderr, flush=True)


def is_training_run(folder: str | os.PathLike) -> bool:
    """True when ``folder`` is a training run folder (it holds :data:`RUN_CONFIG_NAME`)."""
    return (Path(folder) / RUN_CONFIG_NAME).is_file()


def is_evaluation(folder: str | os.PathLike) -> bool:
    """True when ``folder`` is an evaluation folder (it holds every one of :data:`EVALUATION_FILES`)."""
    return all((Path(folder) / name).is_file() for name in EVALUATION_FILES)


def describe_evaluation(folder: str | os.PathLike) -> str:
    """A few words on the evaluation in ``folder`` from its ``meta.json`` (policy, backend, when), for messages."""
    try:
        meta = json.loads((Path(folder) / "meta.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        meta = None
    if not isinstance(meta, dict):
        return "its meta.json unreadable"
    policy, backend, made = meta.get("policy"), meta.get("backend"), meta.get("created_utc")
    what = " ".join(w for w in (f"policy {policy!r}" if policy else "", f"on {backend}" if backend else "") if w)
    return ", ".join(w for w in (what, f"made {made}" if made else "") if w) or "no details in its meta.json"


def refuse_foreign_folder(folder: str | os.PathLike, command: str, example: str, flag: str = "--out") -> None:
    """Raise :class:`ConfigError` when ``folder`` holds a training run or an evaluation: ``command`` would mix
    its own files into it. ``example`` is a folder to suggest instead (``flights/x``)."""
    if is_training_run(folder):
        holds = f"a training run ({RUN_CONFIG_NAME})"
    elif is_evaluation(folder):
        holds = f"an evaluation ({' and '.join(EVALUATION_FILES)}: {describe_evaluation(folder)})"
    else:
        return
    raise ConfigError(
        f"{flag} {str(folder)!r} holds {holds}; `uav-harness {command}` would mix its files into it; "
        f"give another {flag}, e.g. {example}"
    )


class RunLock:
    """Exclusive, non-blocking ``flock`` on ``<run_dir>/run.lock`` (one writer per run folder).

    :meth:`acquire` raises :class:`ConfigError` naming the process that holds the lock.
    The lock lives as long as this object's open file: :meth:`release`, garbage
    collection or the death of the process end it.
    """

    def __init__(self, run_dir: str | os.PathLike) -> None:
        self.path = Path(run_dir) / LOCK_NAME
        self._file: IO[str] | None = None

    def acquire(self) -> "RunLock":
        """Take the lock (the run folder must exist); return ``self``."""
        f = open(self.path, "a+")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            f.close()
            raise ConfigError(
                f"run folder {str(self.path.parent)!r} is in use by another training process (pid {holder}, lock "
                f"{str(self.path)!r}); wait for it to finish or stop it, or train into another --run-dir"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        self._file = f
        return self

    @property
    def held(self) -> bool:
        return self._file is not None

    def release(self) -> None:
        """Drop the lock (idempotent). The lock file stays; it holds the last writer's pid."""
        if self._file is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._file.fileno(), fcntl.LOCK_UN)
            self._file.close()
            self._file = None


def checkpoint_timesteps(path: Path) -> int:
    """The step count in a checkpoint folder's name (``ckpt_<steps>[_tag]``), -1 if none."""
    parts = path.name.split("_")
    return int(parts[1]) if len(parts) >= 2 and parts[1].isdigit() else -1


def checkpoint_candidates(ck_root: Path) -> list[Path]:
    """Complete-looking checkpoint folders, newest first (by steps in the name, then mtime).

    ``latest.json`` is not trusted for the order: it may itself be damaged, or lag a
    checkpoint that was renamed into place just before a kill.
    """
    if not ck_root.is_dir():
        return []
    dirs = [p for p in ck_root.glob("ckpt_*") if p.is_dir() and checkpoint_timesteps(p) >= 0]
    return sorted(dirs, key=lambda p: (checkpoint_timesteps(p), p.stat().st_mtime_ns), reverse=True)


def remove_partial_checkpoints(ck_root: Path) -> None:
    """Delete ``.ckpt_*.tmp`` folders left by a kill during a checkpoint write (call under the lock)."""
    if ck_root.is_dir():
        for p in ck_root.glob(".ckpt_*.tmp"):
            shutil.rmtree(p, ignore_errors=True)


def read_trainer_state(ckpt: Path, expected_format: int, harness_version: str) -> dict[str, Any]:
    """``trainer_state.json`` of ``ckpt`` after checking the folder's files.

    Raises :class:`DamagedCheckpoint` for a missing file, unparsable JSON, missing keys or a
    ``model.zip`` that is not an intact zip (CRC checked); :class:`ConfigError` when the
    checkpoint is intact but written in another ``format`` (another uav-harness version).
    """
    for name in CHECKPOINT_FILES:
        if not (ckpt / name).is_file():
            raise DamagedCheckpoint(f"{ckpt.name}: {name} is missing")
    try:
        tstate = json.loads((ckpt / "trainer_state.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DamagedCheckpoint(f"{ckpt.name}: trainer_state.json is not readable JSON ({e})") from None
    if not isinstance(tstate, dict):
        raise DamagedCheckpoint(f"{ckpt.name}: trainer_state.json is not a JSON object")
    if "format" in tstate and tstate["format"] != expected_format:
        raise ConfigError(
            f"checkpoint {str(ckpt)!r} has format {tstate.get('format')!r} (written by uav-harness "
            f"{tstate.get('harness_version')}); this uav-harness {harness_version} reads format {expected_format}. "
            f"Resume it with that version, or start a new run"
        )
    missing = [k for k in TRAINER_STATE_KEYS if k not in tstate]
    if missing:
        raise DamagedCheckpoint(f"{ckpt.name}: trainer_state.json lacks {missing}")
    try:
        with zipfile.ZipFile(ckpt / "model.zip") as z:
            bad = z.testzip()
    except (OSError, zipfile.BadZipFile) as e:
        raise DamagedCheckpoint(f"{ckpt.name}: model.zip is not a readable zip ({e})") from None
    if bad is not None:
        raise DamagedCheckpoint(f"{ckpt.name}: model.zip member {bad!r} fails its CRC check")
    return tstate


def set_aside(ckpt: Path, reason: str) -> Path:
    """Move an unusable checkpoint to ``checkpoints/damaged/`` (kept for inspection) and warn."""
    dest_root = ckpt.parent / SET_ASIDE_DIR
    dest_root.mkdir(exist_ok=True)
    dest = dest_root / ckpt.name
    k = 1
    while dest.exists():
        dest = dest_root / f"{ckpt.name}.{k}"
        k += 1
    os.rename(ckpt, dest)
    warn(f"skipping checkpoint {ckpt.name} ({reason}); moved it to {dest.relative_to(ckpt.parent.parent)}")
    return dest


def episode_rows(path: Path, header: list[str]) -> int:
    """Complete data rows of ``episodes.csv`` (a half-written last line does not count).

    Raises :class:`ConfigError` when the file is missing or its header is not ``header``.
    """
    if not path.is_file():
        raise ConfigError(
            f"{str(path)!r} is missing; a resume needs the run's episode log (restore it from a "
            f"backup, or start a new run with --config ... --run-dir NEW)"
        )
    with open(path, "rb") as f:
        data = f.read()
    first = data.split(b"\n", 1)[0].decode("utf-8", "replace").strip()
    if first.split(",") != header:
        raise ConfigError(
            f"{str(path)!r} starts with {first[:80]!r}, not the episode header {','.join(header)!r}; "
            f"restore the file or start a new run"
        )
    return max(data.count(b"\n") - 1, 0)


def truncate_episodes(path: Path, n_rows: int) -> int:
    """Cut ``episodes.csv`` to its header plus the first ``n_rows`` rows; return rows dropped.

    Never cuts below ``n_rows``: raises :class:`ConfigError` if the file holds fewer
    complete rows, or if row ``n_rows - 1`` is not episode ``n_rows - 1``.
    """
    with open(path, "rb") as f:
        data = f.read()
    lines = data.split(b"\n")  # the last item is b"" or a half-written line
    complete = len(lines) - 1
    if complete - 1 < n_rows:
        raise ConfigError(
            f"{str(path)!r} holds {max(complete - 1, 0)} complete rows but the checkpoint covers "
            f"{n_rows}; restore the file or start a new run"
        )
    if n_rows > 0:
        first_field = lines[n_rows].split(b",", 1)[0].decode("utf-8", "replace")
        if first_field != str(n_rows - 1):
            raise ConfigError(
                f"{str(path)!r} row {n_rows} is episode {first_field!r}, expected {n_rows - 1}; the "
                f"episode log does not match the checkpoint; restore it or start a new run"
            )
    keep = sum(len(line) + 1 for line in lines[: n_rows + 1])
    dropped = complete - 1 - n_rows
    if keep != len(data):
        os.truncate(path, keep)
    return dropped


def fsync_file(path: Path) -> None:
    """Flush ``path`` to disk (rows written before a checkpoint must survive a crash)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
