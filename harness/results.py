"""Success tables from an evaluation's trials table (pure pandas: no simulation, no plotting).

Shared by ``uav-harness evaluate`` (its printed tables and its ``--json`` object),
``reproduce`` and the report layer. Input is a trials table as in ``docs/data-contracts.md``;
rates are fractions in [0, 1] with Wilson 95% intervals (:mod:`harness.stats`).

Random missions (scenario ``random`` or ``random_<preset>``, see :mod:`harness.scenarios`)
are summarised per preset by subgoal count and by max-turn bin; every other scenario per
``scenario/case``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import pandas as pd

from harness.stats import wilson_interval

#: Max-turn bins (degrees) of the random-mission tables: [low, high), the last one closed.
MAX_TURN_BINS_DEG: tuple[tuple[float, float], ...] = (
    (0.0, 60.0),
    (60.0, 90.0),
    (90.0, 120.0),
    (120.0, 150.0),
    (150.0, 180.0),
)
RANDOM_PREFIX = "random_"  #: the same prefix as :data:`harness.scenarios.RANDOM_PREFIX` (no env import here)


def is_random_scenario(scenario: str) -> bool:
    """True for random missions: the legacy ``random`` and every preset's ``random_<name>``."""
    return scenario == "random" or scenario.startswith(RANDOM_PREFIX)


def random_preset_of(scenario: str) -> str:
    """The preset a random scenario was drawn from (``random`` -> ``paper``, ``random_hard`` -> ``hard``)."""
    return "paper" if scenario == "random" else scenario[len(RANDOM_PREFIX) :]


def turn_bin_label(max_turn_deg: float) -> str:
    """``"0-60"``, ``"60-90"``, ... for a max turn in degrees (180 falls in the last bin)."""
    for lo, hi in MAX_TURN_BINS_DEG:
        if lo <= max_turn_deg < hi or (hi == MAX_TURN_BINS_DEG[-1][1] and max_turn_deg == hi):
            return f"{lo:.0f}-{hi:.0f}"
    raise ValueError(f"max turn {max_turn_deg!r} deg lies outside 0-180")


def turn_bin_labels() -> list[str]:
    return [f"{lo:.0f}-{hi:.0f}" for lo, hi in MAX_TURN_BINS_DEG]


def success_rates(trials: pd.DataFrame, by: Sequence[str], flag: str = "success") -> pd.DataFrame:
    """Per group ``by``: ``trials``, ``successes`` (sum of ``flag``), ``success_rate``, ``ci_low``, ``ci_high``."""
    g = trials.groupby(list(by), sort=True, observed=True)[flag].agg(trials="size", successes="sum").reset_index()
    g["successes"] = g["successes"].astype(int)
    g["success_rate"] = g["successes"] / g["trials"]
    lo, hi = wilson_interval(g["successes"].to_numpy(), g["trials"].to_numpy())
    g["ci_low"], g["ci_high"] = np.atleast_1d(lo), np.atleast_1d(hi)
    return g


def random_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """The random-mission trials with a ``preset`` column added."""
    rnd = trials[trials["scenario"].map(is_random_scenario)].copy()
    rnd["preset"] = rnd["scenario"].map(random_preset_of)
    return rnd


def random_by_subgoals(trials: pd.DataFrame, by: Sequence[str] = ("policy",)) -> pd.DataFrame:
    """Random missions: success per (``by``..., ``preset``, ``n_subgoals``) with Wilson intervals."""
    rnd = random_trials(trials)
    if rnd.empty:
        return pd.DataFrame(
            columns=[*by, "preset", "n_subgoals", "trials", "successes", "success_rate", "ci_low", "ci_high"]
        )
    return success_rates(rnd, [*by, "preset", "n_subgoals"])


def random_by_max_turn(trials: pd.DataFrame, by: Sequence[str] = ("policy",)) -> pd.DataFrame:
    """Random missions: success per (``by``..., ``preset``, ``max_turn_bin``) with Wilson intervals.

    Bins are :data:`MAX_TURN_BINS_DEG` of the trial's ``max_turn_deg`` (the largest turn the
    mission asks for, start turn included; ``harness.missiongeom``); every bin is listed,
    empty ones with 0 trials.
    """
    rnd = random_trials(trials)
    cols = [*by, "preset", "max_turn_bin", "trials", "successes", "success_rate", "ci_low", "ci_high"]
    if rnd.empty or "max_turn_deg" not in rnd:
        return pd.DataFrame(columns=cols)
    rnd["max_turn_bin"] = pd.Categorical(
        rnd["max_turn_deg"].map(turn_bin_label), categories=turn_bin_labels(), ordered=True
    )
    g = rnd.groupby([*by, "preset", "max_turn_bin"], sort=True, observed=False)["success"]
    out = pd.DataFrame({"trials": g.size(), "successes": g.sum().fillna(0).astype(int)}).reset_index()
    out["success_rate"] = np.where(out["trials"] > 0, out["successes"] / out["trials"].clip(lower=1), np.nan)
    lo, hi = wilson_interval(out["successes"].to_numpy(), out["trials"].to_numpy())
    out["ci_low"], out["ci_high"] = np.atleast_1d(lo), np.atleast_1d(hi)
    out["max_turn_bin"] = out["max_turn_bin"].astype(str)
    return out[cols]


def median_path_efficiency(trials: pd.DataFrame, by: Sequence[str]) -> pd.Series:
    """Median ``path_efficiency`` (flown / polyline length) of the successful trials per group ``by``.

    Failed trials are left out: their flown distance stops short of the mission. Groups
    without a success get NaN.
    """
    if "path_efficiency" not in trials:
        return pd.Series(dtype=float, name="median_path_efficiency")
    eff = trials["path_efficiency"].where(trials["success"].astype(bool))
    return eff.groupby([trials[c] for c in by]).median().rename("median_path_efficiency")


def _num(x: Any) -> float | int | None:
    """JSON-friendly number: NaN -> None, numpy scalars -> Python."""
    if x is None:
        return None
    x = x.item() if isinstance(x, np.generic) else x
    return None if isinstance(x, float) and math.isnan(x) else x


def _rate_entry(r: pd.Series) -> dict[str, Any]:
    return {
        "success_rate": _num(float(r["success_rate"])),
        "trials": int(r["trials"]),
        "successes": int(r["successes"]),
        "ci_low": _num(float(r["ci_low"])),
        "ci_high": _num(float(r["ci_high"])),
    }


def evaluation_json(trials: pd.DataFrame, policy: str, dynamics: str) -> dict[str, Any]:
    """The ``uav-harness evaluate --json`` object (rates as fractions; see docs/data-contracts.md).

    ``cases``: per fixed ``scenario/case`` the success rate, trials, successes, Wilson
    interval and the median ``path_efficiency`` (flown distance / polyline start -> goals)
    of its successful trials (null when none succeeded); ``random``: per preset and subgoal count
    (string keys) the same without the median; ``random_by_max_turn``: per preset and max-turn bin;
    ``termination_reasons``: trials per reason over everything evaluated.
    """
    fixed = trials[~trials["scenario"].map(is_random_scenario)]
    cases: dict[str, Any] = {}
    if len(fixed):
        rates = success_rates(fixed, ["scenario", "case"])
        eff = median_path_efficiency(fixed, ["scenario", "case"])
        for _, r in rates.iterrows():
            entry = _rate_entry(r)
            entry["median_path_efficiency"] = _num(float(eff.get((r["scenario"], r["case"]), np.nan)))
            cases[f"{r['scenario']}/{r['case']}"] = entry
    random: dict[str, Any] = {}
    for _, r in random_by_subgoals(trials, by=()).iterrows():
        random.setdefault(r["preset"], {})[str(int(r["n_subgoals"]))] = _rate_entry(r)
    by_turn: dict[str, Any] = {}
    for _, r in random_by_max_turn(trials, by=()).iterrows():
        by_turn.setdefault(r["preset"], {})[r["max_turn_bin"]] = _rate_entry(r)
    reasons = trials["termination_reason"].value_counts()
    return {
        "policy": policy,
        "dynamics": dynamics,
        "n_trials": int(len(trials)),
        "cases": cases,
        "random": random,
        "random_by_max_turn": by_turn,
        "termination_reasons": {str(k): int(v) for k, v in sorted(reasons.items())},
    }


def _pct(x: float) -> str:
    return "  n/a" if pd.isna(x) else f"{100 * x:5.1f}"


def format_random_tables(trials: pd.DataFrame, by: str = "policy") -> str:
    """Text tables of random-mission success (%) by subgoal count and by max-turn bin, one column per ``by``.

    Each cell is ``rate [ci_low, ci_high] n=trials``; policies side by side, the scripted pilot
    last (beside the learned policies). Empty string when there are no random trials.
    """
    sub = random_by_subgoals(trials, by=(by,))
    if sub.empty:
        return ""
    turn = random_by_max_turn(trials, by=(by,))
    names = sorted(dict.fromkeys(sub[by]), key=lambda n: (str(n).rsplit(":", 1)[-1] == "scripted", str(n)))
    lines = []

    def cell(r: pd.Series | None) -> str:
        if r is None or int(r["trials"]) == 0:
            return f"{'-':>26}"
        return f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])},{_pct(r['ci_high'])}] n={int(r['trials']):<4}".rjust(26)

    for preset in dict.fromkeys(sub["preset"]):
        for title, table, key in (("subgoals", sub, "n_subgoals"), ("max turn (deg)", turn, "max_turn_bin")):
            t = table[table["preset"] == preset]
            if t.empty:
                continue
            lines.append(f"Random missions '{preset}': success (%) [Wilson 95% CI] by {title}")
            lines.append(f"{title:<16}" + "".join(f"{n:>26}" for n in names))
            keys = list(dict.fromkeys(t[key])) if key == "n_subgoals" else turn_bin_labels()
            for k in keys:
                row = [t[(t[key] == k) & (t[by] == n)] for n in names]
                lines.append(f"{str(k):<16}" + "".join(cell(r.iloc[0] if len(r) else None) for r in row))
            lines.append("")
    return "\n".join(lines).rstrip()
