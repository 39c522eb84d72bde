"""Missions (waypoint sequences), the world box, and mission samplers.

A :class:`Mission` is an ordered list of goals (subgoals, then the final goal), each a
point ``(north_m, east_m, altitude_m)`` in the local frame of ``docs/assumptions.md``.
The env reveals one goal at a time: the agent only ever sees the active goal.

A *sampler* is any object with ``sample(rng) -> Mission``; the env calls it at every reset
with its own seeded ``np.random.Generator``. Curricula (``harness.curriculum``) provide
samplers for the paper's stages; :class:`FixedMission` replays one mission.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from harness.config import ConfigError, require


def _metres(value: float) -> str:
    """A distance as short plain text: ``200000``, ``-12.5`` (no exponent, no trailing zeros)."""
    return f"{float(value):.1f}".rstrip("0").rstrip(".")


@dataclass(frozen=True)
class WorldBox:
    """The paper's 100 x 200 x 30 km world (section 3.1), in the local frame.

    ``north_m`` spans 200 km forward of the southern edge, ``east_m`` 100 km centred on the
    start track, ``altitude_m`` 0-30 km above sea level (ground at 0 m). Leaving it ends the
    episode with the paper's -10 reward.
    """

    north_min_m: float = 0.0
    north_max_m: float = 200_000.0
    east_min_m: float = -50_000.0
    east_max_m: float = 50_000.0
    altitude_min_m: float = 0.0
    altitude_max_m: float = 30_000.0

    def validate(self) -> None:
        require(self.north_max_m > self.north_min_m, "world: need north_min_m < north_max_m")
        require(self.east_max_m > self.east_min_m, "world: need east_min_m < east_max_m")
        require(self.altitude_max_m > self.altitude_min_m, "world: need altitude_min_m < altitude_max_m")

    def contains(self, point: Sequence[float]) -> bool:
        n, e, h = point
        return (
            self.north_min_m <= n <= self.north_max_m
            and self.east_min_m <= e <= self.east_max_m
            and self.altitude_min_m <= h <= self.altitude_max_m
        )

    def violation(self, point: Sequence[float]) -> str | None:
        """Why ``point`` is outside the box (the first coordinate beyond its range), or None inside.

        The altitude floor is the ground limit, so a waypoint under it reads "below the
        ground limit"; every message names the value and the allowed range.
        """
        names = ("north_m", "east_m", "altitude_m")
        ranges = (
            (self.north_min_m, self.north_max_m),
            (self.east_min_m, self.east_max_m),
            (self.altitude_min_m, self.altitude_max_m),
        )
        for name, value, (lo, hi) in zip(names, point, ranges):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not np.isfinite(value):
                return f"{name} {value!r} is not a finite number (allowed {name} {_metres(lo)}..{_metres(hi)} m)"
            allowed = f"(allowed {name} {_metres(lo)}..{_metres(hi)} m)"
            if value < lo:
                limit = "the ground limit" if name == "altitude_m" else "the limit"
                return f"{name} {_metres(value)} is below {limit} {_metres(lo)} m {allowed}"
            if value > hi:
                return f"{name} {_metres(value)} is above the limit {_metres(hi)} m {allowed}"
        return None

    def describe(self) -> str:
        """The box as text: ``north [0, 200000] m, east [...] m, altitude [...] m``."""
        return (
            f"north [{self.north_min_m:.0f}, {self.north_max_m:.0f}] m, east [{self.east_min_m:.0f}, "
            f"{self.east_max_m:.0f}] m, altitude [{self.altitude_min_m:.0f}, {self.altitude_max_m:.0f}] m"
        )

    def as_array(self) -> np.ndarray:
        return np.array(
            [
                self.north_min_m,
                self.north_max_m,
                self.east_min_m,
                self.east_max_m,
                self.altitude_min_m,
                self.altitude_max_m,
            ],
            dtype=np.float64,
        )


@dataclass(frozen=True)
class StartState:
    """Initial state of every episode (paper 5.2: a fixed initial point)."""

    north_m: float = 20_000.0
    east_m: float = 0.0
    altitude_m: float = 5_000.0
    airspeed_mps: float = 250.0
    heading_deg: float = 0.0
    flight_path_deg: float = 0.0

    def validate(self) -> None:
        require(self.airspeed_mps > 0, f"start.airspeed_mps={self.airspeed_mps} must be > 0")


@dataclass(frozen=True)
class Mission:
    """An ordered goal sequence; the last goal is the final goal, the others are subgoals."""

    goals_m: tuple[tuple[float, float, float], ...]
    name: str = "mission"
    start: StartState | None = None  #: overrides the env's start state when given

    @property
    def n_goals(self) -> int:
        return len(self.goals_m)

    def as_array(self) -> np.ndarray:
        return np.asarray(self.goals_m, dtype=np.float64).reshape(-1, 3)

    def check_inside(self, world: WorldBox) -> None:
        """Raise :class:`ConfigError` naming the first goal outside ``world``."""
        require(
            self.n_goals >= 1, f"mission {self.name!r} has no goals; give at least one (north_m, east_m, altitude_m)"
        )
        for i, g in enumerate(self.goals_m):
            if len(g) != 3:
                raise ConfigError(
                    f"mission {self.name!r} goal {i} = {tuple(g)} has {len(g)} values; give "
                    f"(north_m, east_m, altitude_m)"
                )
            why = world.violation(g)
            if why is not None:
                raise ConfigError(
                    f"mission {self.name!r} goal {i} = {tuple(g)} lies outside the world box: {why}; "
                    f"the box is {world.describe()}; move the waypoint inside the box"
                )


def parse_goals(goals: object, where: str) -> tuple[tuple[float, float, float], ...]:
    """Waypoints as float triples, or :class:`ConfigError` naming the first bad entry (``where`` says whose).

    Accepts any sequence of ``(north_m, east_m, altitude_m)`` numbers (lists, tuples, arrays, TOML
    arrays); rejects strings, booleans, NaN/inf, wrong lengths and an empty list.
    """
    fix = "give a list of [north_m, east_m, altitude_m] numbers, e.g. [[60000.0, 0.0, 5000.0]]"
    if isinstance(goals, (str, bytes)) or not isinstance(goals, (Sequence, np.ndarray)) or len(goals) == 0:
        raise ConfigError(f"{where} = {goals!r} is not a non-empty list of waypoints; {fix}")
    out = []
    for i, g in enumerate(goals):
        if isinstance(g, (str, bytes)) or not isinstance(g, (Sequence, np.ndarray)) or len(g) != 3:
            raise ConfigError(
                f"{where}: waypoint {i} = {g!r} is not three numbers (north_m, east_m, altitude_m); {fix}"
            )
        for name, x in zip(("north_m", "east_m", "altitude_m"), g):
            if (
                isinstance(x, (bool, np.bool_))
                or not isinstance(x, (int, float, np.integer, np.floating))
                or not np.isfinite(x)
            ):
                raise ConfigError(f"{where}: waypoint {i} {name} = {x!r} is not a finite number; {fix}")
        out.append((float(g[0]), float(g[1]), float(g[2])))
    return tuple(out)


class MissionSampler(Protocol):
    """Draws a mission per episode from the env's seeded generator."""

    def sample(self, rng: np.random.Generator) -> Mission: ...


@dataclass(frozen=True)
class FixedMission:
    """A sampler that always returns the same mission (test missions, demos)."""

    mission: Mission

    def sample(self, rng: np.random.Generator) -> Mission:
        return self.mission


def as_sampler(mission_or_sampler: object, world: WorldBox | None = None) -> MissionSampler:
    """Accept a Mission, a sampler, or a list of (north_m, east_m, altitude_m) waypoints.

    With ``world``, a fixed mission (a Mission or waypoints) is checked inside it now, so a
    bad goal fails where the env is built rather than at its first reset.
    """
    if isinstance(mission_or_sampler, (list, tuple, np.ndarray)):
        mission_or_sampler = Mission(parse_goals(mission_or_sampler, "mission waypoints"), name="waypoints")
    if isinstance(mission_or_sampler, Mission):
        if world is not None:
            mission_or_sampler.check_inside(world)
        return FixedMission(mission_or_sampler)
    if hasattr(mission_or_sampler, "sample"):
        return mission_or_sampler
    raise ConfigError(
        f"mission={mission_or_sampler!r} is not a Mission, a sampler with .sample(rng), or a list of waypoints"
    )


@dataclass(frozen=True)
class UniformGoalSampler:
    """One goal drawn uniformly in a box around the start (a simple default for tests/demos)."""

    north_range_m: tuple[float, float] = (35_000.0, 50_000.0)
    east_range_m: tuple[float, float] = (-15_000.0, 15_000.0)
    altitude_range_m: tuple[float, float] = (3_000.0, 7_000.0)
    name: str = "uniform"

    def sample(self, rng: np.random.Generator) -> Mission:
        u = rng.random(3).tolist()
        g = tuple(
            lo + x * (hi - lo) for x, (lo, hi) in zip(u, (self.north_range_m, self.east_range_m, self.altitude_range_m))
        )
        return Mission((g,), name=self.name)
