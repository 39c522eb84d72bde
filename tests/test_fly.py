"""``uav-harness fly``: waypoint validation, goals changed in flight, outputs of a flown mission."""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.acmi import geodetic_to_local, local_to_geodetic
from harness.cli import main
from harness.config import ConfigError
from harness.envs.goal_env import UAVGoalEnv
from harness.envs.missions import StartState, WorldBox
from harness.fly import (
    GoalEvent,
    ProgressPrinter,
    ProgressState,
    Waypoint,
    check_reachable,
    check_waypoints,
    load_script,
    load_waypoints,
    parse_goal,
    parse_latlon,
)
from harness.reporting.io import TRAJECTORIES_SCHEMA

ACCEPTANCE_GOALS = ["55000,0,5000", "70000,20000,6000", "26000,8000,5000"]
APPENDED = [60000.0, -20000.0, 5000.0]
WORLD = WorldBox()


def _goal_args(goals=ACCEPTANCE_GOALS) -> list[str]:
    return [a for g in goals for a in ("--goal", g)]


# ----------------------------------------------------------------------------- bad input
def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


BAD_INPUT = [
    # (id, callable(tmp_path), message pattern: names the value and the allowed range or form)
    (
        "non-numeric",
        lambda t: parse_goal("55000,abc,5000"),
        r"--goal '55000,abc,5000': E 'abc' is not a number; "
        r"write N,E,ALT",
    ),
    ("two values", lambda t: parse_goal("55000,0"), r"'55000,0' has 2 values; write N,E,ALT"),
    ("nan", lambda t: parse_goal("nan,0,5000"), r"N 'nan' is not a finite number"),
    (
        "north outside",
        lambda t: check_waypoints([parse_goal("250000,0,5000")], WORLD),
        r"north_m 250000 is above the limit 200000 m \(allowed north_m 0\.\.200000 m\)",
    ),
    (
        "east outside",
        lambda t: check_waypoints([parse_goal("50000,-60000,5000")], WORLD),
        r"east_m -60000 is below the limit -50000 m \(allowed east_m -50000\.\.50000 m\)",
    ),
    (
        "below ground",
        lambda t: check_waypoints([parse_goal("50000,0,-100")], WORLD),
        r"--goal '50000,0,-100': altitude_m -100 is below the ground limit 0 m \(allowed altitude_m 0\.\.30000 m\)",
    ),
    (
        "above ceiling",
        lambda t: check_waypoints([parse_goal("50000,0,31000")], WORLD),
        r"altitude_m 31000 is above the limit 30000 m",
    ),
    ("empty list", lambda t: check_waypoints([], WORLD), r"no waypoints given; add --goal N,E,ALT"),
    ("latitude range", lambda t: parse_latlon("95,125,5000"), r"latitude 95 is outside the allowed -90\.\.90 deg"),
    (
        "reference latitude",
        lambda t: parse_latlon("36,125,5000", ref_lat_deg=89.0),
        r"--ref-lat 89\.0 is outside the allowed -85\.\.85 deg",
    ),
    (
        "latlon outside box",
        lambda t: check_waypoints([parse_latlon("38,125,5000")], WORLD),
        r"--latlon '38,125,5000': north_m 22\d{4} is above the limit 200000 m",
    ),
    (
        "toml not valid",
        lambda t: load_waypoints(_write(t, "w.toml", "goals = [[1, 2")),
        r"waypoint file '.*w\.toml' is not valid TOML",
    ),
    (
        "script not valid",
        lambda t: load_script(_write(t, "s.toml", "# Title\nnot toml\n"), WORLD, 2000),
        r"script file '.*s\.toml' is not valid TOML",
    ),
    (
        "toml no goals",
        lambda t: load_waypoints(_write(t, "w.toml", "points = [[1, 2, 3]]")),
        r"unknown key\(s\) \['points'\]",
    ),
    (
        "toml empty goals",
        lambda t: load_waypoints(_write(t, "w.toml", "goals = []")),
        r"goals = \[\] is not a non-empty list of waypoints",
    ),
    (
        "toml text value",
        lambda t: load_waypoints(_write(t, "w.toml", 'goals = [[55000, "x", 5000]]')),
        r"waypoint 0 east_m = 'x' is not a finite number",
    ),
    (
        "csv header",
        lambda t: load_waypoints(_write(t, "w.csv", "n,e,h\n1,2,3\n")),
        r"w\.csv line 1: header \['n', 'e', 'h'\] lacks north_m,east_m,altitude_m",
    ),
    (
        "csv cell",
        lambda t: load_waypoints(_write(t, "w.csv", "north_m,east_m,altitude_m\n55000,0,5000\n6e4,?,5000\n")),
        r"w\.csv line 3: E '\?' is not a number",
    ),
    ("csv empty", lambda t: load_waypoints(_write(t, "w.csv", "")), r"empty file"),
    ("file suffix", lambda t: load_waypoints(_write(t, "w.txt", "")), r"must end in \.toml or \.csv"),
    (
        "script time",
        lambda t: load_script(_write(t, "s.toml", "[[event]]\nat_s = -5\nappend = [6e4, 0, 5e3]\n"), WORLD, 2000),
        r"event 1: at_s = -5 must be a number of seconds in 0\.\.2000",
    ),
    (
        "script after limit",
        lambda t: load_script(_write(t, "s.toml", "[[event]]\nat_s = 2500\nappend = [6e4, 0, 5e3]\n"), WORLD, 2000),
        r"at_s = 2500 must be .* in 0\.\.2000",
    ),
    (
        "script two actions",
        lambda t: load_script(
            _write(t, "s.toml", "[[event]]\nat_s = 5\nappend = [6e4, 0, 5e3]\nreplace_next = [6e4, 0, 5e3]\n"),
            WORLD,
            2000,
        ),
        r"give exactly one of \['append', 'replace_next', 'set_goals'\]",
    ),
    (
        "script unknown key",
        lambda t: load_script(_write(t, "s.toml", "[[event]]\nat = 5\n"), WORLD, 2000),
        r"unknown key\(s\) \['at'\]",
    ),
    (
        "script goal outside",
        lambda t: load_script(_write(t, "s.toml", "[[event]]\nat_s = 300\nappend = [6e4, 0, -50]\n"), WORLD, 2000),
        r"s\.toml event 1 append: altitude_m -50 is below the ground limit 0 m",
    ),
    (
        "script no events",
        lambda t: load_script(_write(t, "s.toml", "title = 'x'\n"), WORLD, 2000),
        r"unknown key\(s\) \['title'\]",
    ),
    (
        "unreachable in time",
        lambda t: check_reachable(StartState(), [parse_goal("190000,0,5000")], [], 600.0, 100.0),
        r"170 km of legs .* takes 283\.4 s > --max-time-s 100; raise --max-time-s \(allowed range: >= 283\.4 s\)",
    ),
]


@pytest.mark.parametrize("make, pattern", [(m, p) for _, m, p in BAD_INPUT], ids=[i for i, _, _ in BAD_INPUT])
def test_bad_input_is_one_line_naming_value_and_range(tmp_path, make, pattern):
    with pytest.raises(ConfigError) as e:
        make(tmp_path)
    msg = str(e.value)
    assert "\n" not in msg
    assert re.search(pattern, msg), msg


@pytest.mark.parametrize(
    "goal, pattern",
    [
        ("55000,abc,5000", r"E 'abc' is not a number"),
        ("55000,0,-100", r"altitude_m -100 is below the ground limit 0 m \(allowed altitude_m 0\.\.30000 m\)"),
        ("55000,99000,5000", r"east_m 99000 is above the limit 50000 m"),
    ],
)
def test_cli_refuses_bad_waypoint_before_flight(tmp_path, capsys, goal, pattern):
    rc = main(["fly", "--goal", "30000,0,5000", "--goal", goal, "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and err.startswith("uav-harness fly: error: "), err
    assert re.search(pattern, err), err
    assert not (tmp_path / "x").exists()  # refused before anything was flown or written


def test_cli_wind_flags_reach_the_env_config_and_are_validated(tmp_path, capsys):
    import argparse

    from harness.commands.fly import add_arguments, flight_disturbance

    p = argparse.ArgumentParser()
    add_arguments(p)
    calm = p.parse_args(["--goal", "30000,0,5000", "--out", "x"])
    assert flight_disturbance(calm) is None  # calm air: the default backend path
    windy = p.parse_args(
        [
            "--goal",
            "30000,0,5000",
            "--out",
            "x",
            "--wind-mps",
            "12",
            "--wind-from-deg",
            "270",
            "--turbulence",
            "light",
            "--seed",
            "3",
        ]
    )
    d = flight_disturbance(windy)
    assert (d.wind_mps, d.wind_from_deg, d.turbulence, d.seed) == (12.0, 270.0, "light", 3)
    # the same flags and defaults as evaluate's (harness.commands.wind): a speed alone blows from the west
    from harness.commands import evaluate as evaluate_cmd
    from harness.commands.wind import disturbance_from_args

    pe = argparse.ArgumentParser()
    evaluate_cmd.add_arguments(pe)
    flags = ["--wind-mps", "12", "--wind-shear-mps-per-km", "2", "--twin", "lagged"]
    f_args = p.parse_args(["--goal", "30000,0,5000", "--out", "x", *flags])
    e_args = pe.parse_args(["--policy", "shipped", "--out", "x", *flags])
    assert flight_disturbance(f_args) == disturbance_from_args(e_args)
    assert flight_disturbance(f_args).wind_from_deg == 270.0 and f_args.twin == e_args.twin == "lagged"
    rc = main(["fly", "--goal", "30000,0,5000", "--wind-mps", "200", "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "wind_mps=200.0" in err, err


def test_the_policy_cards_aircraft_is_the_default_and_a_deleted_one_is_refused_only_where_used(tmp_path, capsys):
    """evaluate and fly take the aircraft from --aircraft, else the policy card, else f16 (one rule:
    ``policies.card_setting``); a card naming an aircraft file deleted since fails naming the card, and only
    without --aircraft."""
    import shutil

    from harness.config import REPO_ROOT

    shipped = REPO_ROOT / "harness" / "data" / "policies" / "curriculum.zip"
    policy = tmp_path / "pol" / "p.zip"
    policy.parent.mkdir()
    shutil.copy(shipped, policy)
    card = json.loads(shipped.with_suffix(".card.json").read_text())
    gone = tmp_path / "my_c172p.toml"  # an aircraft file the policy was trained on, deleted since
    policy.with_suffix(".card.json").write_text(json.dumps({**card, "aircraft": str(gone)}))
    ev = ["evaluate", "--policy", str(policy), "--scenarios", "scenario1/a", "--trials", "1"]
    ev += ["--max-episode-steps", "20"]
    fl = ["fly", "--policy", str(policy), "--goal", "30000,0,5000", "--max-time-s", "30", "--quiet"]
    for argv in (ev + ["--out", str(tmp_path / "e0")], fl + ["--out", str(tmp_path / "f0")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"policy card '{policy.with_suffix('.card.json')}': " in err and "--aircraft" in err, err
        assert "Traceback" not in err and str(gone) in err, err
    assert main(ev + ["--aircraft", "f16", "--out", str(tmp_path / "e1")]) == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "e1" / "meta.json").read_text())["aircraft"] == "f16"
    assert main(fl + ["--aircraft", "f16", "--out", str(tmp_path / "f1")]) == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "f1" / "summary.json").read_text())["inputs"]["aircraft"] == "f16"
    # a card naming an aircraft that loads: fly takes it as the default, as evaluate does
    policy.with_suffix(".card.json").write_text(json.dumps({**card, "aircraft": "c172p"}))
    c172p = ["fly", "--policy", str(policy), "--goal", "8000,0,2000", "--max-time-s", "400", "--quiet"]
    assert main(c172p + ["--out", str(tmp_path / "f2")]) == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "f2" / "summary.json").read_text())["inputs"]["aircraft"] == "c172p"


def test_geodesy_round_trip_and_latlon_waypoint():
    lat, lon = local_to_geodetic(55_000.0, -12_000.0, 36.0, 125.0)
    n, e = geodetic_to_local(lat, lon, 36.0, 125.0)
    assert n == pytest.approx(55_000.0, abs=1e-6) and e == pytest.approx(-12_000.0, abs=1e-6)
    w = parse_latlon(f"{lat},{lon},5000", 36.0, 125.0)
    assert w.point == pytest.approx((55_000.0, -12_000.0, 5000.0), abs=1e-6)
    # across the antimeridian the longitude difference wraps to a short distance
    assert geodetic_to_local(0.0, -179.9, 0.0, 179.9)[1] == pytest.approx(22_264, abs=1)


def test_waypoint_files_toml_and_csv(tmp_path):
    t = load_waypoints(_write(tmp_path, "w.toml", "goals = [[55000, 0, 5000], [70000, 20000, 6000]]\n"))
    assert [w.point for w in t] == [(55000.0, 0.0, 5000.0), (70000.0, 20000.0, 6000.0)]
    lat, lon = local_to_geodetic(40_000.0, 5_000.0)
    c = load_waypoints(_write(tmp_path, "w.csv", f"name,lat_deg,lon_deg,altitude_m\na,{lat},{lon},4000\n"))
    assert c[0].point == pytest.approx((40_000.0, 5_000.0, 4000.0), abs=1e-6)
    assert c[0].source.endswith("w.csv line 2")


# ----------------------------------------------------------------------------- goals changed in flight
def test_env_goal_changes_in_flight():
    env = UAVGoalEnv(mission=[(55_000.0, 0.0, 5000.0)])
    with pytest.raises(RuntimeError, match="reset"):
        env.append_goal((70_000.0, 0.0, 5000.0))
    obs0, _ = env.reset(seed=0)
    core = env.unwrapped.core
    obs = env.unwrapped.append_goal((70_000.0, 20_000.0, 6000.0))
    assert core.n_goals[0] == 2 and core.active[0] == 0
    np.testing.assert_array_equal(obs, obs0)  # the active goal did not change
    obs = env.unwrapped.replace_next((50_000.0, 5_000.0, 5000.0))
    assert env.mission.goals_m == ((50_000.0, 5_000.0, 5000.0), (70_000.0, 20_000.0, 6000.0))
    assert not np.array_equal(obs, obs0)  # the observation shows the new active goal at once
    np.testing.assert_array_equal(obs, core.obs[0])
    before = env.mission
    for bad, pattern in [
        ((50_000.0, 0.0, -10.0), r"altitude_m -10 is below the ground limit 0 m"),
        ((50_000.0, "x", 5000.0), r"east_m = 'x' is not a finite number"),
        ((50_000.0, 0.0), r"is not three numbers"),
    ]:
        with pytest.raises(ConfigError, match=pattern):
            env.unwrapped.append_goal(bad)
    assert env.mission == before and core.n_goals[0] == 2  # a refused change leaves the mission as it was
    # fly until goal 0 is reached, then replace the rest keeping it
    from harness.pilots import ScriptedPilot

    pilot = ScriptedPilot()
    for _ in range(400):
        env.step(int(pilot.act(core)[0]))
        if core.active[0] == 1:
            break
    assert core.reached[0, 0] and core.active[0] == 1
    env.unwrapped.set_goals([(80_000.0, 10_000.0, 5000.0), (90_000.0, 0.0, 5000.0)])
    assert env.mission.goals_m[0] == (50_000.0, 5_000.0, 5000.0) and core.reached[0, 0]
    assert core.n_goals[0] == 3 and core.active[0] == 1 and not core.reached[0, 1:3].any()
    env.unwrapped.set_goals([(60_000.0, 0.0, 5000.0)], keep_reached=False)
    assert core.n_goals[0] == 1 and core.active[0] == 0 and not core.reached[0, 0]
    env.close()


# ----------------------------------------------------------------------------- progress display
def _state(t_s: float, running: int = 1) -> ProgressState:
    return ProgressState(
        t_s=t_s,
        goal=2,
        n_goals=3,
        distance_m=12_345.0,
        altitude_m=5012.0,
        airspeed_mps=251.0,
        fuel_kg=612.0,
        running=running,
        trials=1,
        successes=0,
    )


def test_progress_plain_lines_when_not_a_tty():
    out = io.StringIO()
    p = ProgressPrinter(out, tty=False, plain_every_s=60.0)
    for t in range(0, 200):
        p.update(_state(float(t)))
    p.update(_state(200.0, running=0), final=True)
    lines = out.getvalue().splitlines()
    assert len(lines) == 5 and "\r" not in out.getvalue()  # t = 0, 60, 120, 180 and the final line
    assert lines[1] == "t    60 s | goal 2/3 |   12.3 km to go | alt   5012 m |  251 m/s | fuel   612 kg"
    assert lines[-1] == "t   200 s | finished: 0/1 reached every goal"


def test_progress_single_updating_line_on_a_tty():
    out = io.StringIO()
    p = ProgressPrinter(out, tty=True, tty_interval_s=0.0)
    for t in range(3):
        p.update(_state(float(t)))
    p.note("t     2 s: goal 2/3 reached")
    text = out.getvalue()
    assert text.count("\r") == 3 and text.count("\n") == 2  # redrawn in place; the note ends the line
    assert text.endswith("goal 2/3 reached\n")


# ----------------------------------------------------------------------------- flights (shipped policy)
@pytest.fixture(scope="module")
def acceptance_flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("fly") / "x"
    assert main(["fly", *_goal_args(), "--out", str(out), "--quiet"]) == 0
    return out


def test_acceptance_mission_writes_every_output_and_reaches_every_goal(acceptance_flight):
    out = acceptance_flight
    for name in (
        "trajectory.csv",
        "goals.csv",
        "trials.csv",
        "flight.png",
        "flight.pdf",
        "flight.acmi",
        "summary.json",
    ):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] is True and s["successes"] == 1 and s["trials"] == 1
    goals = s["goals"]
    assert [(g["north_m"], g["east_m"], g["altitude_m"]) for g in goals] == [
        tuple(float(x) for x in g.split(",")) for g in ACCEPTANCE_GOALS
    ]
    times = [g["reach_time_s"] for g in goals]
    assert all(g["reached"] for g in goals) and times == sorted(times) and times[-1] == s["time_s"]
    traj = pd.read_csv(out / "trajectory.csv")
    assert list(traj.columns) == list(TRAJECTORIES_SCHEMA)  # evaluate's trajectory columns
    assert traj["t_s"].max() == s["time_s"]
    # path efficiency = flown distance / polyline start -> goals
    steps = np.diff(traj[["north_m", "east_m", "altitude_m"]].to_numpy(), axis=0)
    flown = np.linalg.norm(steps, axis=1).sum()
    pts = np.vstack(
        [
            traj[["north_m", "east_m", "altitude_m"]].to_numpy()[:1],
            [[g["north_m"], g["east_m"], g["altitude_m"]] for g in goals],
        ]
    )
    poly = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert s["path_efficiency"] == pytest.approx(flown / poly, rel=1e-9) and s["path_efficiency"] >= 1.0
    acmi = (out / "flight.acmi").read_text().splitlines()
    assert acmi[:2] == ["FileType=text/acmi/tacview", "FileVersion=2.1"]
    assert sum("Type=Navaid+Static+Waypoint" in line for line in acmi) == 4  # start + 3 goals


@pytest.fixture(scope="module")
def scripted_flight(tmp_path_factory):
    d = tmp_path_factory.mktemp("fly_script")
    script = d / "append.toml"
    script.write_text(f"[[event]]\nat_s = 300\nappend = {APPENDED}\n")
    out = d / "y"
    # the scripted pilot (250 m/s) needs ~430 s for the three goals, so the flight is still on at 300 s
    # whatever policy is shipped; the event mechanism does not depend on the policy
    argv = ["fly", *_goal_args(), "--script", str(script), "--policy", "scripted", "--trials", "2", "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    return out


def test_goal_appended_at_300_s_is_flown_reached_and_drawn(scripted_flight):
    out = scripted_flight
    s = json.loads((out / "summary.json").read_text())
    assert s["trials"] == 2 and s["successes"] == 2 and s["success"] is True
    for trial in s["per_trial"]:
        assert trial["goals"][2]["reach_time_s"] > 300.0  # the mission was still being flown when the event came
        last = trial["goals"][-1]
        assert [last["north_m"], last["east_m"], last["altitude_m"]] == APPENDED
        assert last["kind"] == "final" and last["added_at_s"] == 300.0 and last["reach_time_s"] > 300.0
        assert trial["goals"][2]["kind"] == "subgoal"  # the old final goal became a subgoal
    assert s["events"][0]["applied_to_trials"] == 2
    events = pd.read_csv(out / "events.csv")
    assert events["applied"].all() and (events["applied_at_s"] == 300.0).all()
    # drawn: the figure marks the appended goal with its times and counts the successes in the title
    from harness.reporting.flight import draw_flight

    fig = draw_flight(pd.read_csv(out / "trajectory.csv"), pd.read_csv(out / "goals.csv"))
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("2/2 reached" in t and "(added at 300 s)" in t for t in texts), texts
    assert "2/2 copies reached every goal" in fig._suptitle.get_text()
    top = fig.axes[1]
    drawn_e_km = {round(p.center[0], 3) for p in top.patches}
    assert APPENDED[1] / 1000 in drawn_e_km  # the appended goal's radius circle on the top view
    assert (out / "flight.png").stat().st_size > 0


def test_event_after_the_flight_ended_is_reported_not_applied(tmp_path):
    from harness.envs.goal_env import make_env_config
    from harness.fly import fly
    from harness.policies import make_policy

    cfg = make_env_config(max_episode_steps=400)
    ev = GoalEvent(at_s=350.0, action="append", goals=((60_000.0, 0.0, 5000.0),), source="test event")
    r = fly(make_policy("scripted"), [Waypoint(40_000.0, 0.0, 5000.0, "test")], cfg, events=[ev])
    assert r.summary["success"] and r.summary["time_s"] < 350.0
    assert r.summary["events"][0]["applied_to_trials"] == 0
    assert not r.events["applied"].any() and r.events["note"].iloc[0].startswith("flight ended at")
    assert len(r.summary["goals"]) == 1 and math.isfinite(r.summary["goals"][0]["reach_time_s"])


@pytest.mark.slow
@pytest.mark.jsbsim
def test_acceptance_mission_on_jsbsim(tmp_path):
    """The acceptance command on JSBSim (minutes: slow). By hand: add --dynamics jsbsim to the README command."""
    pytest.importorskip("jsbsim")
    out = tmp_path / "x"
    assert main(["fly", "--dynamics", "jsbsim", *_goal_args(), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] is True and all(g["reached"] for g in s["goals"])
    assert s["inputs"]["backend"] == "jsbsim"
