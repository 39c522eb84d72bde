"""Mission sets and their geometry: what the agent trains on and is tested on (``uav-harness missions``).

Three sources of missions, each a list of ``(label, Mission)``:

* a scenarios file (:func:`scenario_missions`): labels ``scenario/case``;
* a curriculum stage (:func:`stage_missions`): ``n`` missions drawn exactly as training draws
  them, with :class:`harness.curriculum.StageSampler` built from the training config
  (its stage, goal candidates and the env's start and world box);
* a random-mission preset (:func:`preset_missions`): ``n`` missions per subgoal count drawn
  by :func:`harness.scenarios.draw_random_cases` (the missions ``evaluate --random-missions``
  flies with the same seed).

:func:`geometry_table` gives one row per mission (legs, signed turns, altitudes; definitions
in :mod:`harness.missiongeom`), :func:`goals_table` the points to draw, and
:func:`summary` the balance figures of the set (first-turn direction, reversals, max-turn
quantiles). No plotting here (``harness.reporting.missions`` draws the goals table).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from harness.config import ConfigError, data_file
from harness.envs.goal_env import make_env_config
from harness.envs.missions import Mission, StartState
from harness.missiongeom import mission_geometry, point_rows, turn_sign_changes

Labelled = list[tuple[str, Mission]]


def scenario_missions(path: str | Path | None = None) -> Labelled:
    """Every case of a scenarios file (default ``curriculum/scenarios.toml``) as ``("scenario/case", mission)``."""
    from harness.scenarios import load_scenarios

    return [(f"{scen}/{case}", m) for scen, cases in load_scenarios(path).items() for case, m in cases.items()]


def stage_missions(config: str | Path, stage: str, n: int, seed: int) -> tuple[Labelled, StartState]:
    """``n`` missions of curriculum stage ``stage`` of training config ``config``, drawn as training draws them.

    Returns the missions (labels ``stage/0``, ``stage/1``, ...) and the start state they
    are drawn for (the config's env start).
    """
    from harness.curriculum import StageSampler
    from harness.train import load_train_config

    _check_count(n, seed)
    config = data_file(config)  # curriculum/NAME from any folder
    cfg = load_train_config(config)
    names = [s.name for s in cfg.curriculum.stages]
    if stage not in names:
        raise ConfigError(f"--stage {stage!r} is not a stage of {str(config)!r}; stages: {names}")
    env = make_env_config(cfg.env)
    sampler = StageSampler(
        cfg.curriculum.stages[names.index(stage)], cfg.curriculum.candidates, start=env.start, world=env.world
    )
    rng = np.random.default_rng(seed)
    width = len(str(n - 1))
    return [(f"{stage}/{j:0{width}d}", sampler.sample(rng)) for j in range(n)], env.start


def preset_missions(
    preset: str, n: int, seed: int, subgoal_counts: Sequence[int] | None = None, path: str | Path | None = None
) -> Labelled:
    """``n`` missions per subgoal count of random preset ``preset`` (labels ``random_<preset>/n<k>_<j>``)."""
    from harness.scenarios import draw_random_cases, random_preset

    _check_count(n, seed)
    pr = random_preset(preset, path)
    env = make_env_config()
    counts = list(subgoal_counts) if subgoal_counts else list(pr.subgoal_counts)
    return [(f"{s}/{c}", m) for s, c, m in draw_random_cases(pr, counts, n, seed, env.start, env.world)]


def _check_count(n: int, seed: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--n {n!r} must be an integer >= 1 (missions to draw)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed {seed!r} must be an integer >= 0")


def geometry_table(missions: Labelled, start: StartState) -> pd.DataFrame:
    """One row per mission: goal count, leg lengths (km), start turn, signed turns, max turn, altitudes.

    ``turns_deg`` and ``legs_km`` are lists rounded for display (the ``_``-prefixed columns
    keep the exact values :func:`summary` uses); ``reverses`` is True when the subgoal turns
    change sign; ``first_turn`` is ``left``/``right`` (empty for single-goal missions).
    """
    rows = []
    for label, m in missions:
        g = mission_geometry(m, m.start or start)
        rows.append(
            {
                "mission": label,
                "n_goals": g.n_goals,
                "n_subgoals": g.n_subgoals,
                "legs_km": [round(x / 1000.0, 1) for x in g.leg_lengths_m],
                "start_turn_deg": round(g.start_turn_deg, 1),
                "turns_deg": [round(t, 1) for t in g.turns_deg],
                "max_turn_deg": round(g.max_turn_deg, 1),
                "altitude_min_m": g.altitude_min_m,
                "altitude_max_m": g.altitude_max_m,
                "final_to_start_m": round(g.final_to_start_m, 1),
                "reverses": g.reverses,
                "first_turn": "" if g.first_turn_left is None else ("left" if g.first_turn_left else "right"),
                "_turns_exact": g.turns_deg,
                "_final_exact": g.final_to_start_m,
                "_max_exact": g.max_turn_deg,
                "_start_exact": g.start_turn_deg,
            }
        )
    return pd.DataFrame(rows)


def goals_table(missions: Labelled, start: StartState) -> pd.DataFrame:
    """Points to draw: per mission its start (``goal_index`` -1) then its goals, columns as ``missions.csv``."""
    rows = []
    for label, m in missions:
        s = m.start or start
        for r in point_rows(m, s):
            rows.append(dict(mission=label, **r, heading_deg=s.heading_deg if r["kind"] == "start" else np.nan))
    return pd.DataFrame(rows)


def summary(table: pd.DataFrame, *, with_cases: bool = False) -> dict[str, Any]:
    """Balance figures of a mission set (the ``missions --json`` object).

    * ``left_first_turn_fraction``: among missions with at least one subgoal turn, those
      whose first subgoal turn goes left (null when none has a turn);
    * ``reversal_fraction``: among missions with at least two subgoal turns, those whose
      turns change sign (null when none has two);
    * ``max_turn_deg``: p10/p50/p90 of the missions' max turn (start turn included);
    * ``cases`` (``with_cases``): per mission label its exact ``turns_deg``, ``start_turn_deg``
      and ``final_to_start_m``.
    """
    turns = table["_turns_exact"]
    with_turn = turns.map(len) >= 1
    with_two = turns.map(len) >= 2
    left = turns[with_turn].map(lambda t: t[0] < 0)
    rev = turns[with_two].map(lambda t: turn_sign_changes(t) > 0)
    q = np.percentile(table["_max_exact"].to_numpy(float), [10, 50, 90])
    out: dict[str, Any] = {
        "n_missions": int(len(table)),
        "n_goals": {str(k): int(v) for k, v in sorted(table["n_goals"].value_counts().items())},
        "left_first_turn_fraction": float(left.mean()) if len(left) else None,
        "missions_with_a_turn": int(with_turn.sum()),
        "reversal_fraction": float(rev.mean()) if len(rev) else None,
        "missions_with_two_turns": int(with_two.sum()),
        "max_turn_deg": {"p10": float(q[0]), "p50": float(q[1]), "p90": float(q[2])},
        "leg_length_km": {
            "min": float(min(min(x) for x in table["legs_km"])),
            "max": float(max(max(x) for x in table["legs_km"])),
        },
        "altitude_m": {"min": float(table["altitude_min_m"].min()), "max": float(table["altitude_max_m"].max())},
    }
    if with_cases:
        out["cases"] = {
            r["mission"]: {
                "turns_deg": [float(t) for t in r["_turns_exact"]],
                "start_turn_deg": float(r["_start_exact"]),
                "final_to_start_m": float(r["_final_exact"]),
                "legs_km": list(r["legs_km"]),
                "altitude_range_m": [float(r["altitude_min_m"]), float(r["altitude_max_m"])],
            }
            for _, r in table.iterrows()
        }
    return out


def format_table(table: pd.DataFrame) -> str:
    """The geometry table as text: one line per mission."""
    lines = [
        f"{'mission':<24}{'goals':>6}  {'start':>6}  {'turns (deg, + = right)':<34}{'max':>6}  "
        f"{'legs (km)':<36}{'altitude (km)':>14}{'final->start (km)':>19}"
    ]
    for _, r in table.iterrows():
        turns = " ".join(f"{t:+.0f}" for t in r["turns_deg"]) or "-"
        legs = " ".join(f"{x:.1f}" for x in r["legs_km"])
        alt = f"{r['altitude_min_m'] / 1000:.1f}-{r['altitude_max_m'] / 1000:.1f}"
        lines.append(
            f"{r['mission']:<24}{r['n_goals']:>6}  {r['start_turn_deg']:>+6.0f}  {turns:<34}"
            f"{r['max_turn_deg']:>6.0f}  {legs:<36}{alt:>14}{r['final_to_start_m'] / 1000:>19.1f}"
        )
    return "\n".join(lines)
