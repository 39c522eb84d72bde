"""The paper's two-stage curriculum (section 4, 5.2) as data plus the samplers and promotion logic.

* **Stage 1** (``n_goals = 1``): a fixed start; each episode one of the goal candidates
  (3 left, 3 right, spread up and down, near the start; paper Figure 5) with uniform noise
  on its north, east and altitude.
* **Stage 2** (three steps, ``n_goals`` = 2, 3, 4): the first goal as in stage 1; every
  further goal is placed ``leg_length_m`` from the previous one, in a direction turned from
  the previous leg *towards the start* by an angle drawn from ``turn_deg`` (never past the
  bearing to the start), so the sequence bends back and the agent must learn turns of more
  than 90 degrees and the return (paper 4.2, Figure 6). Earlier goals are subgoals; the
  reward structure is the same for all (paper 3.5).

Promotion: by fixed episode budgets (paper-faithful, ``promotion = "budget"``) or, as an
option, when the success rate over a sliding window of episodes reaches a threshold
(``promotion = "success"``; the budget then caps the stage).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from harness.config import ConfigError, require
from harness.envs.missions import Mission, StartState, WorldBox


@dataclass(frozen=True)
class GoalCandidates:
    """Stage-1 goal candidates relative to the start and the noise added each episode."""

    offsets_m: tuple[tuple[float, float, float], ...]  #: (forward, right, up) from the start, metres
    noise_north_m: float = 3000.0  #: uniform half-width added to every candidate's north
    noise_east_m: float = 3000.0  #: ... east
    noise_altitude_m: float = 500.0  #: ... altitude

    def validate(self) -> None:
        require(len(self.offsets_m) >= 1, "curriculum.candidates.offsets_m needs at least one (forward, right, up)")
        for o in self.offsets_m:
            require(len(o) == 3, f"candidate offset {o!r} must be (forward_m, right_m, up_m)")
        for k in ("noise_north_m", "noise_east_m", "noise_altitude_m"):
            require(getattr(self, k) >= 0, f"curriculum.candidates.{k}={getattr(self, k)} must be >= 0")

    def centres(self, start: StartState) -> np.ndarray:
        """Candidate centres in the world frame (north_m, east_m, altitude_m)."""
        psi = math.radians(start.heading_deg)
        out = []
        for fwd, right, up in self.offsets_m:
            out.append((start.north_m + fwd * math.cos(psi) - right * math.sin(psi),
                        start.east_m + fwd * math.sin(psi) + right * math.cos(psi), start.altitude_m + up))
        return np.array(out)


@dataclass(frozen=True)
class StageConfig:
    """One curriculum stage (or stage-2 step)."""

    name: str
    episodes: int  #: episode budget (paper 5.2: 100,000 / 50,000 / 30,000 / 20,000)
    n_goals: int = 1  #: goals per episode (subgoals + final)
    max_episode_steps: int = 400  #: time limit of an episode in this stage (truncation)
    leg_length_m: tuple[float, float] = (15_000.0, 22_000.0)  #: distance between successive goals
    turn_deg: tuple[float, float] = (60.0, 120.0)  #: turn of each new leg towards the start
    altitude_jitter_m: float = 1000.0  #: uniform half-width of a new goal's altitude change

    def validate(self) -> None:
        require(self.episodes >= 1, f"stage {self.name!r}: episodes={self.episodes} must be >= 1")
        require(self.n_goals >= 1, f"stage {self.name!r}: n_goals={self.n_goals} must be >= 1")
        require(self.max_episode_steps >= 1, f"stage {self.name!r}: max_episode_steps must be >= 1")
        require(0 < self.leg_length_m[0] <= self.leg_length_m[1], f"stage {self.name!r}: bad leg_length_m")
        require(0 <= self.turn_deg[0] <= self.turn_deg[1] <= 180, f"stage {self.name!r}: turn_deg within [0, 180]")


@dataclass(frozen=True)
class CurriculumConfig:
    """Stages in order, the stage-1 candidates and the promotion rule."""

    candidates: GoalCandidates
    stages: tuple[StageConfig, ...]
    promotion: Literal["budget", "success"] = "budget"
    success_threshold: float = 0.9  #: promotion = "success": window success rate to move on
    success_window: int = 1000  #: ... over this many most recent episodes of the stage

    def validate(self) -> None:
        require(len(self.stages) >= 1, "curriculum needs at least one [[curriculum.stages]] entry")
        names = [s.name for s in self.stages]
        require(len(set(names)) == len(names), f"stage names must be unique, got {names}")
        require(0 < self.success_threshold <= 1, f"success_threshold={self.success_threshold} must be in (0, 1]")
        require(self.success_window >= 1, f"success_window={self.success_window} must be >= 1")

    def scaled(self, factor: float) -> "CurriculumConfig":
        """The same curriculum with every episode budget multiplied by ``factor`` (quick budgets)."""
        require(factor > 0, f"budget scale {factor} must be > 0")
        from dataclasses import replace

        return replace(self, stages=tuple(replace(s, episodes=max(1, int(round(s.episodes * factor))))
                                          for s in self.stages))


@dataclass
class StageSampler:
    """Missions of one stage: a noisy candidate first goal, then legs bending back to the start."""

    stage: StageConfig
    candidates: GoalCandidates
    start: StartState = field(default_factory=StartState)
    world: WorldBox = field(default_factory=WorldBox)
    margin_m: float = 3000.0  #: new goals stay this far inside the world box

    def __post_init__(self) -> None:
        self._centres = self.candidates.centres(self.start)

    def first_goal(self, rng: np.random.Generator) -> np.ndarray:
        c = self._centres[rng.integers(len(self._centres))]
        cand = self.candidates
        noise = rng.uniform(-1.0, 1.0, 3) * (cand.noise_north_m, cand.noise_east_m, cand.noise_altitude_m)
        return c + noise

    def sample(self, rng: np.random.Generator) -> Mission:
        s = self.stage
        start = np.array([self.start.north_m, self.start.east_m, self.start.altitude_m])
        goals = [self.first_goal(rng)]
        prev = start
        w, margin = self.world, self.margin_m
        for _ in range(s.n_goals - 1):
            g = goals[-1]
            leg = math.atan2(g[1] - prev[1], g[0] - prev[0])
            home = math.atan2(start[1] - g[1], start[0] - g[0])
            to_home = (home - leg + math.pi) % (2 * math.pi) - math.pi  # signed turn that faces the start
            for _attempt in range(100):  # redraw legs that would leave the world box
                turn = min(math.radians(rng.uniform(*s.turn_deg)), abs(to_home))
                heading = leg + math.copysign(turn, to_home)
                length = rng.uniform(*s.leg_length_m)
                alt = np.clip(g[2] + rng.uniform(-s.altitude_jitter_m, s.altitude_jitter_m), 1000.0, 12_000.0)
                new = np.array([g[0] + length * math.cos(heading), g[1] + length * math.sin(heading), alt])
                if (w.north_min_m + margin <= new[0] <= w.north_max_m - margin
                        and w.east_min_m + margin <= new[1] <= w.east_max_m - margin):
                    break
            else:
                raise ConfigError(f"stage {s.name!r}: cannot place goal legs inside the world box; shorten leg_length_m")
            prev = g
            goals.append(new)
        return Mission(tuple(tuple(map(float, g)) for g in goals), name=s.name)


class CurriculumState:
    """Where training stands: stage index, episodes per stage, recent outcomes (resumable)."""

    def __init__(self, config: CurriculumConfig) -> None:
        self.config = config
        self.stage_index = 0
        self.episodes_in_stage = 0
        self.total_episodes = 0
        self.recent: deque[bool] = deque(maxlen=config.success_window)

    @property
    def stage(self) -> StageConfig:
        return self.config.stages[self.stage_index]

    @property
    def finished(self) -> bool:
        return self.stage_index >= len(self.config.stages)

    def recent_success_rate(self) -> float:
        return float(np.mean(self.recent)) if self.recent else 0.0

    def record(self, success: bool) -> bool:
        """Count one finished episode; return True when the stage is complete."""
        self.episodes_in_stage += 1
        self.total_episodes += 1
        self.recent.append(bool(success))
        cfg = self.config
        if self.episodes_in_stage >= self.stage.episodes:
            return True
        return (cfg.promotion == "success" and len(self.recent) >= cfg.success_window
                and self.recent_success_rate() >= cfg.success_threshold)

    def advance(self) -> None:
        self.stage_index += 1
        self.episodes_in_stage = 0
        self.recent.clear()

    def state_dict(self) -> dict:
        return {"stage_index": self.stage_index, "episodes_in_stage": self.episodes_in_stage,
                "total_episodes": self.total_episodes, "recent": [bool(x) for x in self.recent],
                "stage_names": [s.name for s in self.config.stages]}

    def load_state_dict(self, d: dict) -> None:
        names = [s.name for s in self.config.stages]
        if d.get("stage_names") != names:
            raise ConfigError(f"checkpoint curriculum stages {d.get('stage_names')} differ from the config's {names}; "
                              f"resume with the run's own config.resolved.toml")
        self.stage_index, self.episodes_in_stage = int(d["stage_index"]), int(d["episodes_in_stage"])
        self.total_episodes = int(d["total_episodes"])
        self.recent.clear()
        self.recent.extend(d["recent"])
