"""Fly a user's own mission: waypoints in, trajectory, goal reach times and a summary out.

Library side of ``uav-harness fly`` (the command is :mod:`harness.commands.fly`; plotting is
:mod:`harness.reporting.flight`). Nothing here parses arguments or draws.

* **Waypoints** come as ``N,E,ALT`` text (metres in the env frame of ``docs/assumptions.md``),
  as ``LAT,LON,ALT`` text with a reference point (the ACMI export's flat-earth geodesy,
  :func:`harness.acmi.geodetic_to_local`), or from a file: TOML ``goals = [[N, E, ALT], ...]``
  or CSV with a header ``north_m,east_m,altitude_m`` (or ``lat_deg,lon_deg,altitude_m``).
  Every bad value is refused before flight with one line naming it and the allowed range
  (:class:`~harness.config.ConfigError`); the world box check is
  :meth:`harness.envs.missions.WorldBox.violation`.
* **Timed events** (``--script FILE.toml``) change the goals in flight through
  :meth:`GoalCore.append_goal` / :meth:`~GoalCore.replace_next` / :meth:`~GoalCore.set_goals`::

      [[event]]
      at_s = 300                  # sim time (s) at which the change is made
      append = [26000, -8000, 5000]

  ``replace_next = [N, E, ALT]`` replaces the goal being flown to; ``set_goals = [[N, E, ALT], ...]``
  replaces the active goal and all later ones. An event applies at the first agent step
  at or after ``at_s`` to every copy still flying.
* **Flying** uses :func:`harness.evaluate.run_case`: ``trials`` seeded copies (seed ``seed + t``,
  start perturbed like an evaluation trial) in one :class:`~harness.envs.core.GoalCore`,
  batched on the point mass, over worker processes on JSBSim (backend option ``n_workers``).
  A :class:`FlightRecorder` hooked into it applies the events, records when each goal was
  reached and drives the live progress line.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Sequence, TextIO

import numpy as np
import pandas as pd

from harness.acmi import DEFAULT_REFERENCE_LAT_DEG, DEFAULT_REFERENCE_LON_DEG, geodetic_to_local
from harness.config import ConfigError, load_aircraft, load_toml
from harness.envs.config import EnvConfig
from harness.envs.core import GoalCore
from harness.envs.missions import Mission, StartState, WorldBox, parse_goals
from harness.evaluate import run_case
from harness.missiongeom import polyline_length_m
from harness.reasons import mission_success

Point = tuple[float, float, float]

#: The reference latitude is limited so the flat-earth conversion (``N cos(lat0)``) stays sound.
REFERENCE_LAT_LIMIT_DEG = 85.0
SCENARIO = "fly"  #: ``scenario`` column of the flight's tables
EventAction = Literal["append", "replace_next", "set_goals"]
EVENT_ACTIONS: tuple[EventAction, ...] = ("append", "replace_next", "set_goals")


@dataclass(frozen=True)
class Waypoint:
    """One goal in the env frame and where the user wrote it (for error messages)."""

    north_m: float
    east_m: float
    altitude_m: float
    source: str  #: e.g. ``--goal '55000,0,5000'`` or ``route.csv line 3``

    @property
    def point(self) -> Point:
        return (self.north_m, self.east_m, self.altitude_m)


@dataclass(frozen=True)
class GoalEvent:
    """A timed change of the goals (one ``[[event]]`` of a script)."""

    at_s: float  #: sim time (s) at which it is applied
    action: EventAction
    goals: tuple[Point, ...]  #: one goal for append / replace_next, one or more for set_goals
    source: str  #: ``script.toml event 1``

    def describe(self) -> str:
        pts = "; ".join(f"({n:.0f}, {e:.0f}, {h:.0f})" for n, e, h in self.goals)
        return f"{self.action} {pts} at {self.at_s:g} s"


# ----------------------------------------------------------------------------- parsing
def _numbers(text: str, names: Sequence[str], source: str, example: str) -> list[float]:
    """Split ``a,b,c`` into floats; ConfigError naming the bad item and the expected form."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != len(names):
        raise ConfigError(f"{source}: {text!r} has {len(parts)} values; write {','.join(names)} (e.g. {example})")
    out = []
    for name, p in zip(names, parts):
        try:
            v = float(p)
        except ValueError:
            raise ConfigError(
                f"{source}: {name} {p!r} is not a number; write {','.join(names)} (e.g. {example})"
            ) from None
        if not math.isfinite(v):
            raise ConfigError(
                f"{source}: {name} {p!r} is not a finite number; write {','.join(names)} (e.g. {example})"
            )
        out.append(v)
    return out


def parse_goal(text: str, source: str | None = None) -> Waypoint:
    """``"N,E,ALT"`` (metres) -> :class:`Waypoint` (range checks: :func:`check_waypoints`)."""
    src = source or f"--goal {text!r}"
    n, e, h = _numbers(text, ("N", "E", "ALT"), src, "55000,0,5000")
    return Waypoint(n, e, h, src)


def check_reference(ref_lat_deg: float, ref_lon_deg: float) -> None:
    """Refuse a reference point the flat-earth conversion cannot use (one-line ConfigError)."""
    if not (math.isfinite(ref_lat_deg) and abs(ref_lat_deg) <= REFERENCE_LAT_LIMIT_DEG):
        raise ConfigError(
            f"--ref-lat {ref_lat_deg!r} is outside the allowed -{REFERENCE_LAT_LIMIT_DEG:g}.."
            f"{REFERENCE_LAT_LIMIT_DEG:g} deg (the flat-earth conversion degrades towards the poles)"
        )
    if not (math.isfinite(ref_lon_deg) and -180.0 <= ref_lon_deg <= 180.0):
        raise ConfigError(f"--ref-lon {ref_lon_deg!r} is outside the allowed -180..180 deg")


def latlon_waypoint(
    lat_deg: float,
    lon_deg: float,
    altitude_m: float,
    source: str,
    ref_lat_deg: float = DEFAULT_REFERENCE_LAT_DEG,
    ref_lon_deg: float = DEFAULT_REFERENCE_LON_DEG,
) -> Waypoint:
    """A latitude/longitude/altitude point -> :class:`Waypoint` about the reference point.

    The reference point is the env frame's origin (``north_m = east_m = 0``), as in the
    ACMI export, so a flight written with the same ``--ref-lat/--ref-lon`` replays at the
    given coordinates in Tacview.
    """
    check_reference(ref_lat_deg, ref_lon_deg)
    if not -90.0 <= lat_deg <= 90.0:
        raise ConfigError(f"{source}: latitude {lat_deg:g} is outside the allowed -90..90 deg")
    if not -180.0 <= lon_deg <= 180.0:
        raise ConfigError(f"{source}: longitude {lon_deg:g} is outside the allowed -180..180 deg")
    north, east = geodetic_to_local(lat_deg, lon_deg, ref_lat_deg, ref_lon_deg)
    return Waypoint(float(north), float(east), float(altitude_m), source)


def parse_latlon(
    text: str,
    ref_lat_deg: float = DEFAULT_REFERENCE_LAT_DEG,
    ref_lon_deg: float = DEFAULT_REFERENCE_LON_DEG,
    source: str | None = None,
) -> Waypoint:
    """``"LAT,LON,ALT"`` (degrees, degrees, metres above sea level) -> :class:`Waypoint`."""
    src = source or f"--latlon {text!r}"
    lat, lon, h = _numbers(text, ("LAT", "LON", "ALT"), src, "36.3,125.0,5000")
    return latlon_waypoint(lat, lon, h, src, ref_lat_deg, ref_lon_deg)


def _triple(value: Any, source: str) -> Point:
    """A TOML ``[N, E, ALT]`` array -> floats (ConfigError naming the value: :func:`parse_goals`)."""
    return parse_goals([value], source)[0]


def load_waypoints(
    path: str | Path, ref_lat_deg: float = DEFAULT_REFERENCE_LAT_DEG, ref_lon_deg: float = DEFAULT_REFERENCE_LON_DEG
) -> list[Waypoint]:
    """Waypoints from a ``.toml`` (``goals = [[N, E, ALT], ...]``) or ``.csv`` file.

    CSV: a header row naming ``north_m,east_m,altitude_m`` or ``lat_deg,lon_deg,altitude_m``
    (other columns are ignored), then one waypoint per row. Errors name the file and line.
    """
    p = Path(path)
    if p.suffix.lower() == ".toml":
        data = load_toml(p, "waypoint file")
        unknown = sorted(set(data) - {"goals"})
        if unknown:
            raise ConfigError(f"{p}: unknown key(s) {unknown}; a waypoint file holds goals = [[N, E, ALT], ...]")
        if "goals" not in data:
            raise ConfigError(f"{p}: no goals = [[N, E, ALT], ...] list; add one (metres in the env frame)")
        goals = parse_goals(data["goals"], f"{p} goals")
        return [Waypoint(*g, f"{p} goals[{k}]") for k, g in enumerate(goals)]
    if p.suffix.lower() == ".csv":
        if not p.is_file():
            raise ConfigError(f"waypoint file {str(p)!r} does not exist; check the path")
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError as e:
            raise ConfigError(
                f"waypoint file {str(p)!r} is not UTF-8 text ({e.reason} at byte {e.start}); save it as a UTF-8 "
                f"CSV with a header north_m,east_m,altitude_m"
            ) from e
        rows = list(csv.reader(io.StringIO(text)))
        rows = [r for r in rows if any(c.strip() for c in r)]
        if not rows:
            raise ConfigError(f"{p}: empty file; write a header north_m,east_m,altitude_m and one waypoint per row")
        header = [c.strip() for c in rows[0]]
        for cols, geo in ((("north_m", "east_m", "altitude_m"), False), (("lat_deg", "lon_deg", "altitude_m"), True)):
            if all(c in header for c in cols):
                break
        else:
            raise ConfigError(
                f"{p} line 1: header {header} lacks north_m,east_m,altitude_m (or "
                f"lat_deg,lon_deg,altitude_m); write one of these column sets"
            )
        pos = [header.index(c) for c in cols]
        out = []
        for line_no, row in enumerate(rows[1:], start=2):
            src = f"{p} line {line_no}"
            if len(row) < len(header):
                raise ConfigError(f"{src}: {','.join(row)!r} has {len(row)} columns, the header has {len(header)}")
            text = ",".join(row[j] for j in pos)
            out.append(parse_latlon(text, ref_lat_deg, ref_lon_deg, src) if geo else parse_goal(text, src))
        return out
    raise ConfigError(f"waypoint file {str(p)!r} must end in .toml or .csv")


def check_waypoints(waypoints: Sequence[Waypoint], world: WorldBox) -> None:
    """Refuse an empty list or a waypoint outside ``world`` (below the ground limit included)."""
    if not waypoints:
        raise ConfigError(
            "no waypoints given; add --goal N,E,ALT (metres), --latlon LAT,LON,ALT or "
            "--waypoints FILE (at least one goal)"
        )
    for w in waypoints:
        why = world.violation(w.point)
        if why is not None:
            raise ConfigError(f"{w.source}: {why}; move the waypoint inside the world box ({world.describe()})")


def load_script(path: str | Path, world: WorldBox, max_time_s: float) -> list[GoalEvent]:
    """The timed events of a script file, validated (times, actions, goals inside ``world``)."""
    p = Path(path)
    data = load_toml(p, "script file")
    unknown = sorted(set(data) - {"event"})
    if unknown:
        raise ConfigError(
            f"{p}: unknown key(s) {unknown}; a script holds [[event]] tables (at_s = 300, append = [N, E, ALT])"
        )
    raw = data.get("event")
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{p}: no [[event]] tables; add one, e.g. [[event]] at_s = 300, append = [N, E, ALT]")
    events = []
    for k, ev in enumerate(raw, start=1):
        src = f"{p} event {k}"
        if not isinstance(ev, dict):
            raise ConfigError(f"{src}: must be a table ([[event]]) with at_s and one of {list(EVENT_ACTIONS)}")
        extra = sorted(set(ev) - {"at_s", *EVENT_ACTIONS})
        if extra:
            raise ConfigError(f"{src}: unknown key(s) {extra}; allowed: at_s and one of {list(EVENT_ACTIONS)}")
        at = ev.get("at_s")
        if (
            isinstance(at, bool)
            or not isinstance(at, (int, float))
            or not math.isfinite(at)
            or not 0 <= at < max_time_s
        ):
            raise ConfigError(
                f"{src}: at_s = {at!r} must be a number of seconds in 0..{max_time_s:g} (before --max-time-s)"
            )
        actions = [a for a in EVENT_ACTIONS if a in ev]
        if len(actions) != 1:
            raise ConfigError(f"{src}: give exactly one of {list(EVENT_ACTIONS)} (found {actions or 'none'})")
        action = actions[0]
        where = f"{src} {action}"
        if action == "set_goals":
            goals = parse_goals(ev[action], where)
        else:
            goals = (_triple(ev[action], where),)
        check_waypoints([Waypoint(*g, where) for g in goals], world)
        events.append(GoalEvent(float(at), action, goals, src))
    return sorted(events, key=lambda e: e.at_s)


def check_reachable(
    start: StartState,
    waypoints: Sequence[Waypoint],
    events: Sequence[GoalEvent],
    airspeed_max_mps: float,
    max_time_s: float,
    given_s: float | None = None,
) -> None:
    """Refuse a mission that cannot be flown within ``max_time_s`` even at the top airspeed.

    The bound is the polyline start -> waypoints -> appended goals flown at the aircraft's
    maximum airspeed: a mission failing it is unreachable whatever the policy. ``given_s``:
    the ``--max-time-s`` as the user gave it, quoted in the message (``max_time_s`` is the
    limit in whole agent steps it was rounded up to); default ``max_time_s``.
    """
    pts = [w.point for w in waypoints] + [g for e in events if e.action == "append" for g in e.goals]
    length_m = polyline_length_m(np.asarray(pts), start)
    need_s = length_m / airspeed_max_mps
    if need_s > max_time_s:
        least_s = math.ceil(need_s * 10) / 10  # rounded up: the limit the message names passes this check
        if least_s < need_s:  # float rounding of need_s * 10
            least_s = round(least_s + 0.1, 1)
        raise ConfigError(
            f"the mission is {length_m / 1000:.0f} km of legs from the start; even at the top airspeed "
            f"{airspeed_max_mps:g} m/s that takes {least_s:g} s > --max-time-s "
            f"{max_time_s if given_s is None else given_s:g}; "
            f"raise --max-time-s (allowed range: >= {least_s:g} s) or shorten the mission"
        )


# ----------------------------------------------------------------------------- flying
@dataclass
class ProgressState:
    """One aircraft's instantaneous numbers for the live progress display."""

    t_s: float
    goal: int  #: 1-based index of the active goal
    n_goals: int
    distance_m: float
    altitude_m: float
    airspeed_mps: float
    fuel_kg: float
    running: int  #: copies still flying
    trials: int
    successes: int  #: finished copies that reached every goal
    copy: int = 0  #: which copy the numbers are of (the first one still flying)


def format_progress(s: ProgressState) -> str:
    """One line: sim time, active goal, distance to it, altitude, speed, fuel (and copies flying)."""
    if s.running == 0:
        return f"t {s.t_s:5.0f} s | finished: {s.successes}/{s.trials} reached every goal"
    line = (
        f"t {s.t_s:5.0f} s | goal {min(s.goal, s.n_goals)}/{s.n_goals} | {s.distance_m / 1000:6.1f} km to go | "
        f"alt {s.altitude_m:6.0f} m | {s.airspeed_mps:4.0f} m/s | fuel {s.fuel_kg:5.0f} kg"
    )
    if s.trials > 1:
        line += f" | copy {s.copy}; {s.running}/{s.trials} flying, {s.successes} succeeded"
    return line


class ProgressPrinter:
    """Live progress on ``stream``: one updating line on a TTY, plain periodic lines otherwise.

    ``update`` may be called every step; on a TTY the line is redrawn at most every
    ``tty_interval_s`` of wall time, otherwise a line is printed every ``plain_every_s`` of
    sim time. ``note`` prints a message on its own line (goal reached, event applied).
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        tty: bool | None = None,
        plain_every_s: float = 60.0,
        tty_interval_s: float = 0.1,
    ) -> None:
        self.stream = stream or sys.stderr
        self.tty = bool(tty if tty is not None else getattr(self.stream, "isatty", lambda: False)())
        self.plain_every_s = plain_every_s
        self.tty_interval_s = tty_interval_s
        self._last_wall = -math.inf
        self._next_plain_s = 0.0
        self._open_line = False

    def update(self, state: ProgressState, final: bool = False) -> None:
        line = format_progress(state)
        if self.tty:
            now = time.monotonic()
            if final or now - self._last_wall >= self.tty_interval_s:
                self.stream.write("\r" + line + "\x1b[K")
                self.stream.flush()
                self._open_line = True
                self._last_wall = now
        elif final or state.t_s >= self._next_plain_s:
            self.stream.write(line + "\n")
            self.stream.flush()
            self._next_plain_s = state.t_s + self.plain_every_s

    def note(self, message: str) -> None:
        self.close()
        self.stream.write(message + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._open_line:
            self.stream.write("\n")
            self.stream.flush()
            self._open_line = False


@dataclass
class FlightRecorder:
    """The :func:`~harness.evaluate.run_case` hook: applies events, records reach times, shows progress.

    After the flight: ``reach_time_s[(trial, goal_index)]``, ``added_at_s[(trial, goal_index)]``
    (goals given by an event), ``removed`` (goals an event took away, with when) and
    ``event_log`` (every event per trial: applied at which time, or why not).
    """

    events: Sequence[GoalEvent]
    agent_dt_s: float
    progress: ProgressPrinter | None = None
    reach_time_s: dict[tuple[int, int], float] = field(default_factory=dict)
    added_at_s: dict[tuple[int, int], float] = field(default_factory=dict)
    removed: list[dict] = field(default_factory=list)
    event_log: list[dict] = field(default_factory=list)
    end_time_s: dict[int, float] = field(default_factory=dict)
    core: GoalCore | None = None
    _next_event: int = 0
    _was_done: np.ndarray | None = None
    _reached: np.ndarray | None = None

    def __call__(self, core: GoalCore, done: np.ndarray) -> None:
        self.core = core
        t_s = float(core.steps[0]) * self.agent_dt_s  # every copy steps in lock-step
        was_done = self._was_done if self._was_done is not None else np.zeros(core.n, bool)
        self._record_reaches(core, was_done, t_s)
        for i in np.flatnonzero(done & ~was_done):
            self.end_time_s[int(i)] = t_s
        while self._next_event < len(self.events) and self.events[self._next_event].at_s <= t_s + 1e-9:
            self._apply(core, self.events[self._next_event], done, t_s)
            self._next_event += 1
        self._was_done = done.copy()
        self._reached = core.reached.copy()
        if self.progress is not None:
            self.progress.update(self._state(core, done, t_s), final=bool(done.all()))

    def finish(self) -> None:
        """Log the events the flight never got to (every copy had ended before their time)."""
        for ev in self.events[self._next_event :]:
            for i in range(self.core.n if self.core is not None else 0):
                self._log(i, ev, None, f"flight ended at {self.end_time_s.get(i, 0.0):g} s")
        self._next_event = len(self.events)

    def _log(self, trial: int, ev: GoalEvent, applied_at_s: float | None, note: str) -> None:
        """One row of the event log: applied at ``applied_at_s`` (None: not applied, ``note`` says why)."""
        self.event_log.append(
            dict(
                trial=trial,
                event=ev.source,
                action=ev.action,
                at_s=ev.at_s,
                applied=applied_at_s is not None,
                applied_at_s=applied_at_s,
                note=note,
            )
        )

    def _record_reaches(self, core: GoalCore, was_done: np.ndarray, t_s: float) -> None:
        prev = self._reached
        now = core.reached
        if prev is None:
            return
        if prev.shape != now.shape:  # goal capacity grew: pad the previous flags
            grown = np.zeros(now.shape, bool)
            grown[:, : prev.shape[1]] = prev
            prev = grown
        for i, k in zip(*np.nonzero(now & ~prev)):
            if was_done[i]:
                continue  # the core keeps stepping finished copies; their later flags do not count
            self.reach_time_s[(int(i), int(k))] = t_s
            if self.progress is not None and i == 0:
                n = int(core.n_goals[0])
                label = "final goal" if k == n - 1 else f"goal {k + 1}/{n}"
                self.progress.note(f"t {t_s:5.0f} s: {label} reached")

    def _apply(self, core: GoalCore, ev: GoalEvent, done: np.ndarray, t_s: float) -> None:
        for i in range(core.n):
            if done[i]:
                self._log(i, ev, None, f"flight ended at {self.end_time_s.get(i, t_s):g} s")
                continue
            k, n = int(core.active[i]), int(core.n_goals[i])
            if ev.action == "append":
                core.append_goal(i, ev.goals[0])
                first_new = n
            else:
                if k >= n:
                    self._log(i, ev, None, "no goal left to replace")
                    continue
                gone = range(k, k + 1) if ev.action == "replace_next" else range(k, n)
                for j in gone:
                    g = core.goals[i, j]
                    self.removed.append(
                        dict(
                            trial=i,
                            goal_index=j,
                            north_m=float(g[0]),
                            east_m=float(g[1]),
                            altitude_m=float(g[2]),
                            removed_at_s=t_s,
                            added_at_s=self.added_at_s.pop((i, j), math.nan),
                        )
                    )
                if ev.action == "replace_next":
                    core.replace_next(i, ev.goals[0])
                else:
                    core.set_goals(i, ev.goals, keep_reached=True)
                first_new = k
            for j in range(first_new, first_new + len(ev.goals)):
                self.added_at_s[(i, j)] = t_s
            self._log(i, ev, t_s, "")
        if self.progress is not None:
            self.progress.note(f"t {t_s:5.0f} s: event {ev.describe()}")

    def _state(self, core: GoalCore, done: np.ndarray, t_s: float) -> ProgressState:
        b = core.backend
        flying = np.flatnonzero(~done)
        i = int(flying[0]) if len(flying) else 0
        ok = sum(mission_success(core.reached[j, : core.n_goals[j]]) for j in np.flatnonzero(done))
        return ProgressState(
            t_s=t_s,
            goal=int(core.active[i]) + 1,
            n_goals=int(core.n_goals[i]),
            distance_m=core.distance_to_active_m(i),
            altitude_m=float(b.get("altitude_m")[i]),
            airspeed_mps=float(b.get("airspeed_mps")[i]),
            fuel_kg=float(b.get("fuel_kg")[i]),
            running=len(flying),
            trials=core.n,
            successes=ok,
            copy=i,
        )


@dataclass
class FlightResult:
    """Everything one ``fly`` produced, as tables plus the summary dict (written by the command).

    ``trials``: evaluate's trial rows (``path_efficiency`` = ``path_length_m / polyline_length_m``,
    the polyline start -> goals as finally set);
    ``trajectories``: evaluate's trajectory columns, one row per copy and step;
    ``goals``: one row per copy and goal (``kind`` ``start``/``subgoal``/``final``, or
    ``removed`` for a goal an event took away), with ``reach_time_s``, ``added_at_s``,
    ``removed_at_s`` (NaN when not applicable); ``events``: the event log.
    """

    trials: pd.DataFrame
    trajectories: pd.DataFrame
    goals: pd.DataFrame
    events: pd.DataFrame
    summary: dict


def fly(
    policy,
    waypoints: Sequence[Waypoint],
    env_config: EnvConfig,
    *,
    trials: int = 1,
    seed: int = 0,
    events: Sequence[GoalEvent] = (),
    name: str = "mission",
    progress: ProgressPrinter | None = None,
    policy_stage: str = "final",
    max_time_s: float | None = None,
) -> FlightResult:
    """Fly ``waypoints`` with ``policy``: ``trials`` seeded copies together, events applied in flight.

    Validates everything first (:func:`check_waypoints`, :func:`check_reachable`; ConfigError
    before any simulation), then runs :func:`harness.evaluate.run_case` with a
    :class:`FlightRecorder` and assembles the tables and :func:`summarize_flight`'s summary.
    ``max_time_s``: the ``--max-time-s`` given (quoted in messages; the limit flown is
    ``env_config``'s, in whole agent steps, see :func:`flight_config`).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials={trials!r} must be an integer >= 1")
    check_waypoints(waypoints, env_config.world)
    aircraft = load_aircraft(env_config.aircraft)
    limit_s = env_config.max_episode_steps * env_config.agent_dt_s
    check_reachable(env_config.start, waypoints, events, aircraft.pointmass.airspeed_max_mps, limit_s, max_time_s)
    mission = Mission(tuple(w.point for w in waypoints), name=name)
    seeds = [seed + t for t in range(trials)]
    recorder = FlightRecorder(events=list(events), agent_dt_s=env_config.agent_dt_s, progress=progress)
    try:
        rows, traj = run_case(
            policy,
            mission,
            seeds,
            env_config,
            scenario=SCENARIO,
            case=name,
            policy_stage=policy_stage,
            on_step=recorder,
        )
    finally:
        if progress is not None:
            progress.close()
    assert traj is not None and recorder.core is not None
    recorder.finish()
    trials_df = pd.DataFrame(rows).sort_values("trial").reset_index(drop=True)
    goals = goals_table(recorder, traj, env_config, name)
    events_df = pd.DataFrame(
        recorder.event_log, columns=["trial", "event", "action", "at_s", "applied", "applied_at_s", "note"]
    )
    summary = summarize_flight(trials_df, goals, events_df, events)
    return FlightResult(trials_df, traj, goals, events_df, summary)


def goals_table(recorder: FlightRecorder, traj: pd.DataFrame, env_config: EnvConfig, case: str) -> pd.DataFrame:
    """One row per copy and goal (start, flown goals, goals removed by events) with their times."""
    core = recorder.core
    assert core is not None
    first = traj.sort_values("t_s").groupby("trial").first()
    rows = []
    radius = env_config.goal_radius_m
    for i in range(core.n):
        s = first.loc[i]
        base = dict(scenario=SCENARIO, case=case, trial=i, seed=int(s["seed"]))
        rows.append(
            dict(
                base,
                goal_index=-1,
                kind="start",
                north_m=float(s["north_m"]),
                east_m=float(s["east_m"]),
                altitude_m=float(s["altitude_m"]),
                radius_m=0.0,
                reach_time_s=math.nan,
                added_at_s=math.nan,
                removed_at_s=math.nan,
            )
        )
        mission = core.missions[i]
        assert mission is not None
        n = mission.n_goals
        for k, g in enumerate(mission.goals_m):
            rows.append(
                dict(
                    base,
                    goal_index=k,
                    kind="final" if k == n - 1 else "subgoal",
                    north_m=g[0],
                    east_m=g[1],
                    altitude_m=g[2],
                    radius_m=radius,
                    reach_time_s=recorder.reach_time_s.get((i, k), math.nan),
                    added_at_s=recorder.added_at_s.get((i, k), math.nan),
                    removed_at_s=math.nan,
                )
            )
        for r in recorder.removed:
            if r["trial"] == i:
                rows.append(
                    dict(
                        base,
                        goal_index=r["goal_index"],
                        kind="removed",
                        north_m=r["north_m"],
                        east_m=r["east_m"],
                        altitude_m=r["altitude_m"],
                        radius_m=radius,
                        reach_time_s=math.nan,
                        added_at_s=r["added_at_s"],
                        removed_at_s=r["removed_at_s"],
                    )
                )
    return pd.DataFrame(rows)


def _num(x: Any) -> float | None:
    """JSON-friendly float (NaN -> None)."""
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def summarize_flight(
    trials: pd.DataFrame, goals: pd.DataFrame, events_df: pd.DataFrame, events: Sequence[GoalEvent]
) -> dict:
    """The summary JSON's content.

    Top level: ``success`` (every copy succeeded), ``successes``, ``trials``,
    ``termination_reason`` and ``path_efficiency`` (of copy 0; per copy under ``per_trial``),
    ``termination_reasons`` (count per reason over the copies), ``goals`` (copy 0: position,
    kind, ``reach_time_s`` or null, ``added_at_s`` for goals given by an event) and
    ``events`` (as scripted, with how many copies each applied to).
    ``path_efficiency`` = flown distance / length of the polyline start -> goals (as finally
    set): 1.0 is straight legs, 1.25 flew a quarter farther.
    """
    per_trial = []
    for _, r in trials.iterrows():
        g = goals[(goals["trial"] == r["trial"]) & (goals["kind"] != "start")].sort_values(
            ["removed_at_s", "goal_index"]
        )
        per_trial.append(
            {
                "trial": int(r["trial"]),
                "seed": int(r["seed"]),
                "success": bool(r["success"]),
                "termination_reason": r["termination_reason"],
                "time_s": float(r["time_s"]),
                "path_length_m": float(r["path_length_m"]),
                "polyline_length_m": float(r["polyline_length_m"]),
                "path_efficiency": float(r["path_efficiency"]),
                "fuel_used_kg": float(r["fuel_used_kg"]),
                "goals": [
                    {
                        "index": int(x["goal_index"]),
                        "kind": x["kind"],
                        "north_m": float(x["north_m"]),
                        "east_m": float(x["east_m"]),
                        "altitude_m": float(x["altitude_m"]),
                        "reached": not math.isnan(x["reach_time_s"]),
                        "reach_time_s": _num(x["reach_time_s"]),
                        "added_at_s": _num(x["added_at_s"]),
                        "removed_at_s": _num(x["removed_at_s"]),
                    }
                    for _, x in g.iterrows()
                ],
            }
        )
    first = per_trial[0]
    applied = events_df.groupby("event")["applied"].sum() if len(events_df) else pd.Series(dtype=int)
    return {
        "success": bool(trials["success"].all()),
        "successes": int(trials["success"].sum()),
        "trials": len(trials),
        "termination_reason": first["termination_reason"],
        "termination_reasons": {str(k): int(v) for k, v in trials["termination_reason"].value_counts().items()},
        "time_s": first["time_s"],
        "path_efficiency": first["path_efficiency"],
        "goals": first["goals"],
        "events": [dataclasses.asdict(e) | {"applied_to_trials": int(applied.get(e.source, 0))} for e in events],
        "per_trial": per_trial,
    }


def flight_config(base: EnvConfig, max_time_s: float) -> EnvConfig:
    """``base`` with the time limit set from ``max_time_s`` (whole agent steps, at least one)."""
    if not (math.isfinite(max_time_s) and max_time_s > 0):
        raise ConfigError(f"--max-time-s {max_time_s!r} must be a positive number of seconds")
    steps = max(1, math.ceil(max_time_s / base.agent_dt_s - 1e-9))
    return dataclasses.replace(base, max_episode_steps=steps)
