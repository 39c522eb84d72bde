"""The SB3 callback that drives the curriculum, logs episodes, checkpoints and shows progress."""

from __future__ import annotations

import csv
import io
import sys
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from harness.curriculum import CurriculumState


class CallbackHost(Protocol):
    """What the callback needs from the trainer (:class:`harness.train.Trainer`), and nothing more.

    The callback reads the run's config, curriculum state and folder, counts steps, wall-clock
    and logged episodes into the three counters, and asks the trainer to export a stage
    policy, save a checkpoint or push a new stage into the env.
    """

    config: Any  #: the run's TrainConfig (n_envs, curriculum, checkpoint intervals)
    state: CurriculumState  #: stage index, per-stage counts, promotion rule
    run_dir: Path
    progress: bool  #: show a progress bar
    stop_signal: int | None  #: set by SIGINT/SIGTERM: checkpoint and stop at the next rollout
    timesteps: int  #: env steps of the whole run (updated by the callback)
    wall_s: float  #: training wall-clock of the whole run (updated by the callback)
    episodes_logged: int  #: rows in episodes.csv (updated by the callback)
    extra_episode_columns: tuple[str, ...]  #: info keys logged after the fixed columns (randomised values)

    def export_stage_policy(self, stage_name: str) -> Path: ...

    def save_checkpoint(self, tag: str = "") -> Any: ...

    def apply_stage(self, venv: Any) -> None: ...


def _cell(value: Any) -> Any:
    """A CSV cell: floats to 6 decimals (the drawn wind, factors), anything else as it is."""
    return round(value, 6) if isinstance(value, float) else value


class CurriculumCallback(BaseCallback):
    """Counts finished episodes per stage, promotes stages, writes ``episodes.csv`` and checkpoints.

    Each env's running episode is tagged with the stage it was drawn from; an episode only
    counts towards the budget of its own stage (episodes in flight when a stage ends are
    logged with their true stage but not counted again).
    """

    def __init__(self, trainer: CallbackHost) -> None:
        super().__init__(verbose=0)
        self.t = trainer
        self._rows: list[list] = []
        self._episode_stage = np.full(trainer.config.n_envs, trainer.state.stage_index, dtype=np.int64)
        self._pending_tag = ""
        cfg = trainer.config
        #: the first periodic checkpoint comes within min(first_checkpoint_s, interval) of the start
        self._next_ckpt = time.monotonic() + min(cfg.first_checkpoint_s, cfg.checkpoint_interval_s)
        self._t_start = time.monotonic()
        self._wall0 = trainer.wall_s
        self._steps0 = trainer.timesteps
        self._first_rollout = True
        self._bar = None
        self._stop = False
        self.stopped_by_signal = False  #: a stop request was honoured: checkpoint saved, learning stopped

    # -- SB3 hooks -----------------------------------------------------------------------
    def _on_training_start(self) -> None:
        if self.t.progress:
            from tqdm import tqdm

            total = sum(s.episodes for s in self.t.config.curriculum.stages)
            self._bar = tqdm(
                total=total,
                initial=self._counted_total(),
                unit="ep",
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.05,
            )

    def _counted_total(self) -> int:
        st = self.t.state
        return sum(s.episodes for s in st.config.stages[: st.stage_index]) + st.episodes_in_stage

    def _on_rollout_start(self) -> None:
        # The previous rollout has been trained on: a consistent point for a checkpoint.
        self._flush_rows()
        stop = self.t.stop_signal is not None
        if self._first_rollout:
            self._first_rollout = False
            if not stop:  # nothing trained since the run's start or the checkpoint it resumed from
                return
        due = time.monotonic() >= self._next_ckpt
        if self._pending_tag or due or stop:
            for tag in self._pending_tag.split(","):
                if tag:
                    self.t.export_stage_policy(tag)
            self.t.save_checkpoint(f"end_{self._pending_tag.split(',')[-1]}" if self._pending_tag else "")
            self._pending_tag = ""
            self._next_ckpt = time.monotonic() + self.t.config.checkpoint_interval_s
        if stop:
            self.stopped_by_signal = True  # the next _on_step ends learn() before anything is counted

    def _on_step(self) -> bool:
        if self.stopped_by_signal:
            return False
        t = self.t
        n = self.training_env.num_envs
        t.timesteps += n
        t.wall_s = self._wall0 + (time.monotonic() - self._t_start)
        dones = self.locals["dones"]
        if not dones.any():
            return True
        infos = self.locals["infos"]
        st = t.state
        stages = st.config.stages
        for i in np.flatnonzero(dones):
            info = infos[i]
            k = int(self._episode_stage[i])
            success = bool(info["is_success"])
            reached = int(np.sum(info["subgoals_reached"])) + int(info["final_reached"])
            self._rows.append(
                [
                    t.episodes_logged,
                    t.timesteps,
                    round(t.wall_s, 2),
                    stages[k].name,
                    k,
                    success,
                    reached,
                    len(info["subgoals_reached"]) + 1,
                    round(info["episode_return"], 4),
                    info["episode_length"],
                    info["termination_reason"],
                    *(_cell(info[c]) for c in self.t.extra_episode_columns),
                ]
            )
            t.episodes_logged += 1
            if k == st.stage_index and not st.finished:
                if self._bar is not None:
                    self._bar.update(1)
                if st.record(success):
                    self._pending_tag = ",".join(x for x in (self._pending_tag, st.stage.name) if x)
                    st.advance()
                    if st.finished:
                        self._stop = True
                    else:
                        t.apply_stage(self.training_env)
            self._episode_stage[i] = min(st.stage_index, len(stages) - 1)
        if self._bar is not None and st.total_episodes % 50 == 0:
            self._update_bar()
        self.logger.record("curriculum/stage_index", st.stage_index)
        self.logger.record("curriculum/recent_success_rate", st.recent_success_rate())
        return not self._stop

    def _on_rollout_end(self) -> None:
        self._update_bar()

    def _update_bar(self) -> None:
        if self._bar is None:
            return
        st, t = self.t.state, self.t
        elapsed = time.monotonic() - self._t_start
        sps = (t.timesteps - self._steps0) / max(elapsed, 1e-9)
        name = st.stage.name if not st.finished else "done"
        budget = st.stage.episodes if not st.finished else 0
        self._bar.set_postfix_str(
            f"{name} {st.episodes_in_stage}/{budget} ep, success {st.recent_success_rate():.0%}, {sps:,.0f} steps/s",
            refresh=False,
        )

    def _flush_rows(self) -> None:
        """Append the logged rows to ``episodes.csv`` (one write; the checkpoint fsyncs it)."""
        if not self._rows:
            return
        buf = io.StringIO()
        csv.writer(buf).writerows(self._rows)
        with open(self.t.run_dir / "episodes.csv", "a", newline="") as f:
            f.write(buf.getvalue())
        self._rows = []

    def close(self) -> None:
        """Flush logged rows, export policies of stages that just ended, close the bar."""
        self._flush_rows()
        for tag in self._pending_tag.split(","):
            if tag:
                self.t.export_stage_policy(tag)
        self._pending_tag = ""
        if self._bar is not None:
            self._update_bar()
            self._bar.close()
            self._bar = None
