"""ACMI 2.1 export: committed reference file, flat-earth conversion, structure, CLI."""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import pandas as pd
import pytest

from harness.acmi import export_acmi, local_to_geodetic
from harness.commands.export_acmi import add_arguments as add_export_acmi_arguments
from harness.commands.export_acmi import run as run_export_acmi

FIX = Path(__file__).parent / "fixtures"
PM, JSB = FIX / "results_pointmass", FIX / "results_jsbsim"
REFERENCE = FIX / "scenario2_c_trial0.acmi"


def known_trajectory() -> pd.DataFrame:
    """scenario2 case c, trial 0, curriculum final, on both backends (as make_fixtures.py)."""
    tj = pd.concat([pd.read_parquet(PM / "trajectories.parquet"), pd.read_parquet(JSB / "trajectories.parquet")])
    return tj[
        (tj["scenario"] == "scenario2")
        & (tj["case"] == "c")
        & (tj["trial"] == 0)
        & (tj["policy"] == "curriculum")
        & (tj["policy_stage"] == "final")
    ]


def test_export_matches_committed_reference(tmp_path):
    out = export_acmi(known_trajectory(), tmp_path / "t.acmi", pd.read_csv(PM / "missions.csv"))
    got, want = out.read_text().splitlines(), REFERENCE.read_text().splitlines()
    diff = [(i, g, w) for i, (g, w) in enumerate(zip(got, want)) if g != w]
    assert len(got) == len(want) and not diff, diff[:5]


@pytest.mark.parametrize(
    "lat_deg,m_per_deg_lat,m_per_deg_lon",
    [
        # Length of one degree on the WGS-84 ellipsoid, as tabulated (e.g. Wikipedia, "Latitude"):
        (30.0, 110852.4, 96486.0),
        (45.0, 111132.9, 78847.0),
    ],
)
def test_flat_earth_conversion_against_published_degree_lengths(lat_deg, m_per_deg_lat, m_per_deg_lon):
    lat, lon = local_to_geodetic(1000.0, 0.0, lat_deg, 10.0)
    assert (lat - lat_deg) * m_per_deg_lat == pytest.approx(1000.0, rel=2e-5) and lon == 10.0
    lat, lon = local_to_geodetic(0.0, 1000.0, lat_deg, 10.0)
    assert (lon - 10.0) * m_per_deg_lon == pytest.approx(1000.0, rel=2e-5) and lat == lat_deg


def test_structure_of_the_reference_file():
    lines = REFERENCE.read_text().splitlines()
    assert lines[:2] == ["FileType=text/acmi/tacview", "FileVersion=2.1"]
    head = [ln for ln in lines if ln.startswith("0,")]
    assert {
        "0,ReferenceTime=2025-01-01T00:00:00Z",
        "0,ReferenceLongitude=125.000000",
        "0,ReferenceLatitude=36.000000",
    } <= set(head)
    times = [float(ln[1:]) for ln in lines if ln.startswith("#")]
    assert times == sorted(times) and times[0] == 0.0
    aircraft = [ln for ln in lines if "Type=Air+FixedWing" in ln]
    goals = [ln for ln in lines if "Type=Navaid+Static+Waypoint" in ln]
    assert len(aircraft) == 2 and len(goals) == 6  # start, 4 subgoals, final goal
    assert all(re.search(r",T=[-\d.]+\|[-\d.]+\|[\d.]+,", g) for g in goals)
    assert all("Radius=2000.0" in g for g in goals)
    t = known_trajectory()
    for ln in aircraft:
        oid = ln.split(",")[0]
        samples = [x for x in lines if x.startswith(oid + ",T=")]
        backend = "jsbsim" if "Group=jsbsim" in ln else "pointmass"
        assert len(samples) == (t["backend"] == backend).sum()
        assert all(len(x.split(",")[1][2:].split("|")) == 6 for x in samples)  # lon|lat|alt|roll|pitch|yaw
    # The second JSBSim sample decodes back to the local frame (metres, degrees).
    first = t[t["backend"] == "jsbsim"].iloc[1]
    row = [x for x in lines if x.startswith("100,T=")][1]
    dlon, dlat, alt, roll, pitch, yaw = map(float, row.split(",")[1][2:].split("|"))
    lat, lon = local_to_geodetic(first["north_m"], first["east_m"], 36.0, 125.0)
    assert dlat == pytest.approx(lat - 36.0, abs=1e-7) and dlon == pytest.approx(lon - 125.0, abs=1e-7)
    assert alt == pytest.approx(first["altitude_m"], abs=0.05)
    assert roll == pytest.approx(math.degrees(first["bank_rad"]), abs=0.05)
    assert yaw == pytest.approx(math.degrees(first["heading_rad"]) % 360, abs=0.05)


def test_cli_filters_and_errors(tmp_path, capsys):
    parser = add_export_acmi_arguments(argparse.ArgumentParser())
    out = tmp_path / "one.acmi"
    args = parser.parse_args(
        [str(PM), "--out", str(out), "--scenario", "scenario1", "--case", "b", "--trial", "2", "--policy", "baseline"]
    )
    assert run_export_acmi(args) == 0
    text = out.read_text()
    assert text.count("Type=Air+FixedWing") == 1 and "baseline scenario1 b seed 1002 trial 2 (pointmass)" in text
    assert "1 trajectories" in capsys.readouterr().out
    args = parser.parse_args([str(PM), "--out", str(out), "--case", "z"])
    assert run_export_acmi(args) == 2
    err = capsys.readouterr().err
    assert "no trajectory with case='z'" in err and "'a', 'b', 'c', 'd'" in err
    assert run_export_acmi(parser.parse_args([str(tmp_path), "--out", str(out)])) == 2
    assert "no trajectories.parquet" in capsys.readouterr().err


def test_export_is_deterministic_and_validates_input(tmp_path):
    t = known_trajectory()
    a, b = export_acmi(t, tmp_path / "a.acmi"), export_acmi(t.iloc[::-1], tmp_path / "b.acmi")
    assert a.read_bytes() == b.read_bytes()
    from harness.reporting.io import SchemaError

    with pytest.raises(SchemaError, match="missing columns: \\['bank_rad'\\]"):
        export_acmi(t.drop(columns=["bank_rad"]), tmp_path / "c.acmi")
    with pytest.raises(ValueError, match="no trajectory rows"):
        export_acmi(t.iloc[:0], tmp_path / "d.acmi")
