"""``uav-harness fly``: fly your own waypoints with any policy on either backend.

Orchestration only: parse the waypoints and the timed-event script (:mod:`harness.fly`),
fly (:func:`harness.fly.fly`), write the tables and the summary, draw the figure
(:func:`harness.reporting.flight.draw_flight`) and export the ACMI file
(:func:`harness.acmi.export_acmi`). Outputs in ``--out DIR``:

* ``trajectory.csv``: evaluate's trajectory columns, one row per copy and step;
* ``goals.csv``: one row per copy and goal with ``reach_time_s``, ``added_at_s``, ``removed_at_s``;
* ``trials.csv``: evaluate's trial columns (``path_efficiency`` among them);
* ``events.csv`` (with ``--script``): each event per copy, applied when (or why not);
* ``flight.png`` and ``flight.pdf``: 3D, top and side views, goals with reach times;
* ``flight.acmi``: Tacview replay (same reference point as ``--ref-lat/--ref-lon``);
* ``summary.json``: ``success``, ``termination_reason``, per-goal reach times, ``path_efficiency``
  and the inputs (see :func:`harness.fly.summarize_flight`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from harness.acmi import DEFAULT_REFERENCE_LAT_DEG, DEFAULT_REFERENCE_LON_DEG
from harness.commands.argtypes import SEED, case_name, integer, number, out_dir
from harness.commands.wind import add_disturbance_arguments, disturbance_from_args
from harness.config import ConfigError

EXAMPLE = "uav-harness fly --goal 55000,0,5000 --goal 70000,20000,6000 --goal 26000,8000,5000 --out flights/x"


class _WaypointAction(argparse.Action):
    """Collect ``--goal`` and ``--latlon`` values in the order given, tagged by kind."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, self.dest, None) or [])
        items.append((self.const, values))
        setattr(namespace, self.dest, items)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.epilog = f"example: {EXAMPLE}"
    g = p.add_argument_group("waypoints (flown in the order given; at least one)")
    g.add_argument(
        "--goal",
        dest="waypoints",
        action=_WaypointAction,
        const="goal",
        metavar="N,E,ALT",
        help="a goal in metres: north, east, altitude above sea level (env frame; repeat for more)",
    )
    g.add_argument(
        "--latlon",
        dest="waypoints",
        action=_WaypointAction,
        const="latlon",
        metavar="LAT,LON,ALT",
        help="a goal as latitude, longitude (degrees) and altitude (m) about --ref-lat/--ref-lon",
    )
    g.add_argument(
        "--waypoints",
        dest="waypoints_file",
        metavar="FILE",
        help="goals from a .toml (goals = [[N, E, ALT], ...]) or .csv file (header north_m,east_m,"
        "altitude_m or lat_deg,lon_deg,altitude_m); flown before --goal/--latlon",
    )
    g.add_argument(
        "--ref-lat",
        type=number("the reference latitude in degrees (-85..85)"),
        default=DEFAULT_REFERENCE_LAT_DEG,
        help=f"latitude (deg) of the env frame's origin for --latlon and the ACMI file "
        f"(default {DEFAULT_REFERENCE_LAT_DEG}, allowed -85..85)",
    )
    g.add_argument(
        "--ref-lon",
        type=number("the reference longitude in degrees (-180..180)"),
        default=DEFAULT_REFERENCE_LON_DEG,
        help=f"longitude (deg) of the origin (default {DEFAULT_REFERENCE_LON_DEG}, allowed -180..180)",
    )
    p.add_argument(
        "--script",
        metavar="FILE.toml",
        help="timed goal changes: [[event]] at_s = 300, append = [N, E, ALT] (or replace_next = "
        "[N, E, ALT], set_goals = [[N, E, ALT], ...])",
    )
    p.add_argument("--policy", default="shipped", help="'shipped' (default), 'scripted', or a policy file (.zip)")
    p.add_argument("--deterministic", action="store_true", help="greedy actions instead of sampling")
    p.add_argument("--dynamics", default="pointmass", choices=["pointmass", "jsbsim"], help="flight model")
    p.add_argument(
        "--aircraft",
        default=None,
        help="aircraft name in aircraft/ or .toml file (default: the policy card's, else f16)",
    )
    p.add_argument("--seed", type=SEED, default=0, help="seed of copy 0; copy t uses seed + t")
    p.add_argument(
        "--trials",
        type=integer("the number of copies (>= 1)"),
        default=1,
        help="seeded copies flown together (starts perturbed like evaluation trials)",
    )
    p.add_argument(
        "--workers",
        type=integer("the number of JSBSim workers (>= 1)"),
        default=2,
        help="JSBSim worker processes for several copies",
    )
    p.add_argument(
        "--max-time-s",
        type=number("the time limit in seconds (> 0)"),
        default=2000.0,
        help="sim-time limit of the flight (s)",
    )
    p.add_argument("--obs-mode", default=None, help="observation mode (default: the policy card's, else full)")
    p.add_argument(
        "--name",
        type=case_name("the mission name", "my_mission"),
        default="mission",
        help="mission name in the tables, figure and ACMI file (not empty, no '/')",
    )
    p.add_argument("--quiet", action="store_true", help="no live progress")
    p.add_argument("--out", type=out_dir(), required=True, metavar="DIR", help="output folder")
    w = p.add_argument_group("wind and turbulence (harness.disturbance; default calm air, the paper's setting)")
    add_disturbance_arguments(w, turbulence_seed="copy t's gusts come from --seed + t")


def collect_waypoints(args: argparse.Namespace) -> list:
    """The waypoints of the command line: the file's first, then --goal/--latlon in order."""
    from harness.fly import check_reference, load_waypoints, parse_goal, parse_latlon

    check_reference(args.ref_lat, args.ref_lon)
    out = load_waypoints(args.waypoints_file, args.ref_lat, args.ref_lon) if args.waypoints_file else []
    for kind, text in args.waypoints or []:
        out.append(parse_goal(text) if kind == "goal" else parse_latlon(text, args.ref_lat, args.ref_lon))
    return out


def flight_disturbance(args: argparse.Namespace):
    """The wind flags' :class:`~harness.disturbance.Disturbance` seeded by ``--seed``, or None for calm air
    (the default backend path)."""
    d = disturbance_from_args(args, seed=args.seed)
    return d if d.active else None


def run(args: argparse.Namespace) -> int:
    from harness.envs.goal_env import make_env_config
    from harness.fly import ProgressPrinter, check_waypoints, flight_config, fly, load_script
    from harness.policies import card_setting, make_policy
    from harness.runfolder import refuse_foreign_folder

    t0 = time.perf_counter()
    if args.trials < 1:
        raise ConfigError(f"--trials {args.trials} must be an integer >= 1")
    if args.workers < 1:
        raise ConfigError(f"--workers {args.workers} must be an integer >= 1")
    refuse_foreign_folder(args.out, "fly", "flights/x")  # before flying: its files would mix into that folder's
    waypoints = collect_waypoints(args)
    from harness.missionscale import scale_env_config  # another airframe's own start and world box ([missions])

    policy = make_policy(args.policy, deterministic=args.deterministic)  # its card may name the aircraft
    aircraft = card_setting(policy, "aircraft", args.aircraft, "f16")
    base = scale_env_config(
        make_env_config(dynamics=args.dynamics, aircraft=aircraft, disturbance=flight_disturbance(args), twin=args.twin)
    )
    check_waypoints(waypoints, base.world)  # before starting JSBSim
    events = load_script(args.script, base.world, args.max_time_s) if args.script else []
    obs_mode = card_setting(policy, "obs_mode", args.obs_mode, "full")
    options = {"n_workers": max(1, min(args.workers, args.trials))} if args.dynamics == "jsbsim" else {}
    cfg = flight_config(make_env_config(base, obs_mode=obs_mode, backend_options=options), args.max_time_s)
    progress = None if args.quiet else ProgressPrinter(sys.stderr)
    result = fly(
        policy,
        waypoints,
        cfg,
        trials=args.trials,
        seed=args.seed,
        events=events,
        name=args.name,
        progress=progress,
        max_time_s=args.max_time_s,
    )
    out = Path(args.out)
    written = write_flight(result, out, args, cfg, policy, time.perf_counter() - t0)
    s = result.summary
    reached = sum(g["reached"] for g in s["goals"] if g["kind"] != "removed")
    n_goals = sum(1 for g in s["goals"] if g["kind"] != "removed")
    print(
        f"{'success' if s['success'] else 'FAILED'}: {s['successes']}/{s['trials']} copies reached every goal; "
        f"copy 0: {reached}/{n_goals} goals, {s['termination_reason']} at {s['time_s']:.0f} s, "
        f"path efficiency {s['path_efficiency']:.3f}"
    )
    print(f"wrote {out}/ ({', '.join(p.name for p in written)})")
    return 0


def write_flight(result, out: Path, args: argparse.Namespace, cfg, policy, wall_s: float) -> list[Path]:
    """Write every output file of the flight into ``out`` (each atomically); return their paths."""
    from harness.acmi import export_acmi
    from harness.atomic import atomic_path
    from harness.provenance import command_line, provenance
    from harness.reporting.flight import draw_flight

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def write(name: str, writer) -> None:
        path = out / name
        with atomic_path(path) as tmp:
            writer(tmp)
        written.append(path)

    write("trajectory.csv", lambda p: result.trajectories.to_csv(p, index=False))
    write("goals.csv", lambda p: result.goals.to_csv(p, index=False))
    write("trials.csv", lambda p: result.trials.to_csv(p, index=False))
    if len(result.events):
        write("events.csv", lambda p: result.events.to_csv(p, index=False))
    fig = draw_flight(result.trajectories, result.goals)
    write("flight.png", lambda p: fig.savefig(p, format="png", dpi=130))
    write("flight.pdf", lambda p: fig.savefig(p, format="pdf"))
    goals = result.goals
    acmi_goals = goals[(goals["trial"] == 0) & (goals["kind"] != "removed")]
    export_acmi(
        result.trajectories,
        out / "flight.acmi",
        acmi_goals,
        reference_lat_deg=args.ref_lat,
        reference_lon_deg=args.ref_lon,
        title=f"uav-harness fly: {args.name}",
    )
    written.append(out / "flight.acmi")
    meta = {
        "command": command_line(),
        "policy": policy.name,
        "policy_card": getattr(policy, "card", None),
        "backend": cfg.dynamics,
        "aircraft": cfg.aircraft,
        "obs_mode": cfg.obs_mode,
        "seed": args.seed,
        "max_time_s": cfg.max_episode_steps * cfg.agent_dt_s,
        "reference_lat_deg": args.ref_lat,
        "reference_lon_deg": args.ref_lon,
        "script": args.script,
        "wall_s": wall_s,
        **provenance(),
        "disturbance": cfg.disturbance.columns(),
        "twin": cfg.twin,
    }
    summary = dict(result.summary, inputs=meta, files=[p.name for p in written] + ["summary.json"])
    write("summary.json", lambda p: p.write_text(json.dumps(summary, indent=2, default=str) + "\n"))
    return written
