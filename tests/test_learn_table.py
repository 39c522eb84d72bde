"""``reports/full-curriculum/learn_table.py``: the README's wall-clock-to-the-end figures from bench learn JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.report_scripts import load_report_script


@pytest.fixture(scope="module")
def learn_table():
    return load_report_script("full-curriculum/learn_table.py")


def _bench_learn(path: Path, seed: int, wall: float, reached: bool, config: str = "full_x") -> Path:
    """A bench learn --json output with the fields the script reads (two stages)."""
    promotions = [
        {"stage": "stage1", "wall_s": wall / 3, "recent_success_rate": 0.95},
        {"stage": "last", "wall_s": wall, "recent_success_rate": 0.97 if reached else 0.951},
    ]
    data = {
        "config_name": config,
        "seed": seed,
        "reached": reached,
        "wall_to_end_s": wall,
        "timesteps_to_end": int(wall * 1000),
        "promotions": promotions,
        "steps_per_s": wall * 10,
        "torch_threads_used": 2,
    }
    path.write_text(json.dumps(data))
    return path


def test_summary_counts_gates_and_spreads_by_outcome(tmp_path, learn_table):
    files = [
        _bench_learn(tmp_path / "bench_learn_a_s0.json", 0, 300.0, True),
        _bench_learn(tmp_path / "bench_learn_a_s1.json", 1, 400.0, False),
        _bench_learn(tmp_path / "bench_learn_a_s2.json", 2, 320.0, True),
        _bench_learn(tmp_path / "bench_learn_a_s0_again.json", 0, 310.0, True),  # seed 0 run twice
        _bench_learn(tmp_path / "bench_learn_b_s0.json", 0, 500.0, False, config="full_y"),
    ]
    assert learn_table.learn_files([tmp_path]) == sorted(files)
    rows = [learn_table.learn_row(f) for f in files]
    assert rows[1]["last_stage_success"] == 0.951
    assert rows[1]["promotions_wall_s"] == "133 / 400"
    x, y = learn_table.summary(rows)
    assert (x["config"], x["runs"], x["seeds"], x["met_last_gate"]) == ("full_x", 4, 3, 3)
    assert x["wall_to_end_all"] == "300 / 315 / 400 s"
    assert x["wall_to_end_met"] == "300 / 310 / 320 s"
    assert x["wall_to_end_missed"] == "400 / 400 / 400 s"
    assert x["max_wall_to_end_min"] == 6.7
    assert x["met_last_gate_ci95"] == "30-95 %"  # Wilson 95 % for 3 of 4
    assert x["median_steps_per_s"] == 3150  # of 3,000 / 4,000 / 3,200 / 3,100
    assert (y["config"], y["met_last_gate"], y["wall_to_end_met"]) == ("full_y", 0, "-")


def test_bad_input_is_one_line(tmp_path, learn_table, capsys):
    with pytest.raises(SystemExit, match="neither a file nor a folder"):
        learn_table.main([str(tmp_path / "missing.json")])
    (tmp_path / "bench_learn_bad.json").write_text("{}")
    with pytest.raises(SystemExit, match="not a bench learn --json output"):
        learn_table.main([str(tmp_path)])
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match="no bench_learn_"):
        learn_table.main([str(tmp_path / "empty")])


def test_main_prints_both_tables_and_writes_csv(tmp_path, learn_table, capsys):
    _bench_learn(tmp_path / "bench_learn_a_s0.json", 0, 300.0, True)
    out_csv = tmp_path / "t.csv"
    assert learn_table.main([str(tmp_path), "--csv", str(out_csv)]) == 0
    printed = capsys.readouterr().out
    assert "| full_x | 0 | True | 300.0 |" in printed
    assert "| full_x | 1 | 1 | 1 | 21-100 % | 300 / 300 / 300 s |" in printed
    assert out_csv.read_text().splitlines()[0].startswith("file,config,seed,reached")
