"""Mission geometry: leg lengths, signed turn angles and distances of a goal sequence (pure numpy).

Definitions (used by the scenario tests, ``uav-harness missions`` and the evaluation tables):

* **legs**: the straight segments start -> g1 -> g2 -> ... -> final goal, the start being the
  start state's position (``north_m``, ``east_m``, ``altitude_m``);
* **bearing** of a leg: its horizontal direction measured from north, clockwise positive
  (``atan2(d_east, d_north)``), since ``east_m`` lies to the right of north;
* **turn at subgoal k**: the signed heading change from the incoming leg to the outgoing leg,
  wrapped to (-180, 180] degrees; positive = right turn (clockwise), negative = left. A
  mission with n goals has n - 1 such turns (none at the final goal);
* **start turn**: the bearing of the first leg minus the start heading (the turn the aircraft
  must make before its first leg), reported apart from the subgoal turns;
* **max turn**: the largest absolute turn the mission asks for, start turn included;
* **leg length**: the 3D distance between a leg's end points (altitude included);
* **final to start**: the horizontal distance from the final goal to the start position.

Functions take a mission (anything with ``goals_m``, e.g. :class:`harness.envs.Mission`, or an
``(n, 3)`` array of goals) and a start (anything with ``north_m``, ``east_m``, ``altitude_m``,
``heading_deg``, e.g. :class:`harness.envs.StartState`). Nothing here imports simulation code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

__all__ = [
    "StartLike",
    "MissionGeometry",
    "goals_array",
    "points_m",
    "point_rows",
    "leg_lengths_m",
    "bearings_deg",
    "start_turn_deg",
    "turns_deg",
    "max_turn_deg",
    "final_to_start_m",
    "polyline_length_m",
    "mission_geometry",
    "wrap_deg",
    "turn_sign_changes",
]


class StartLike(Protocol):
    """The parts of a start state the geometry needs (:class:`harness.envs.StartState` has them)."""

    @property
    def north_m(self) -> float: ...
    @property
    def east_m(self) -> float: ...
    @property
    def altitude_m(self) -> float: ...
    @property
    def heading_deg(self) -> float: ...


def wrap_deg(angle_deg: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle to (-180, 180] degrees."""
    out = 180.0 - np.mod(180.0 - np.asarray(angle_deg, dtype=np.float64), 360.0)
    return float(out) if np.ndim(out) == 0 else out


def goals_array(mission: Any) -> np.ndarray:
    """The goals of ``mission`` (a Mission or an array of ``(north_m, east_m, altitude_m)``) as ``(n, 3)``."""
    goals = getattr(mission, "goals_m", mission)
    arr = np.asarray(goals, dtype=np.float64).reshape(-1, 3)
    if len(arr) == 0:
        raise ValueError("a mission needs at least one goal (north_m, east_m, altitude_m)")
    return arr


def points_m(mission: Any, start: StartLike) -> np.ndarray:
    """``(n + 1, 3)`` points: the start position, then every goal in order."""
    s = np.array([[start.north_m, start.east_m, start.altitude_m]], dtype=np.float64)
    return np.concatenate([s, goals_array(mission)])


def point_rows(mission: Any, start: StartLike) -> list[dict[str, Any]]:
    """The start (``goal_index`` -1, ``kind`` ``start``), then every goal (``subgoal``, the last ``final``).

    Rows of ``goal_index, kind, north_m, east_m, altitude_m``: the points of ``missions.csv``
    (``docs/data-contracts.md``) and of ``uav-harness missions --plot``.
    """
    rows: list[dict[str, Any]] = [
        dict(goal_index=-1, kind="start", north_m=start.north_m, east_m=start.east_m, altitude_m=start.altitude_m)
    ]
    goals = mission.goals_m
    for k, g in enumerate(goals):
        kind = "final" if k == len(goals) - 1 else "subgoal"
        rows.append(dict(goal_index=k, kind=kind, north_m=g[0], east_m=g[1], altitude_m=g[2]))
    return rows


def leg_lengths_m(mission: Any, start: StartLike) -> list[float]:
    """3D length of every leg, start -> g1 first (one per goal)."""
    return [float(x) for x in np.linalg.norm(np.diff(points_m(mission, start), axis=0), axis=1)]


def polyline_length_m(mission: Any, start: StartLike) -> float:
    """Length of the polyline start -> goals (the shortest path through the goal centres)."""
    return float(sum(leg_lengths_m(mission, start)))


def bearings_deg(mission: Any, start: StartLike) -> list[float]:
    """Horizontal bearing of every leg in degrees from north, clockwise positive, in (-180, 180]."""
    d = np.diff(points_m(mission, start), axis=0)
    return [float(wrap_deg(math.degrees(math.atan2(de, dn)))) for dn, de, _ in d]


def start_turn_deg(mission: Any, start: StartLike) -> float:
    """Bearing of the first leg minus the start heading, wrapped to (-180, 180] (right positive)."""
    return float(wrap_deg(bearings_deg(mission, start)[0] - start.heading_deg))


def turns_deg(mission: Any, start: StartLike) -> list[float]:
    """Signed heading change at each subgoal (incoming leg -> outgoing leg), right positive; n - 1 values."""
    b = bearings_deg(mission, start)
    return [float(wrap_deg(b2 - b1)) for b1, b2 in zip(b[:-1], b[1:])]


def max_turn_deg(mission: Any, start: StartLike) -> float:
    """The largest absolute turn the mission asks for: start turn and every subgoal turn."""
    return float(max(abs(t) for t in [start_turn_deg(mission, start), *turns_deg(mission, start)]))


def final_to_start_m(mission: Any, start: StartLike) -> float:
    """Horizontal distance from the final goal to the start position."""
    g = goals_array(mission)[-1]
    return float(math.hypot(g[0] - start.north_m, g[1] - start.east_m))


def turn_sign_changes(turns: Sequence[float], min_abs_deg: float = 0.0) -> int:
    """How often the turn direction flips along ``turns``, counting only turns with ``|turn| >= min_abs_deg``."""
    signs = [math.copysign(1.0, t) for t in turns if abs(t) >= min_abs_deg and t != 0.0]
    return sum(1 for a, b in zip(signs[:-1], signs[1:]) if a != b)


@dataclass(frozen=True)
class MissionGeometry:
    """Every geometric figure of one mission relative to one start (see the module docstring)."""

    n_goals: int
    leg_lengths_m: tuple[float, ...]  #: one per goal, start -> g1 first
    start_turn_deg: float
    turns_deg: tuple[float, ...]  #: one per subgoal
    max_turn_deg: float
    final_to_start_m: float
    altitude_min_m: float  #: lowest goal altitude
    altitude_max_m: float  #: highest goal altitude
    polyline_length_m: float

    @property
    def n_subgoals(self) -> int:
        return self.n_goals - 1

    @property
    def reverses(self) -> bool:
        """True when the turns at the subgoals change sign at least once."""
        return turn_sign_changes(self.turns_deg) > 0

    @property
    def first_turn_left(self) -> bool | None:
        """Whether the first subgoal turn goes left (None for a single-goal mission)."""
        return (self.turns_deg[0] < 0) if self.turns_deg else None


def mission_geometry(mission: Any, start: StartLike) -> MissionGeometry:
    """All figures of :class:`MissionGeometry` for ``mission`` flown from ``start``."""
    g = goals_array(mission)
    legs = leg_lengths_m(g, start)
    return MissionGeometry(
        n_goals=len(g),
        leg_lengths_m=tuple(legs),
        start_turn_deg=start_turn_deg(g, start),
        turns_deg=tuple(turns_deg(g, start)),
        max_turn_deg=max_turn_deg(g, start),
        final_to_start_m=final_to_start_m(g, start),
        altitude_min_m=float(g[:, 2].min()),
        altitude_max_m=float(g[:, 2].max()),
        polyline_length_m=float(sum(legs)),
    )
