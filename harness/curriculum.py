"""The paper's two-stage curriculum (section 4, 5.2) as data plus the samplers and promotion logic.

* **Stage 1** (``n_goals = 1``): a fixed start; each episode one of the goal candidates
  (3 left, 3 right, spread up and down, near the start; paper Figure 5) with uniform noise
  on its north, east and altitude.
* **Stage 2** (three steps, ``n_goals`` = 2, 3, 4): the first goal as in stage 1; every
  further goal is placed ``leg_length_m`` from the previous one, in a direction turned from
  the previous leg by an angle drawn from ``turn_deg`` (paper 4.2, Figure 6: the agent must
  learn turns of more than 90 degrees and the return). The turn direction is unbiased: the
  first turn goes left or right with probability 1/2 and later turns keep that direction
  (so the legs bend back like a loop), except that a fraction ``reversal_fraction`` of the
  missions with two or more turns changes direction once, at a turn drawn uniformly (the
  paper's round trips c/d need such reversals). Earlier goals are subgoals; the reward
  structure is the same for all (paper 3.5).

  Until 2026-12-16 the direction was "towards the start" (``copysign(turn, to_home)``),
  which made ~92 % of first turns go left and <1 % of missions reverse (issue 9);
  ``turn_direction = "toward_start"`` keeps that legacy sampler for old runs.

  Options beyond the paper (``curriculum/full.toml``): ``n_goals_max`` (goals per mission
  drawn uniformly from ``n_goals..n_goals_max``), ``altitude_band_m`` (every new goal's
  altitude drawn from a band instead of a jitter around the previous one) and
  ``first_goal = "random"`` (first goal at a bearing within ``first_bearing_deg`` of the
  start heading, ``leg_length_m`` away, instead of a stage-1 candidate) and
  ``sharp_turn_fraction`` (that share of the turns drawn from ``sharp_turn_deg``, e.g. 150-180
  degrees, where the shipped seeds' failures concentrate: ``curriculum/full_sharp.toml``).

Promotion: by fixed episode budgets (paper-faithful, ``promotion = "budget"``) or, as an
option, when the success rate over a sliding window of episodes reaches a threshold
(``promotion = "success"``; the budget then caps the stage).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable, Literal

import numpy as np

from harness.config import ConfigError, check_plain_name, require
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
            out.append(
                (
                    start.north_m + fwd * math.cos(psi) - right * math.sin(psi),
                    start.east_m + fwd * math.sin(psi) + right * math.cos(psi),
                    start.altitude_m + up,
                )
            )
        return np.array(out)


@dataclass(frozen=True)
class StageConfig:
    """One curriculum stage (or stage-2 step)."""

    name: str
    episodes: int  #: episode budget (paper 5.2: 100,000 / 50,000 / 30,000 / 20,000)
    n_goals: int = 1  #: goals per episode (subgoals + final)
    max_episode_steps: int = 400  #: time limit of an episode in this stage (truncation)
    n_goals_max: int = 0  #: > n_goals: goals per mission drawn uniformly from n_goals..n_goals_max
    leg_length_m: tuple[float, float] = (15_000.0, 22_000.0)  #: distance between successive goals
    turn_deg: tuple[float, float] = (60.0, 120.0)  #: magnitude of each new leg's turn from the previous leg
    sharp_turn_fraction: float = 0.0  #: share of turns drawn from ``sharp_turn_deg`` instead of ``turn_deg``
    sharp_turn_deg: tuple[float, float] = (150.0, 180.0)  #: magnitude range of those sharp turns
    turn_direction: Literal["random", "toward_start"] = "random"  #: unbiased, or the legacy (biased) rule
    reversal_fraction: float = 0.0  #: share of missions with >= 2 turns whose turn direction changes once
    altitude_jitter_m: float = 1000.0  #: uniform half-width of a new goal's altitude change
    altitude_band_m: tuple[float, ...] = ()  #: (lo, hi): new goals' altitude uniform in it (replaces the jitter)
    first_goal: Literal["candidates", "random"] = "candidates"  #: stage-1 candidate, or a random first leg
    first_bearing_deg: float = 90.0  #: first_goal = "random": bearing within +- this of the start heading
    success_threshold: float = 0.0  #: > 0: this stage's promotion threshold (0: the curriculum's)
    ent_coef_scale: float = 1.0  #: factor on the algorithm's ``ent_coef`` while this stage trains
    learning_rate_scale: float = 1.0  #: factor on the algorithm's ``learning_rate`` while this stage trains

    def validate(self) -> None:
        check_plain_name("stage name", self.name, "it becomes the file name policies/<stage>.zip of a run")
        where = f"stage {self.name!r}"
        require(self.episodes >= 1, f"{where}: episodes={self.episodes} must be >= 1")
        require(self.n_goals >= 1, f"{where}: n_goals={self.n_goals} must be >= 1")
        require(
            self.n_goals_max == 0 or self.n_goals_max >= self.n_goals,
            f"{where}: n_goals_max={self.n_goals_max} must be 0 (fixed n_goals) or >= n_goals={self.n_goals}",
        )
        require(
            self.max_episode_steps >= 1,
            f"{where}: max_episode_steps={self.max_episode_steps} must be >= 1 (agent steps of 1 s)",
        )
        require(
            len(self.leg_length_m) == 2 and 0 < self.leg_length_m[0] <= self.leg_length_m[1],
            f"{where}: leg_length_m={list(self.leg_length_m)} must be [lo, hi] with 0 < lo <= hi",
        )
        require(
            len(self.turn_deg) == 2 and 0 <= self.turn_deg[0] <= self.turn_deg[1] <= 180,
            f"{where}: turn_deg={list(self.turn_deg)} must be [lo, hi] within [0, 180]",
        )
        require(
            0.0 <= self.sharp_turn_fraction <= 1.0,
            f"{where}: sharp_turn_fraction={self.sharp_turn_fraction} must be in [0, 1] (0: every turn from turn_deg)",
        )
        require(
            len(self.sharp_turn_deg) == 2 and 0 <= self.sharp_turn_deg[0] <= self.sharp_turn_deg[1] <= 180,
            f"{where}: sharp_turn_deg={list(self.sharp_turn_deg)} must be [lo, hi] within [0, 180]",
        )
        require(
            self.turn_direction in ("random", "toward_start"),
            f"{where}: turn_direction={self.turn_direction!r} must be 'random' or 'toward_start'",
        )
        require(
            0.0 <= self.reversal_fraction <= 1.0,
            f"{where}: reversal_fraction={self.reversal_fraction} must be in [0, 1]",
        )
        require(self.altitude_jitter_m >= 0, f"{where}: altitude_jitter_m must be >= 0")
        require(
            len(self.altitude_band_m) in (0, 2)
            and (not self.altitude_band_m or 0 < self.altitude_band_m[0] <= self.altitude_band_m[1]),
            f"{where}: altitude_band_m={list(self.altitude_band_m)} must be [] or [lo, hi] with 0 < lo <= hi",
        )
        require(
            self.first_goal in ("candidates", "random"),
            f"{where}: first_goal={self.first_goal!r} must be 'candidates' or 'random'",
        )
        require(0 <= self.first_bearing_deg <= 180, f"{where}: first_bearing_deg must be in [0, 180]")
        require(
            math.isfinite(self.ent_coef_scale) and self.ent_coef_scale >= 0,
            f"{where}: ent_coef_scale={self.ent_coef_scale} must be a finite factor >= 0 (1: [algo]'s value)",
        )
        require(
            math.isfinite(self.learning_rate_scale) and self.learning_rate_scale > 0,
            f"{where}: learning_rate_scale={self.learning_rate_scale} must be a finite factor > 0 (1: [algo]'s value)",
        )
        require(
            0 <= self.success_threshold <= 1,
            f"{where}: success_threshold={self.success_threshold} must be in [0, 1] (0: the curriculum's)",
        )

    @property
    def goal_counts(self) -> tuple[int, int]:
        """(fewest, most) goals of a mission of this stage."""
        return self.n_goals, max(self.n_goals, self.n_goals_max)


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

    def check_world(self, world: WorldBox) -> None:
        """Refuse a stage whose ``altitude_band_m`` leaves the world box's altitudes (goals there could never be
        flown to: the episode ends out of bounds); ``world`` is the env config's box, in which stages are drawn."""
        lo_m, hi_m = world.altitude_min_m, world.altitude_max_m
        for s in self.stages:
            band = s.altitude_band_m
            require(
                not band or lo_m <= band[0] <= band[1] <= hi_m,
                f"stage {s.name!r}: altitude_band_m={list(band)} leaves the world box's altitudes "
                f"[{lo_m:g}, {hi_m:g}] m (world.altitude_min_m, altitude_max_m): its goals would lie outside the box; "
                f"keep the band inside, e.g. [{max(lo_m, min(band[0], hi_m)):g}, {min(band[1], hi_m):g}]"
                if band
                else "",
            )

    def scaled(self, factor: float) -> "CurriculumConfig":
        """The same curriculum with every episode budget multiplied by ``factor`` (quick budgets)."""
        require(factor > 0, f"budget scale {factor} must be > 0")
        from dataclasses import replace

        return replace(
            self, stages=tuple(replace(s, episodes=max(1, int(round(s.episodes * factor)))) for s in self.stages)
        )


@dataclass
class StageSampler:
    """Missions of one stage: a first goal (noisy candidate or random leg), then turned legs.

    ``sample`` redraws a whole mission (up to 200 times) when a leg would leave the world
    box shrunk by ``margin_m``; the box is symmetric about the start track, so redrawing
    does not bias the turn direction.
    """

    stage: StageConfig
    candidates: GoalCandidates
    start: StartState = field(default_factory=StartState)
    world: WorldBox = field(default_factory=WorldBox)
    margin_m: float = 3000.0  #: new goals stay this far inside the world box

    def __post_init__(self) -> None:
        self._centres = self.candidates.centres(self.start)

    def first_goal(self, rng: np.random.Generator) -> np.ndarray:
        s = self.stage
        if s.first_goal == "random":
            bearing = math.radians(self.start.heading_deg + rng.uniform(-s.first_bearing_deg, s.first_bearing_deg))
            length = rng.uniform(*s.leg_length_m)
            return np.array(
                [
                    self.start.north_m + length * math.cos(bearing),
                    self.start.east_m + length * math.sin(bearing),
                    self._altitude(rng, self.start.altitude_m),
                ]
            )
        c = self._centres[rng.integers(len(self._centres))]
        cand = self.candidates
        noise = rng.uniform(-1.0, 1.0, 3) * (cand.noise_north_m, cand.noise_east_m, cand.noise_altitude_m)
        return c + noise

    def _altitude(self, rng: np.random.Generator, previous_m: float) -> float:
        s = self.stage
        if s.altitude_band_m:
            return float(rng.uniform(s.altitude_band_m[0], s.altitude_band_m[1]))
        return float(np.clip(previous_m + rng.uniform(-s.altitude_jitter_m, s.altitude_jitter_m), 1000.0, 12_000.0))

    def turn_signs(self, rng: np.random.Generator, n_turns: int) -> np.ndarray:
        """+1 (right) / -1 (left) per turn: a fair first direction, kept, reversed once in a
        ``reversal_fraction`` of the missions with two or more turns."""
        signs = np.full(n_turns, 1.0 if rng.random() < 0.5 else -1.0)
        if n_turns >= 2 and rng.random() < self.stage.reversal_fraction:
            signs[int(rng.integers(1, n_turns)) :] *= -1.0
        return signs

    def _turn_range(self, rng: np.random.Generator) -> tuple[float, float]:
        """The range one turn's magnitude is drawn from: ``sharp_turn_deg`` with probability
        ``sharp_turn_fraction``, else ``turn_deg``. Draws nothing extra when the fraction is 0,
        so configs without the option sample exactly as before."""
        s = self.stage
        if s.sharp_turn_fraction > 0.0 and rng.random() < s.sharp_turn_fraction:
            return s.sharp_turn_deg
        return s.turn_deg

    def _inside(self, p: np.ndarray) -> bool:
        w, m = self.world, self.margin_m
        return (w.north_min_m + m <= p[0] <= w.north_max_m - m) and (w.east_min_m + m <= p[1] <= w.east_max_m - m)

    def sample(self, rng: np.random.Generator) -> Mission:
        s = self.stage
        lo, hi = s.goal_counts
        n_goals = int(rng.integers(lo, hi + 1)) if hi > lo else lo
        start = np.array([self.start.north_m, self.start.east_m, self.start.altitude_m])
        for _attempt in range(200):
            goals = [self.first_goal(rng)]
            signs = self.turn_signs(rng, n_goals - 1)
            prev = start
            for k in range(n_goals - 1):
                g = goals[-1]
                leg = math.atan2(g[1] - prev[1], g[0] - prev[0])
                turn = math.radians(rng.uniform(*self._turn_range(rng)))
                if s.turn_direction == "toward_start":  # legacy rule (biased), kept for old runs
                    home = math.atan2(start[1] - g[1], start[0] - g[0])
                    to_home = (home - leg + math.pi) % (2 * math.pi) - math.pi
                    heading = leg + math.copysign(min(turn, abs(to_home)), to_home)
                else:
                    heading = leg + signs[k] * turn
                length = rng.uniform(*s.leg_length_m)
                new = np.array(
                    [g[0] + length * math.cos(heading), g[1] + length * math.sin(heading), self._altitude(rng, g[2])]
                )
                if not self._inside(new):
                    break
                prev = g
                goals.append(new)
            if len(goals) == n_goals and self._inside(goals[0]):
                return Mission(tuple((float(g[0]), float(g[1]), float(g[2])) for g in goals), name=s.name)
        raise ConfigError(
            f"stage {s.name!r}: cannot place {n_goals} goals inside the world box in 200 draws; "
            f"shorten leg_length_m or lower n_goals"
        )


class CurriculumState:
    """Where training stands: stage index, episodes per stage, recent outcomes (resumable)."""

    def __init__(self, config: CurriculumConfig) -> None:
        self.config = config
        self.stage_index = 0
        self.episodes_in_stage = 0
        self.total_episodes = 0
        self.recent: deque[bool] = deque(maxlen=config.success_window)
        self._recent_successes = 0  #: ``sum(self.recent)``, kept as episodes come and go (no pass per episode)

    @property
    def stage(self) -> StageConfig:
        return self.config.stages[self.stage_index]

    @property
    def finished(self) -> bool:
        return self.stage_index >= len(self.config.stages)

    def recent_success_rate(self) -> float:
        """Success share of the last ``success_window`` episodes of this stage (0 before the first).

        The same float as ``np.mean(self.recent)``: an exact count over the exact length.
        """
        return self._recent_successes / len(self.recent) if self.recent else 0.0

    def _remember(self, successes: Iterable[bool]) -> None:
        for s in successes:
            if len(self.recent) == self.recent.maxlen:
                self._recent_successes -= self.recent[0]  # the append below drops it
            self.recent.append(bool(s))
            self._recent_successes += bool(s)

    def record(self, success: bool) -> bool:
        """Count one finished episode; return True when the stage is complete."""
        self.episodes_in_stage += 1
        self.total_episodes += 1
        self._remember((success,))
        cfg = self.config
        if self.episodes_in_stage >= self.stage.episodes:
            return True
        threshold = self.stage.success_threshold or cfg.success_threshold
        return (
            cfg.promotion == "success"
            and len(self.recent) >= cfg.success_window
            and self.recent_success_rate() >= threshold
        )

    def advance(self) -> None:
        self.stage_index += 1
        self.episodes_in_stage = 0
        self.recent.clear()
        self._recent_successes = 0

    def state_dict(self) -> dict:
        return {
            "stage_index": self.stage_index,
            "episodes_in_stage": self.episodes_in_stage,
            "total_episodes": self.total_episodes,
            "recent": [bool(x) for x in self.recent],
            "stage_names": [s.name for s in self.config.stages],
        }

    def load_state_dict(self, d: dict) -> None:
        names = [s.name for s in self.config.stages]
        if d.get("stage_names") != names:
            raise ConfigError(
                f"checkpoint curriculum stages {d.get('stage_names')} differ from the config's {names}; "
                f"resume with the run's own config.resolved.toml"
            )
        self.stage_index, self.episodes_in_stage = int(d["stage_index"]), int(d["episodes_in_stage"])
        self.total_episodes = int(d["total_episodes"])
        self.recent.clear()
        self._recent_successes = 0
        self._remember(d["recent"])
