"""evaluate --wind-mps/--wind-from-deg/--turbulence, the robustness sweep and its page (point mass only)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from harness.cli import main
from harness.reporting.robustness import COLUMNS, draw_robustness, robustness_markdown, robustness_table


def _evaluate_scripted(out, trials: int, *flags: str) -> int:
    """``uav-harness evaluate`` of the scripted pilot on scenario 1 case a, ``trials`` trials, more ``flags``."""
    argv = ["evaluate", "--policy", "scripted", "--scenarios", "scenario1/a", "--trials", str(trials), *flags]
    return main([*argv, "--out", str(out)])


def test_evaluate_flags_reach_the_trials_and_meta(tmp_path, capsys):
    out = tmp_path / "ev"
    flags = ("--wind-mps", "12", "--wind-from-deg", "90", "--turbulence", "light", "--no-trajectories")
    assert _evaluate_scripted(out, 2, *flags) == 0
    t = pd.read_parquet(out / "trials.parquet")
    assert (t["wind_mps"] == 12.0).all() and (t["wind_from_deg"] == 90.0).all() and (t["turbulence"] == "light").all()
    meta = json.loads((out / "meta.json").read_text())
    assert meta["disturbance"]["wind_mps"] == 12.0 and meta["disturbance"]["turbulence"] == "light"
    assert meta["twin"] == "paper"
    # calm air is recorded too
    assert _evaluate_scripted(tmp_path / "calm", 1, "--no-trajectories") == 0
    c = pd.read_parquet(tmp_path / "calm" / "trials.parquet")
    assert (c["wind_mps"] == 0.0).all() and (c["turbulence"] == "none").all()


def test_evaluate_rejects_bad_wind_with_one_line(tmp_path, capsys):
    rc = _evaluate_scripted(tmp_path / "x", 1, "--wind-mps", "-4")
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "wind_mps" in err, err


def _fake_trials() -> pd.DataFrame:
    rows = []
    for backend in ("pointmass", "jsbsim"):
        for policy in ("curriculum", "scripted"):
            for wind, level in ((0.0, "none"), (10.0, "none"), (20.0, "none"), (10.0, "light"), (10.0, "severe")):
                for t in range(4):
                    rows.append(
                        {
                            "backend": backend,
                            "policy": policy,
                            "wind_mps": wind,
                            "wind_from_deg": 270.0,
                            "turbulence": level,
                            "success": bool((t + int(wind) // 10) % 3),
                        }
                    )
    return pd.DataFrame(rows)


SWEEPS = {
    "wind": [(0.0, "none"), (10.0, "none"), (20.0, "none")],
    "turbulence": [(10.0, "none"), (10.0, "light"), (10.0, "severe")],
}


def test_robustness_table_and_page_from_tables_only(tmp_path):
    table = robustness_table(_fake_trials(), SWEEPS)
    assert list(table.columns) == list(COLUMNS)
    assert len(table) == 2 * 2 * 6  # (10, none) appears in both sweeps
    row = table[
        (table["sweep"] == "wind")
        & (table["wind_mps"] == 10.0)
        & (table["backend"] == "jsbsim")
        & (table["policy"] == "scripted")
    ].iloc[0]
    assert row["trials"] == 4 and row["successes"] == sum(bool((t + 1) % 3) for t in range(4))
    assert row["ci_low"] <= row["success_rate"] <= row["ci_high"]
    fig = draw_robustness(table, "test")
    fig.savefig(tmp_path / "r.png", dpi=60)
    assert (tmp_path / "r.png").stat().st_size > 10_000
    md = robustness_markdown(table)
    assert "success vs wind" in md and "success vs turbulence" in md and "jsbsim / scripted" in md


def test_robustness_command_point_mass_small(tmp_path, capsys):
    out = tmp_path / "rob"
    args = [
        "robustness",
        "--policy",
        "scripted",
        "--backends",
        "pointmass",
        "--scenarios",
        "scenario1/a",
        "--wind-speeds",
        "0",
        "20",
        "--turbulence-levels",
        "none",
        "severe",
        "--trials",
        "2",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    table = pd.read_csv(out / "tables" / "robustness.csv")
    assert set(table["sweep"]) == {"wind", "turbulence"}
    assert sorted(table.loc[table["sweep"] == "wind", "wind_mps"]) == [0.0, 20.0]
    assert set(table.loc[table["sweep"] == "turbulence", "turbulence"]) == {"none", "severe"}
    assert (table["trials"] == 2).all()
    for f in ("robustness.png", "robustness.pdf", "robustness.md"):
        assert (out / f).stat().st_size > 0
    trials = pd.read_csv(out / "tables" / "robustness_trials.csv")
    assert len(trials) == 4 * 2  # cells (0, none), (20, none), (10, none), (10, severe), 2 trials each
    capsys.readouterr()
    assert main(args) == 0  # rerun: every cell kept, same table
    assert "(kept)" in capsys.readouterr().err
    np.testing.assert_array_equal(pd.read_csv(out / "tables" / "robustness.csv")["successes"], table["successes"])
