"""Test missions as data (``curriculum/scenarios.toml``) and a seeded random-mission generator."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.config import ConfigError, data_dir, load_toml, require
from harness.envs.missions import Mission, StartState, WorldBox


def default_scenarios_file() -> Path:
    return data_dir("curriculum") / "scenarios.toml"


def load_scenarios(path: str | Path | None = None, world: WorldBox | None = None) -> dict[str, dict[str, Mission]]:
    """``{scenario: {case: Mission}}`` from a scenarios file, every goal checked inside ``world``."""
    p = Path(path) if path else default_scenarios_file()
    data = load_toml(p)
    world = world or WorldBox()
    out: dict[str, dict[str, Mission]] = {}
    for scen, body in data.items():
        if not isinstance(body, dict) or "cases" not in body:
            raise ConfigError(f"{p}: scenario {scen!r} needs a [{scen}.cases.<name>] table with goals = [[n, e, h], ...]")
        out[scen] = {}
        for case, cbody in body["cases"].items():
            goals = cbody.get("goals")
            if not goals or any(len(g) != 3 for g in goals):
                raise ConfigError(f"{p}: {scen}.cases.{case}.goals must be a list of [north_m, east_m, altitude_m]")
            m = Mission(tuple(tuple(float(x) for x in g) for g in goals), name=f"{scen}/{case}")
            m.check_inside(world)
            out[scen][case] = m
    return out


def select_cases(scenarios: dict[str, dict[str, Mission]], names: list[str] | None) -> list[tuple[str, str, Mission]]:
    """Resolve ``["scenario1", "scenario2/c"]`` style names to (scenario, case, mission) triples."""
    if not names:
        names = list(scenarios)
    out = []
    for name in names:
        scen, _, case = name.partition("/")
        if scen not in scenarios:
            raise ConfigError(f"unknown scenario {scen!r}; available: {sorted(scenarios)} (or 'scenario/case')")
        cases = scenarios[scen]
        if case and case not in cases:
            raise ConfigError(f"unknown case {case!r} of {scen!r}; available: {sorted(cases)}")
        out += [(scen, c, cases[c]) for c in ([case] if case else sorted(cases))]
    return out


@dataclass(frozen=True)
class RandomMissionGenerator:
    """Random multi-leg missions for generalisation tests beyond the seven fixed cases.

    Each leg has a length drawn from ``leg_length_m`` and turns by an angle drawn from
    ``turn_deg`` (random sign) relative to the previous leg; altitudes are drawn from
    ``altitude_m``. Missions that would leave the world box (with ``margin_m``) are redrawn.
    """

    n_subgoals: int = 1
    leg_length_m: tuple[float, float] = (20_000.0, 35_000.0)
    turn_deg: tuple[float, float] = (0.0, 90.0)
    altitude_m: tuple[float, float] = (3_000.0, 8_000.0)
    margin_m: float = 5_000.0

    def validate(self) -> None:
        require(self.n_subgoals >= 0, f"n_subgoals={self.n_subgoals} must be >= 0")

    def sample(self, rng: np.random.Generator, start: StartState | None = None, world: WorldBox | None = None) -> Mission:
        start = start or StartState()
        world = world or WorldBox()
        for _ in range(1000):
            n, e, heading = start.north_m, start.east_m, math.radians(start.heading_deg)
            goals = []
            for leg in range(self.n_subgoals + 1):
                if leg > 0:
                    heading += math.radians(rng.uniform(*self.turn_deg)) * rng.choice((-1.0, 1.0))
                length = rng.uniform(*self.leg_length_m)
                n, e = n + length * math.cos(heading), e + length * math.sin(heading)
                goals.append((n, e, rng.uniform(*self.altitude_m)))
            inner = WorldBox(world.north_min_m + self.margin_m, world.north_max_m - self.margin_m,
                             world.east_min_m + self.margin_m, world.east_max_m - self.margin_m,
                             world.altitude_min_m, world.altitude_max_m)
            if all(inner.contains(g) for g in goals):
                return Mission(tuple(goals), name=f"random/n{self.n_subgoals}")
        raise ConfigError("could not draw a random mission inside the world box; shorten leg_length_m")
