"""``uav-harness missions``: show what the agent trains and is tested on (legs, signed turns, altitudes).

    uav-harness missions                                   # every case of curriculum/scenarios.toml
    uav-harness missions --scenarios-file FILE.toml --json
    uav-harness missions --config curriculum/paper.toml --stage stage2_step3 --n 1000 --seed 0 --json
    uav-harness missions --preset hard --n 200 --seed 0 --plot hard.png

One line per mission (goal count, start turn, signed turns at the subgoals with right
positive, max turn, leg lengths, altitude range, final goal's distance to the start); with
``--json`` one JSON object instead (``n_missions``, ``left_first_turn_fraction``,
``reversal_fraction``, ``max_turn_deg`` quantiles, and for a scenarios file the ``cases``).
Definitions: :mod:`harness.missiongeom`; sources: :mod:`harness.missionsets`.
"""

from __future__ import annotations

import argparse
import json
import sys

from harness.commands.argtypes import SEED, nonneg_int, out_file, positive_int
from harness.config import ConfigError, data_file

#: training config of ``--stage`` without ``--config`` (:func:`harness.config.data_file` finds it from any folder)
DEFAULT_CONFIG = "curriculum/paper.toml"
#: ``--n`` and ``--seed`` when not given (None there: the flag was not given, so it can be refused when unused)
DEFAULT_N, DEFAULT_SEED = 100, 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenarios-file",
        default=None,
        help="scenarios TOML to show (default curriculum/scenarios.toml, when neither --stage nor --preset)",
    )
    p.add_argument(
        "--config",
        default=None,
        help=f"training config --stage draws from (default {DEFAULT_CONFIG}, the package's when not in this "
        "folder); only with --stage",
    )
    p.add_argument("--stage", default=None, help="curriculum stage to sample missions from (e.g. stage2_step3)")
    p.add_argument("--preset", default=None, help="random-mission preset of curriculum/random_missions.toml")
    p.add_argument(
        "--subgoals",
        type=nonneg_int("a subgoal count"),
        nargs="*",
        default=None,
        help="subgoal counts of --preset (default: the preset's); only with --preset",
    )
    p.add_argument(
        "--n",
        type=positive_int("missions to draw"),
        default=None,
        help=f"missions to draw (--stage), or per subgoal count (--preset); default {DEFAULT_N}",
    )
    p.add_argument(
        "--seed",
        type=SEED,
        default=None,
        help=f"seed of the draws of --stage or --preset (--preset: as evaluate --seed); default {DEFAULT_SEED}",
    )
    p.add_argument(
        "--plot",
        type=out_file("the image file", "missions.png"),
        default=None,
        metavar="FILE.png",
        help="draw the missions from above into FILE.png",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument(
        "--max-rows", type=nonneg_int("table lines"), default=50, help="most table lines printed (the JSON covers all)"
    )


def run(args: argparse.Namespace) -> int:
    from harness import missionsets as M
    from harness.envs.goal_env import make_env_config

    if args.stage and args.preset:
        raise ConfigError(
            "--stage and --preset both given; choose one source of missions (or neither for the scenarios file)"
        )
    if (args.stage or args.preset) and args.scenarios_file:
        raise ConfigError("--scenarios-file cannot be combined with --stage or --preset; choose one source")
    if args.config and not args.stage:  # it would be ignored: only a stage's missions come from a training config
        from harness.train import load_train_config

        names = [s.name for s in load_train_config(data_file(args.config)).curriculum.stages]
        raise ConfigError(
            f"--config {args.config!r} only chooses the training config --stage draws from; add --stage NAME, "
            f"NAME one of {names} (or drop --config)"
        )
    subgoals = None if args.subgoals is None else " ".join(map(str, args.subgoals))
    given = [
        f"{flag} {v}".strip()
        for flag, v in (("--n", args.n), ("--seed", args.seed), ("--subgoals", subgoals))
        if v is not None
    ]
    if given and not (args.stage or args.preset):  # they would be ignored: the scenarios file is shown as drawn
        raise ConfigError(
            f"{' '.join(given)}: {'this flag sets' if len(given) == 1 else 'these flags set'} how missions are drawn, "
            f"and none is drawn; add --stage NAME (missions of a training stage) or --preset NAME (random missions of "
            f"curriculum/random_missions.toml), or drop {'it' if len(given) == 1 else 'them'}"
        )
    if subgoals is not None and args.stage:  # a stage's goal counts come from its config
        raise ConfigError(
            f"--subgoals {subgoals} sets the subgoal counts of --preset, and --stage draws its stage's own goal "
            f"counts (n_goals in the config); drop --subgoals, or use --preset NAME instead of --stage"
        )
    n = DEFAULT_N if args.n is None else args.n
    seed = DEFAULT_SEED if args.seed is None else args.seed
    if args.plot and args.plot.suffix:  # checked before drawing: matplotlib would refuse it only at the end
        from matplotlib.backend_bases import FigureCanvasBase

        formats = sorted(FigureCanvasBase.get_supported_filetypes())
        fmt = args.plot.suffix[1:].lower()
        if fmt not in formats:
            raise ConfigError(
                f"--plot {str(args.plot)!r}: image format {fmt!r} is not supported; end the file name in one of "
                f"{['.' + f for f in formats]}, e.g. missions.png"
            )
    env = make_env_config()
    start, world = env.start, env.world
    if args.stage:
        config = args.config or DEFAULT_CONFIG
        missions, start = M.stage_missions(config, args.stage, n, seed)
        title = f"{config} stage {args.stage}: {n} missions (seed {seed})"
    elif args.preset:
        missions = M.preset_missions(args.preset, n, seed, args.subgoals)
        title = f"random preset {args.preset!r}: {n} missions per subgoal count (seed {seed})"
    else:
        missions = M.scenario_missions(args.scenarios_file)
        title = f"test missions of {args.scenarios_file or 'curriculum/scenarios.toml'}"
    table = M.geometry_table(missions, start)
    out = M.summary(table, with_cases=not (args.stage or args.preset))
    out = {"source": title, **out}
    if args.plot:
        from harness.reporting.missions import save_missions_plot

        turns = dict(zip(table["mission"], table["_turns_exact"]))
        path = save_missions_plot(
            args.plot,
            M.goals_table(missions, start),
            turns,
            title,
            world_km=(world.north_min_m / 1e3, world.north_max_m / 1e3, world.east_min_m / 1e3, world.east_max_m / 1e3),
        )
        print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(title)
    shown = table.head(args.max_rows)
    print(M.format_table(shown))
    if len(table) > len(shown):
        print(f"... {len(table) - len(shown)} more missions (--max-rows, or --json for all)")
    frac = out["left_first_turn_fraction"]
    rev = out["reversal_fraction"]
    q = out["max_turn_deg"]
    print(
        f"{out['n_missions']} missions; first subgoal turn left: "
        f"{'n/a' if frac is None else f'{100 * frac:.1f} %'}; turns change sign: "
        f"{'n/a' if rev is None else f'{100 * rev:.1f} %'} (of {out['missions_with_two_turns']} with 2+ turns); "
        f"max turn p10/p50/p90: {q['p10']:.0f} / {q['p50']:.0f} / {q['p90']:.0f} deg"
    )
    return 0
