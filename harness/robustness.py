"""Robustness sweeps: fly policies on both backends in wind and turbulence (``uav-harness robustness``).

A sweep is two series of evaluation cells on the chosen missions (default ``scenario2``):

* **wind**: steady wind of each speed in ``wind_speeds_mps`` (default 0, 5, 10, 15, 20 m/s)
  from ``wind_from_deg``, no turbulence;
* **turbulence**: each MIL-F-8785C level in ``turbulence_levels`` with a steady wind of
  ``turbulence_wind_mps`` (default 10 m/s, the acceptance point "moderate turbulence with
  10 m/s wind").

Every (backend, policy, cell) is one ordinary evaluation folder (``docs/data-contracts.md``)
under ``OUT/results/<backend>/<policy>/<cell>/``, written by
:func:`harness.evaluate.evaluate_policy_to` with ``reuse=True``: rerunning the command skips
cells already flown with the same request, so an interrupted sweep resumes and a bigger one
adds only what is new. JSBSim cells fly ``jsbsim_trials`` trials per case (a flag, so the
JSBSim part can be run small). The report layer then reads only the tables
(:mod:`harness.reporting.robustness`): ``OUT/tables/robustness.csv``, ``OUT/robustness.png``,
``OUT/robustness.pdf``, ``OUT/robustness.md``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import pandas as pd

from harness.config import ConfigError, require
from harness.disturbance import TURBULENCE_LEVELS, Disturbance, TurbulenceLevel
from harness.provenance import command_line

#: characters a policy label may use besides letters and digits (labels name result folders)
LABEL_CHARS = "-_.:+"


@dataclass(frozen=True)
class RobustnessPlan:
    """What a robustness sweep flies (defaults: the issue's robustness curves)."""

    policies: tuple[str, ...] = ("shipped", "scripted")  #: policy specs (``shipped``, ``scripted``, files)
    backends: tuple[str, ...] = ("pointmass", "jsbsim")
    scenarios: tuple[str, ...] = ("scenario2",)  #: scenario or scenario/case names
    wind_speeds_mps: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0)
    wind_from_deg: float = 270.0  #: a westerly: crosswind on the northbound legs
    turbulence_levels: tuple[str, ...] = TURBULENCE_LEVELS
    turbulence_wind_mps: float = 10.0  #: steady wind during the turbulence series
    trials: int = 30  #: trials per case on the point mass
    jsbsim_trials: int = 10  #: trials per case on JSBSim
    seed: int = 0
    workers: int = 2  #: JSBSim worker processes
    twin: str = "paper"  #: point-mass twin (``paper`` or ``lagged``)
    max_episode_steps: int = 2000
    labels: tuple[str, ...] = field(default=())  #: optional policy labels (one per policy)

    def validate(self) -> None:
        require(len(self.policies) >= 1, "robustness: give at least one --policy")
        for b in self.backends:
            require(b in ("pointmass", "jsbsim"), f"robustness: backend {b!r} unknown; use pointmass and/or jsbsim")
        for lv in self.turbulence_levels:
            require(
                lv in TURBULENCE_LEVELS, f"robustness: turbulence level {lv!r} unknown; use {list(TURBULENCE_LEVELS)}"
            )
        require(self.trials >= 1 and self.jsbsim_trials >= 1, "robustness: --trials and --jsbsim-trials must be >= 1")
        require(self.workers >= 1, f"robustness: workers={self.workers} must be >= 1 (JSBSim worker processes)")
        require(
            not self.labels or len(self.labels) == len(self.policies),
            f"robustness: {len(self.labels)} labels for {len(self.policies)} policies; give one per policy",
        )
        for lab in self.labels:
            require(
                bool(lab) and not lab.startswith(".") and all(ch.isalnum() or ch in LABEL_CHARS for ch in lab),
                f"robustness: --label {lab!r} is not allowed: a label names result folders, so use letters, digits "
                f"and {' '.join(repr(c) for c in LABEL_CHARS)} (no '/', no leading '.'), e.g. robust-s0",
            )
        # folder names and table names: policies sharing either would merge their results
        tags, names = self.tags(), self.names()
        dups = sorted({t for t in tags if tags.count(t) > 1} | {n for n in names if names.count(n) > 1})
        require(
            not dups,
            f"robustness: label(s) {dups} given to more than one policy ({' '.join(self.policies)}), which would "
            f"merge their results; give each --policy its own --label"
            if self.labels
            else f"robustness: policies {list(self.policies)} share the name(s) {dups} (folders {tags}, names in the "
            f"tables {names}), which would merge their results; give one distinct --label per --policy, e.g. "
            f"--label {' '.join(f'{t}-{k}' for k, t in enumerate(tags))}",
        )
        for w in (*self.wind_speeds_mps, self.turbulence_wind_mps):
            Disturbance(wind_mps=w, wind_from_deg=self.wind_from_deg).validate()

    def tags(self) -> list[str]:
        """Folder name of each policy under ``OUT/results/<backend>/``: its label, else its name or file stem."""
        labels: tuple[str | None, ...] = self.labels or tuple(None for _ in self.policies)
        return [
            label or (Path(spec).stem if spec not in ("shipped", "scripted") else spec)
            for spec, label in zip(self.policies, labels)
        ]

    def names(self) -> list[str]:
        """Name of each policy in the tables (the trials' ``policy`` column): its label, else the name the
        policy flies under (:func:`harness.policies.policy_name`: ``shipped`` is ``curriculum``)."""
        from harness.policies import policy_name

        labels: tuple[str | None, ...] = self.labels or tuple(None for _ in self.policies)
        return [label or policy_name(spec) for spec, label in zip(self.policies, labels)]

    def cells(self) -> dict[str, list[tuple[float, str]]]:
        """Sweep name -> its (wind_mps, turbulence) points."""
        return {
            "wind": [(float(w), "none") for w in self.wind_speeds_mps],
            "turbulence": [(float(self.turbulence_wind_mps), lv) for lv in self.turbulence_levels],
        }


def cell_name(wind_mps: float, turbulence: str) -> str:
    """Folder name of one cell, e.g. ``wind10_moderate``."""
    return f"wind{wind_mps:g}_{turbulence}"


def run_sweep(plan: RobustnessPlan, out: str | Path, progress: bool = True) -> pd.DataFrame:
    """Fly every cell not already in ``out`` and return all trials (the cells' trials tables, concatenated)."""
    from harness.evaluate import evaluate_policy_to

    plan.validate()
    out = Path(out)
    points = sorted(
        {p for pts in plan.cells().values() for p in pts}, key=lambda p: (p[0], TURBULENCE_LEVELS.index(p[1]))
    )
    labels: tuple[str | None, ...] = plan.labels or tuple(None for _ in plan.policies)
    tables = []
    t0 = time.perf_counter()
    total = len(plan.backends) * len(plan.policies) * len(points)
    done = 0
    for backend in plan.backends:
        trials = plan.jsbsim_trials if backend == "jsbsim" else plan.trials
        for spec, label, tag in zip(plan.policies, labels, plan.tags()):
            for wind, level in points:
                turbulence = cast(TurbulenceLevel, level)  # a level: plan.validate() checked it
                dist = Disturbance(
                    wind_mps=wind, wind_from_deg=plan.wind_from_deg, turbulence=turbulence, seed=plan.seed
                )
                folder = out / "results" / backend / tag / cell_name(wind, level)
                res = evaluate_policy_to(
                    folder,
                    spec,
                    backend,
                    scenarios=list(plan.scenarios),
                    trials=trials,
                    seed=plan.seed,
                    label=label,
                    max_episode_steps=plan.max_episode_steps,
                    workers=plan.workers,
                    record_trajectories=False,
                    disturbance=dist,
                    twin=plan.twin if backend == "pointmass" else "paper",
                    progress=False,
                    reuse=True,
                )
                tables.append(res.trials)
                done += 1
                if progress:
                    ok = int(res.trials["success"].sum())
                    el = time.perf_counter() - t0
                    print(
                        f"  [{done}/{total}] {backend} {res.policy} wind {wind:g} m/s, turbulence {level}: "
                        f"{ok}/{len(res.trials)} succeeded{' (kept)' if res.reused else ''}; {el:.0f} s elapsed",
                        file=sys.stderr,
                    )
    if not tables:
        raise ConfigError("robustness: nothing to fly (no backends or points)")
    return pd.concat(tables, ignore_index=True)


def write_robustness(plan: RobustnessPlan, trials: pd.DataFrame, out: str | Path) -> pd.DataFrame:
    """The table, the Markdown summary and the page of a finished sweep; returns the table."""
    from harness.reporting.robustness import robustness_markdown, robustness_table, write_robustness_page

    out = Path(out)
    table = robustness_table(trials, plan.cells())
    (out / "tables").mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "tables" / "robustness.csv", index=False)
    trials.to_csv(out / "tables" / "robustness_trials.csv", index=False)
    sub = (
        f"missions {', '.join(plan.scenarios)}; wind from {plan.wind_from_deg:g} deg; "
        f"point-mass twin {plan.twin}; seeds {plan.seed}..; command: {command_line() or 'harness.robustness'}"
    )
    write_robustness_page(table, out, sub)
    (out / "robustness.md").write_text(
        "# Robustness: success vs wind and turbulence\n\n" + sub + "\n\n" + robustness_markdown(table)
    )
    return table
