"""Missions scaled to an airframe: one reference geometry, mapped by the aircraft file's ``[missions]``.

The scenario files (``curriculum/scenarios.toml``), the random-mission presets, the curriculum
stages and the env's default start state and world box are one *reference* geometry, drawn for
the f16 at 250 m/s and 5 km. A slower airframe flies the same missions scaled, never copies of
them (``aircraft/c172p.toml``)::

    north' = s north,   east' = s east,   altitude' = h1 + s_h (altitude - h0)
    goal, miss radii and margins x s;   start airspeed and initial fuel replaced

with ``s = distance_scale``, ``s_h = altitude_scale``, ``h0 = reference_altitude_m`` and
``h1 = altitude_m``. The world box maps like its corners, except that its floor (the ground)
stays where it is. Headings, turn angles and subgoal counts are unchanged; with
``s = s_h`` the geometry is a uniform scaling, so goal elevation angles are the same too.
``distance_scale`` = airframe speed / 250 m/s keeps the mission times (and so the episode
step limits) the f16's. An aircraft without ``[missions]`` (the f16) gets the identity.

Apply it once, where configs become an env: :func:`scale_env_config` on the
:class:`~harness.envs.config.EnvConfig` and :func:`scale_cases` (evaluation) or
:class:`ScaledSampler` (training) on the missions.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from harness.config import AircraftConfig, from_mapping, load_aircraft, require
from harness.envs.config import EnvConfig
from harness.envs.missions import Mission, MissionSampler, StartState, WorldBox


@dataclass(frozen=True)
class MissionScale:
    """How the reference missions map onto one airframe (``[missions]`` of its aircraft file)."""

    distance_scale: float = 1.0  #: factor on horizontal distances (about the frame origin), radii and margins
    altitude_scale: float = 1.0  #: factor on altitude differences from ``reference_altitude_m``
    reference_altitude_m: float = 5_000.0  #: reference altitude (the f16's start altitude) ...
    altitude_m: float = 5_000.0  #: ... and where it lands for this airframe
    airspeed_mps: float | None = None  #: start airspeed (None: unchanged)
    initial_fuel_kg: float | None = None  #: fuel at the start of every episode (None: unchanged)

    def validate(self) -> None:
        require(self.distance_scale > 0, f"missions.distance_scale={self.distance_scale} must be > 0")
        require(self.altitude_scale > 0, f"missions.altitude_scale={self.altitude_scale} must be > 0")
        require(self.altitude_m > 0, f"missions.altitude_m={self.altitude_m} must be > 0 (above the ground)")
        require(
            self.airspeed_mps is None or self.airspeed_mps > 0, f"missions.airspeed_mps={self.airspeed_mps} must be > 0"
        )
        require(
            self.initial_fuel_kg is None or self.initial_fuel_kg > 0,
            f"missions.initial_fuel_kg={self.initial_fuel_kg} must be > 0",
        )

    @property
    def is_identity(self) -> bool:
        """True when nothing changes (the f16)."""
        return (
            self.distance_scale == 1.0
            and self.altitude_scale == 1.0
            and self.altitude_m == self.reference_altitude_m
            and self.airspeed_mps is None
            and self.initial_fuel_kg is None
        )

    def length_m(self, d: float) -> float:
        """A horizontal length, radius or margin."""
        return float(d) * self.distance_scale

    def altitude(self, h: float) -> float:
        """An absolute altitude (m above sea level)."""
        return self.altitude_m + self.altitude_scale * (float(h) - self.reference_altitude_m)

    def point(self, p: Sequence[float]) -> tuple[float, float, float]:
        """A point (north_m, east_m, altitude_m) of the local frame."""
        return (self.length_m(p[0]), self.length_m(p[1]), self.altitude(p[2]))

    def start(self, s: StartState) -> StartState:
        """A start state: position mapped, airspeed replaced, heading and flight path kept."""
        n, e, h = self.point((s.north_m, s.east_m, s.altitude_m))
        v = s.airspeed_mps if self.airspeed_mps is None else self.airspeed_mps
        return dataclasses.replace(s, north_m=n, east_m=e, altitude_m=h, airspeed_mps=v)

    def mission(self, m: Mission) -> Mission:
        """A mission: every goal (and its own start, if any) mapped; the name is kept."""
        if self.is_identity:
            return m
        return dataclasses.replace(
            m, goals_m=tuple(self.point(g) for g in m.goals_m), start=None if m.start is None else self.start(m.start)
        )

    def world(self, w: WorldBox) -> WorldBox:
        """The world box: sides and ceiling mapped, the floor (the ground) kept."""
        return WorldBox(
            self.length_m(w.north_min_m),
            self.length_m(w.north_max_m),
            self.length_m(w.east_min_m),
            self.length_m(w.east_max_m),
            w.altitude_min_m,
            self.altitude(w.altitude_max_m),
        )

    def env_config(self, cfg: EnvConfig) -> EnvConfig:
        """The env config with its start, world box, goal/miss radii and initial fuel mapped."""
        if self.is_identity:
            return cfg
        fuel = cfg.initial_fuel_kg if self.initial_fuel_kg is None else self.initial_fuel_kg
        out = dataclasses.replace(
            cfg,
            start=self.start(cfg.start),
            world=self.world(cfg.world),
            goal_radius_m=self.length_m(cfg.goal_radius_m),
            miss_radius_m=self.length_m(cfg.miss_radius_m),
            miss_margin_m=self.length_m(cfg.miss_margin_m),
            initial_fuel_kg=fuel,
        )
        out.validate()
        return out


def mission_scale(aircraft: str | AircraftConfig) -> MissionScale:
    """The :class:`MissionScale` of ``aircraft`` (a name, a path or a config); identity without ``[missions]``."""
    ac = load_aircraft(aircraft) if isinstance(aircraft, str) else aircraft
    return from_mapping(MissionScale, dict(ac.missions), where=f"{ac.name}.missions")


def scale_env_config(cfg: EnvConfig) -> EnvConfig:
    """``cfg`` (reference geometry) mapped for its own ``cfg.aircraft``; unchanged for the f16."""
    return mission_scale(cfg.aircraft).env_config(cfg)


def scale_cases(
    cases: Sequence[tuple[str, str, Mission]], aircraft: str | AircraftConfig
) -> list[tuple[str, str, Mission]]:
    """Evaluation cases ``(scenario, case, mission)`` with every mission mapped for ``aircraft``."""
    sc = mission_scale(aircraft)
    return [(scen, case, sc.mission(m)) for scen, case, m in cases]


@dataclass
class ScaledSampler:
    """A mission sampler drawing from ``inner`` (reference geometry) and mapping each mission by ``scale``.

    The inner sampler sees the same random numbers as it would unscaled, so an f16 run and a
    c172p run with the same seed fly the same missions, scaled.
    """

    inner: MissionSampler
    scale: MissionScale

    def sample(self, rng: np.random.Generator) -> Mission:
        return self.scale.mission(self.inner.sample(rng))

    def __getattr__(self, name: str):  # the trainer and callbacks read the inner sampler's attributes (stage, ...)
        if name in ("inner", "scale"):
            raise AttributeError(name)
        return getattr(self.inner, name)
