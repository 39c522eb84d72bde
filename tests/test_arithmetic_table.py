"""``reports/performance/arithmetic.py``: measured speed beside the arithmetic ceiling, from bench train JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.report_scripts import load_report_script


@pytest.fixture(scope="module")
def arithmetic():
    return load_report_script("performance/arithmetic.py")


MACS = {
    "plain_ppo": 1000.0,
    "intrinsic_value_head": 10.0,
    "rnd_bonus": 40.0,
    "rnd_predictor": 50.0,
    "sil": 100.0,
    "method": 200.0,
    "total": 1200.0,
    "ceiling_vs_plain_ppo": 1000.0 / 1200.0,
}


def _components(path: Path, off: float, plain: float, us: dict, ratio: float, macs: dict | None = MACS) -> Path:
    """A bench train --components --json output with the fields the script reads (2 threads)."""
    data = {
        "config": "full_margin_fpa_t2.toml",
        "component_threads": 2,
        "harness_off_t2": {"steps_per_s": off},
        "plain_ppo_t2": {"steps_per_s": plain},
        "component_us_per_step": us,
        "harness_vs_best_plain_ppo": ratio,
    }
    if macs is not None:
        data["linear_macs_per_step"] = macs
    path.write_text(json.dumps(data))
    return path


def test_rows_set_the_measured_times_beside_the_macs(tmp_path, arithmetic):
    folder = tmp_path / "components-x"
    folder.mkdir()
    # off: 1e6 / 50k = 20 us a step for 1,000 MACs -> 20,000 ns per 1,000 MACs; the method: 8 us for 200 MACs
    _components(folder / "abc_run1.json", 50_000.0, 40_000.0, {"rnd_and_sil": 8.0, "rnd": 2.0, "sil": 6.0}, 0.8)
    _components(folder / "abc_run2.json", 50_000.0, 50_000.0, {"rnd_and_sil": 4.0, "rnd": 1.0, "sil": 3.0}, 0.9)
    _components(folder / "abc_run3_contended.json", 1.0, 1.0, {"rnd_and_sil": 1.0, "rnd": 1.0, "sil": 1.0}, 0.1)
    rows = [arithmetic.run_row(g, f) for g, f in arithmetic.run_files([folder])]
    first = rows[0]
    assert first["group"] == "components-x" and first["ceiling"] == pytest.approx(1000 / 1200)
    assert first["off_vs_plain"] == pytest.approx(1.25) and first["at_ppo_cost"] == pytest.approx(1.25 * 1000 / 1200)
    assert first["ppo_ns_per_kmac"] == pytest.approx(20_000.0)
    assert first["method_ns_per_kmac"] == pytest.approx(40_000.0) and first["method_cost_per_mac"] == pytest.approx(2.0)
    assert first["rnd_cost_per_mac"] == pytest.approx(1.0) and first["sil_cost_per_mac"] == pytest.approx(3.0)
    # at 0.9 of plain PPO with off 1.25x plain: 1.25 / 0.9 = (1000 + 200 c) / 1000 -> c = (1.25 / 0.9 - 1) * 5
    assert first["cost_per_mac_for_target"] == pytest.approx((1.25 / 0.9 - 1) * 5)
    assert arithmetic.run_row("", folder / "abc_run1.json", target=1.25)["cost_per_mac_for_target"] == 0
    assert [r["contended"] for r in rows] == [False, False, True]
    table = arithmetic.markdown(rows)
    # the median row leaves the contended run out: ratios 0.8 and 0.9 -> 0.850; method cost 2.0 and 1.0 -> 1.50
    assert "| components-x | 2 | 0.850 | 0.833 |" in table and "| 1.50 |" in table.splitlines()[-1]


def test_files_without_the_count_get_it_from_their_config(tmp_path, arithmetic):
    us = {"rnd_and_sil": 7.0, "rnd": 4.0, "sil": 2.0}
    old = _components(tmp_path / "old_run1.json", 30_000.0, 30_000.0, us, 0.85, macs=None)
    got = arithmetic.run_row("", old)
    assert got["group"] == "full_margin_fpa_t2.toml"
    assert got["ceiling"] == pytest.approx(550_912 / 622_000)  # the shipped config: 34 observations, 27 actions


def test_bad_input_is_one_line(tmp_path, arithmetic):
    bad = tmp_path / "bad_run1.json"
    bad.write_text("{}")
    with pytest.raises(SystemExit, match="is not a `bench train --components --json` output"):
        arithmetic.run_row("", bad)
    with pytest.raises(SystemExit, match="neither a file nor a folder"):
        arithmetic.run_files([tmp_path / "missing"])
