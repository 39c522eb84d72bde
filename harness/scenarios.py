"""Test missions as data (``curriculum/scenarios.toml``), a seeded random-mission generator and its
presets (``curriculum/random_missions.toml``).

Random missions drawn from preset ``NAME`` are evaluated under the scenario name
``random_NAME`` with cases ``n<k>_<j>`` (k subgoals, j-th mission); the legacy
``--scenarios random`` draws 5 missions per count of the ``paper`` preset under ``random``.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from harness.config import ConfigError, data_dir, from_mapping, load_toml, require
from harness.envs.missions import Mission, StartState, WorldBox, parse_goals
from harness.results import RANDOM_PREFIX, is_random_scenario, random_preset_of

__all__ = [
    "RANDOM_PREFIX",
    "is_random_scenario",
    "random_preset_of",
    "load_scenarios",
    "select_cases",
    "RandomMissionGenerator",
    "RandomMissionPreset",
    "load_random_presets",
    "random_preset",
    "draw_random_cases",
    "default_scenarios_file",
    "default_random_presets_file",
]


def default_scenarios_file() -> Path:
    return data_dir("curriculum") / "scenarios.toml"


def load_scenarios(path: str | Path | None = None, world: WorldBox | None = None) -> dict[str, dict[str, Mission]]:
    """``{scenario: {case: Mission}}`` from a scenarios file, every goal checked inside ``world``."""
    p = Path(path) if path else default_scenarios_file()
    data = load_toml(p)
    world = world or WorldBox()
    out: dict[str, dict[str, Mission]] = {}
    for scen, body in data.items():
        require(
            not is_random_scenario(scen),
            f"{p}: scenario name {scen!r} is reserved for random missions ('random', '{RANDOM_PREFIX}<preset>'); "
            f"rename it, e.g. [my_{scen}.cases.a]",
        )
        require("/" not in scen, f"{p}: scenario name {scen!r} has a '/' (it separates scenario/case); rename it")
        if not isinstance(body, dict) or "cases" not in body:
            raise ConfigError(
                f"{p}: scenario {scen!r} needs a [{scen}.cases.<name>] table with goals = [[n, e, h], ...]"
            )
        unknown = sorted(set(body) - {"description", "cases"})
        require(not unknown, f"{p}: unknown key(s) {unknown} in [{scen}]; a scenario holds description and cases")
        out[scen] = {}
        if not isinstance(body["cases"], dict):
            raise ConfigError(f"{p}: {scen}.cases must be a table of [{scen}.cases.<name>] entries with goals")
        for case, cbody in body["cases"].items():
            require(
                "/" not in case,
                f"{p}: case name {scen}.cases.{case!r} has a '/' (it separates scenario/case); rename it",
            )
            if not isinstance(cbody, dict) or "goals" not in cbody:
                raise ConfigError(f"{p}: {scen}.cases.{case} needs goals = [[north_m, east_m, altitude_m], ...]")
            unknown = sorted(set(cbody) - {"description", "goals"})
            require(
                not unknown,
                f"{p}: unknown key(s) {unknown} in [{scen}.cases.{case}]; a case holds description and goals "
                f"(every goal counts within the env's goal_radius_m, and the start is the env's)",
            )
            goals = parse_goals(cbody["goals"], f"{p}: {scen}.cases.{case}.goals")
            m = Mission(goals, name=f"{scen}/{case}")
            m.check_inside(world)
            out[scen][case] = m
        require(
            bool(out[scen]),
            f"{p}: {scen}.cases has no cases; add one, e.g. [{scen}.cases.a] goals = [[60000.0, 0.0, 5000.0]]",
        )
    require(
        bool(out),
        f"scenarios file {str(p)!r} defines no scenarios; add one, e.g. [s.cases.a] goals = [[60000.0, 0.0, 5000.0]]",
    )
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

    def sample(
        self, rng: np.random.Generator, start: StartState | None = None, world: WorldBox | None = None
    ) -> Mission:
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
            inner = WorldBox(
                world.north_min_m + self.margin_m,
                world.north_max_m - self.margin_m,
                world.east_min_m + self.margin_m,
                world.east_max_m - self.margin_m,
                world.altitude_min_m,
                world.altitude_max_m,
            )
            if all(inner.contains(g) for g in goals):
                return Mission(tuple(goals), name=f"random/n{self.n_subgoals}")
        raise ConfigError(
            f"could not draw a random mission of {self.n_subgoals} subgoals (legs {self.leg_length_m} m, altitudes "
            f"{self.altitude_m} m, {self.margin_m:g} m from the edges) inside the world box (north "
            f"{world.north_min_m:g}..{world.north_max_m:g} m, east {world.east_min_m:g}..{world.east_max_m:g} m, "
            f"altitude {world.altitude_min_m:g}..{world.altitude_max_m:g} m) in 1000 draws; give fewer subgoals, "
            f"shorter legs, a smaller margin_m or altitudes inside the box"
        )


@dataclass(frozen=True)
class RandomMissionPreset:
    """One ``[name]`` table of ``curriculum/random_missions.toml``: how its random missions are drawn."""

    name: str
    subgoal_counts: tuple[int, ...]  #: subgoal counts evaluated by default (``--random-subgoals``)
    leg_length_m: tuple[float, float]  #: horizontal leg length range
    turn_deg: tuple[float, float]  #: absolute turn range per leg after the first; the sign is random
    altitude_m: tuple[float, float]  #: goal altitude range
    margin_m: float = 5_000.0  #: goals stay this far inside the world box's sides
    description: str = ""

    def validate(self) -> None:
        where = f"random-mission preset {self.name!r}"
        require(
            len(self.subgoal_counts) >= 1 and all(k >= 0 for k in self.subgoal_counts),
            f"{where}: subgoal_counts={list(self.subgoal_counts)} must be a non-empty list of integers >= 0",
        )
        require(
            0 < self.leg_length_m[0] <= self.leg_length_m[1],
            f"{where}: leg_length_m={list(self.leg_length_m)} must be [low, high] with 0 < low <= high",
        )
        require(
            0 <= self.turn_deg[0] <= self.turn_deg[1] <= 180,
            f"{where}: turn_deg={list(self.turn_deg)} must be [low, high] within 0-180 deg",
        )
        require(
            0 <= self.altitude_m[0] <= self.altitude_m[1],
            f"{where}: altitude_m={list(self.altitude_m)} must be [low, high] with 0 <= low <= high",
        )
        require(self.margin_m >= 0, f"{where}: margin_m={self.margin_m} must be >= 0")

    def generator(self, n_subgoals: int) -> RandomMissionGenerator:
        """The generator drawing this preset's missions with ``n_subgoals`` subgoals."""
        require(
            isinstance(n_subgoals, int) and n_subgoals >= 0,
            f"number of subgoals {n_subgoals!r} must be an integer >= 0 (e.g. --random-subgoals 1 2 3)",
        )
        return RandomMissionGenerator(
            n_subgoals=n_subgoals,
            leg_length_m=self.leg_length_m,
            turn_deg=self.turn_deg,
            altitude_m=self.altitude_m,
            margin_m=self.margin_m,
        )


def default_random_presets_file() -> Path:
    return data_dir("curriculum") / "random_missions.toml"


def load_random_presets(path: str | Path | None = None) -> dict[str, RandomMissionPreset]:
    """``{name: RandomMissionPreset}`` from a presets file (default ``curriculum/random_missions.toml``), validated."""
    p = Path(path) if path else default_random_presets_file()
    data = load_toml(p)
    out = {}
    for name, body in data.items():
        if not isinstance(body, dict):
            raise ConfigError(
                f"{p}: {name!r} must be a [{name}] table with subgoal_counts, leg_length_m, turn_deg, altitude_m"
            )
        try:
            out[name] = from_mapping(RandomMissionPreset, {"name": name, **body}, where=name)
        except ConfigError as e:
            raise ConfigError(f"{p}: {e}") from None
    return out


def random_preset(name: str, path: str | Path | None = None) -> RandomMissionPreset:
    """The preset ``name``; :class:`ConfigError` naming the available ones if it is unknown."""
    presets = load_random_presets(path)
    if name not in presets:
        raise ConfigError(
            f"unknown random-mission preset {name!r}; available: {sorted(presets)} (curriculum/random_missions.toml)"
        )
    return presets[name]


def draw_random_cases(
    preset: RandomMissionPreset,
    subgoal_counts: Sequence[int],
    n_missions: int,
    seed: int,
    start: StartState | None = None,
    world: WorldBox | None = None,
) -> list[tuple[str, str, Mission]]:
    """``n_missions`` missions per subgoal count as (``random_<preset>``, ``n<k>_<j>``, mission) triples.

    Each subgoal count draws from its own generator seeded by (``seed``, preset name, k),
    so the missions depend only on those: the same for every policy and backend, and the
    missions of one count do not change when other counts are added or removed.
    """
    require(
        isinstance(n_missions, int) and n_missions >= 1,
        f"number of random missions {n_missions!r} must be an integer >= 1 (--random-n)",
    )
    require(isinstance(seed, int) and seed >= 0, f"seed {seed!r} must be an integer >= 0")
    scenario = RANDOM_PREFIX + preset.name
    width = len(str(n_missions - 1))
    out = []
    for k in subgoal_counts:
        gen = preset.generator(k)
        rng = np.random.default_rng([seed, zlib.crc32(preset.name.encode()), k])
        for j in range(n_missions):
            m = gen.sample(rng, start, world)
            out.append((scenario, f"n{k}_{j:0{width}d}", Mission(m.goals_m, name=f"{scenario}/n{k}_{j:0{width}d}")))
    return out
