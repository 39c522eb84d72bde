"""Reading and validating the tables of docs/data-contracts.md; atomic file writes.

Every table is checked against its schema on load. A malformed table raises
:class:`SchemaError` naming the file, the missing and the badly typed columns and the
expected schema, so the user can fix the producer rather than debug a plot. Optional files
(missions, trajectories, meta) that are absent are recorded in
:attr:`ResultsFolder.problems` for the report to state, never raised.

Nothing here imports simulation code (``harness.dynamics``, ``envs``, ``algos``,
``evaluate``): the report must build on a machine that cannot fly anything.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from harness.atomic import atomic_path  # re-exported: the project's one atomic-write helper
from harness.reasons import normalize_label

__all__ = [
    "SchemaError",
    "TRIALS_SCHEMA",
    "TRAJECTORIES_SCHEMA",
    "MISSIONS_SCHEMA",
    "EPISODES_SCHEMA",
    "ResultsFolder",
    "load_results",
    "load_trajectories",
    "load_missions",
    "load_episodes",
    "validate_table",
    "atomic_path",
]

# Column -> type ("str", "int", "float", "bool"), in the order of docs/data-contracts.md.
TRIALS_SCHEMA: dict[str, str] = {
    "scenario": "str",
    "case": "str",
    "backend": "str",
    "aircraft": "str",
    "policy": "str",
    "policy_stage": "str",
    "seed": "int",
    "trial": "int",
    "success": "bool",
    "n_subgoals": "int",
    "subgoals_reached": "int",
    "reached_mask": "str",
    "final_reached": "bool",
    "time_s": "float",
    "path_length_m": "float",
    "fuel_used_kg": "float",
    "return": "float",
    "termination_reason": "str",
}
TRAJECTORIES_SCHEMA: dict[str, str] = {
    "scenario": "str",
    "case": "str",
    "backend": "str",
    "policy": "str",
    "policy_stage": "str",
    "seed": "int",
    "trial": "int",
    "t_s": "float",
    "north_m": "float",
    "east_m": "float",
    "altitude_m": "float",
    "airspeed_mps": "float",
    "heading_rad": "float",
    "flight_path_rad": "float",
    "bank_rad": "float",
    "active_goal": "int",
}
MISSIONS_SCHEMA: dict[str, str] = {
    "scenario": "str",
    "case": "str",
    "goal_index": "int",
    "kind": "str",
    "north_m": "float",
    "east_m": "float",
    "altitude_m": "float",
    "radius_m": "float",
}
EPISODES_SCHEMA: dict[str, str] = {
    "episode": "int",
    "timesteps": "int",
    "wall_s": "float",
    "stage": "str",
    "stage_index": "int",
    "success": "bool",
    "subgoals_reached": "int",
    "n_goals": "int",
    "return": "float",
    "length": "int",
    "termination_reason": "str",
}

#: Columns that identify one trial (one mission flown once by one policy on one backend).
TRIAL_KEY = ["scenario", "case", "backend", "policy", "policy_stage", "seed", "trial"]


class SchemaError(ValueError):
    """A table does not match docs/data-contracts.md; the message names file and columns."""


def _schema_text(schema: Mapping[str, str]) -> str:
    return ", ".join(f"{c}: {t}" for c, t in schema.items())


def _first_bad(col: pd.Series, ok: pd.Series) -> Any:
    bad = col[~ok.astype(bool)]
    return bad.iloc[0] if len(bad) else (col.iloc[0] if len(col) else None)


def _coerce(col: pd.Series, kind: str) -> tuple[pd.Series | None, Any]:
    """``(converted column, None)``, or ``(None, an offending value)`` if it is not ``kind``.

    Accepted without guessing: str = text values (no missing ones); bool = booleans,
    0/1 integers or the words True/False/true/false/1/0; int = integers, or floats that
    are all whole; float = any number (NaN allowed).
    """
    dt = col.dtype
    if kind == "str":
        ok = col.map(lambda v: isinstance(v, str))
        return (col.astype(object), None) if ok.all() else (None, _first_bad(col, ok))
    if kind == "bool":
        if pd.api.types.is_bool_dtype(dt):
            return col.astype(bool), None
        words = {
            True: True,
            False: False,
            "True": True,
            "False": False,
            "true": True,
            "false": False,
            "1": True,
            "0": False,
        }  # 1 and 0 match the True/False keys
        ok = col.map(lambda v: isinstance(v, (bool, np.bool_, str, int, np.integer)) and v in words)
        return (col.map(words).astype(bool), None) if ok.all() else (None, _first_bad(col, ok))
    if kind == "int":
        if pd.api.types.is_integer_dtype(dt) and not pd.api.types.is_bool_dtype(dt):
            return col.astype(np.int64), None
        if pd.api.types.is_float_dtype(dt):
            ok = col.notna() & (col % 1 == 0)
            return (col.astype(np.int64), None) if ok.all() else (None, _first_bad(col, ok))
        return None, _first_bad(col, pd.Series(False, index=col.index))
    if kind == "float":
        if pd.api.types.is_numeric_dtype(dt) and not pd.api.types.is_bool_dtype(dt):
            return col.astype(float), None
        return None, _first_bad(col, pd.Series(False, index=col.index))
    raise ValueError(f"unknown schema type {kind!r}")


def validate_table(df: pd.DataFrame, schema: Mapping[str, str], path: Path, what: str) -> pd.DataFrame:
    """Check ``df`` against ``schema`` and return it with canonical dtypes.

    Raises :class:`SchemaError` listing every missing column and every column whose values
    are not of the expected type (with an offending value), plus the expected schema.
    For trials, ``reached_mask`` must be 0/1 text with one character per goal
    (``n_subgoals + 1``). Extra columns are kept.
    """
    missing = [c for c in schema if c not in df.columns]
    bad = []
    out = df.copy()
    for c, kind in schema.items():
        if c in missing:
            continue
        conv, example = _coerce(df[c], kind)
        if conv is None:
            if isinstance(example, np.generic):
                example = example.item()  # 1000.5, not np.float64(1000.5)
            shown = "a missing value" if pd.isna(example) else repr(example)
            bad.append(f"{c} (expected {kind}, got {df[c].dtype} with {shown})")
        else:
            out[c] = conv
    if "reached_mask" in schema and not missing and not bad:
        ok = out["reached_mask"].str.fullmatch(r"[01]+").astype(bool)
        if "n_subgoals" in schema:
            ok &= out["reached_mask"].str.len() == out["n_subgoals"] + 1
        if not ok.all():
            r = out[~ok].iloc[0]
            bad.append(
                f"reached_mask (expected one 0/1 character per goal, n_subgoals + 1; "
                f"{int((~ok).sum())} rows differ, e.g. {r['reached_mask']!r} with n_subgoals={r['n_subgoals']})"
            )
    if missing or bad:  # one line, as every bad-input message of the CLI
        parts = [f"missing columns: {missing}"] if missing else []
        if bad:
            parts.append("bad columns: " + "; ".join(bad))
        parts.append(f"expected schema (docs/data-contracts.md): {_schema_text(schema)}")
        raise SchemaError(f"{path}: malformed {what} table: " + " | ".join(parts))
    return out


def _read_table(path: Path, schema: Mapping[str, str], what: str) -> pd.DataFrame:
    try:
        if path.suffix == ".parquet":
            df = pd.read_parquet(path)
        else:
            # Read declared text columns as text: a reached_mask like "0111" must not become 111.
            head = pd.read_csv(path, nrows=0).columns
            dtypes = {c: str for c, t in schema.items() if t == "str" and c in head}
            df = pd.read_csv(path, dtype=dtypes, keep_default_na=False, na_values=[""])
    except (OSError, ValueError) as e:
        raise SchemaError(f"{path}: cannot read {what} table: {e}") from e
    out = validate_table(df, schema, path, what)
    if "termination_detail" in out.columns:  # optional text; empty (no flag) reads back from CSV as NaN
        detail = out["termination_detail"]
        out["termination_detail"] = detail.astype(object).where(detail.notna(), "").astype(str)
    if "termination_reason" in schema:
        # folders written before the reasons were unified (goal_reached, fuel_empty, diverged_*) read as today's
        out["termination_reason"] = out["termination_reason"].map(normalize_label)
    return out


@dataclass
class ResultsFolder:
    """One evaluation result folder, validated.

    ``trials`` is always present; ``missions`` and ``meta`` may be None and
    ``trajectories_file`` may be None, in which case ``problems`` says why.
    """

    path: Path
    trials: pd.DataFrame
    missions: pd.DataFrame | None
    trajectories_file: Path | None
    meta: dict[str, Any] | None
    problems: list[str] = field(default_factory=list)

    @property
    def backends(self) -> list[str]:
        return sorted(self.trials["backend"].unique())


def load_results(folder: str | os.PathLike) -> ResultsFolder:
    """Load and validate ``trials`` (parquet preferred, else csv), ``missions.csv``, ``meta.json``.

    Raises :class:`SchemaError` if the folder or its trials table is missing or malformed;
    missing optional files are listed in ``problems``.
    """
    path = Path(folder)
    if not path.is_dir():
        raise SchemaError(
            f"{path}: results folder does not exist (expected the --out folder of `uav-harness evaluate`)"
        )
    problems: list[str] = []
    for name in ("trials.parquet", "trials.csv"):
        if (path / name).is_file():
            trials = _read_table(path / name, TRIALS_SCHEMA, "trials")
            break
    else:
        raise SchemaError(
            f"{path}: no trials.parquet or trials.csv; expected an evaluation "
            f"results folder with a trials table: {_schema_text(TRIALS_SCHEMA)}"
        )
    if trials.empty:
        raise SchemaError(f"{path}: the trials table has no rows")
    missions = None
    if (path / "missions.csv").is_file():
        missions = load_missions(path / "missions.csv")
    else:
        problems.append(f"{path}: no missions.csv (goals cannot be drawn)")
    traj: Path | None = path / "trajectories.parquet" if (path / "trajectories.parquet").is_file() else None
    if traj is None:
        problems.append(f"{path}: no trajectories.parquet (no trajectory plots)")
    meta = None
    if (path / "meta.json").is_file():
        try:
            meta = json.loads((path / "meta.json").read_text())
        except json.JSONDecodeError as e:
            raise SchemaError(f"{path / 'meta.json'}: not valid JSON: {e}") from e
        if not isinstance(meta, dict):
            raise SchemaError(
                f"{path / 'meta.json'}: expected a JSON object with keys policy_card, "
                f"backend, aircraft, trials, seeds, commit, created_utc, got {type(meta).__name__}"
            )
    else:
        problems.append(f"{path}: no meta.json (policy card, commit and seeds unknown)")
    return ResultsFolder(path, trials, missions, traj, meta, problems)


def load_trajectories(path: str | os.PathLike) -> pd.DataFrame:
    """Load and validate a ``trajectories.parquet``, sorted by trial key and time."""
    p = Path(path)
    df = _read_table(p, TRAJECTORIES_SCHEMA, "trajectories")
    return df.sort_values(TRIAL_KEY + ["t_s"], kind="stable").reset_index(drop=True)


def load_missions(path: str | os.PathLike) -> pd.DataFrame:
    """Load and validate a ``missions.csv``."""
    return _read_table(Path(path), MISSIONS_SCHEMA, "missions")


def load_episodes(run_dir: str | os.PathLike) -> pd.DataFrame:
    """Load and validate ``RUN_DIR/episodes.csv`` (raises :class:`SchemaError` if absent)."""
    p = Path(run_dir) / "episodes.csv"
    if not p.is_file():
        raise SchemaError(
            f"{p}: no episodes.csv in run folder {Path(run_dir)} (expected columns: {_schema_text(EPISODES_SCHEMA)})"
        )
    df = _read_table(p, EPISODES_SCHEMA, "episodes")
    return df.sort_values("episode", kind="stable").reset_index(drop=True)
