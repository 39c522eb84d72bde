"""``uav-harness sweep``: run a grid of training runs and evaluations from one sweep file, on Ray.

    uav-harness sweep SWEEP.toml --out sweeps/NAME [--max-parallel N] [--num-cpus N] [--dry-run]
    uav-harness sweep SWEEP.toml --out sweeps/NAME --address auto          # an existing Ray cluster
    uav-harness sweep SWEEP.toml --out sweeps/NAME --address ray://HOST:10001
    uav-harness sweep status sweeps/NAME                                    # done / running / failed / pending
    uav-harness sweep merge sweeps/NAME                                     # rebuild results.parquet/csv

Rerunning the same command skips finished cells and resumes interrupted ones. The sweep file
format and output folder are described in :mod:`harness.sweep` and docs/sweeps.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from harness.commands.argtypes import out_dir, positive_int
from harness.config import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "sweep",
        metavar="SWEEP.toml|status|merge",
        help="the sweep file to run, or `status` / `merge` followed by a sweep folder",
    )
    p.add_argument("folder", nargs="?", default=None, help="sweep folder (with status / merge)")
    p.add_argument(
        "--out",
        type=out_dir("sweep folder"),
        default=None,
        help="sweep folder to write (default: sweeps/<name from the file>)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="Ray cluster to use: `auto` (this machine's running cluster), ray://HOST:PORT (a Ray client, "
        "e.g. ray://head:10001) or HOST:PORT (the head's GCS, e.g. 10.0.0.5:6379); default: start an embedded "
        "local Ray instance",
    )
    p.add_argument(
        "--num-cpus",
        type=positive_int("CPUs of the embedded Ray instance"),
        default=None,
        help="CPUs of the embedded Ray instance (default: all)",
    )
    p.add_argument(
        "--max-parallel",
        type=positive_int("Ray tasks at once"),
        default=None,
        help="at most this many Ray tasks at once",
    )
    p.add_argument("--no-retry-failed", action="store_true", help="leave failed cells failed instead of retrying")
    p.add_argument("--dry-run", action="store_true", help="print the cells and their states; run nothing")
    p.add_argument(
        "--budget",
        default=None,
        help="replace the file's budget (a name or factor, e.g. 0.001 for a smoke test of a big study)",
    )
    p.add_argument(
        "--trials",
        type=positive_int("trials per case"),
        default=None,
        help="replace every evaluation's trials per case",
    )
    p.add_argument(
        "--random-n",
        type=positive_int("random missions per subgoal count"),
        default=None,
        help="replace every evaluation's random missions per count",
    )


def run(args: argparse.Namespace) -> int:
    from harness import sweep as S

    if args.sweep in ("status", "merge"):
        if not args.folder:
            raise ConfigError(f"`uav-harness sweep {args.sweep}` needs the sweep folder, e.g. sweeps/NAME")
        if args.sweep == "status":
            print(S.format_status(S.sweep_status(args.folder)))
        else:
            res, eps = S.merge_results(args.folder)
            print(
                f"merged {len(res)} result rows and {len(eps)} episodes into {Path(args.folder)}/results.parquet, "
                f"results.csv, episodes.parquet"
            )
        return 0
    if args.folder:
        raise ConfigError(f"unexpected argument {args.folder!r}; give the output folder with --out")
    if args.address is not None:  # a bad or unreachable address fails before the sweep file is read
        S.check_ray_address(args.address)
        if not args.dry_run:
            S.probe_ray_address(args.address)
    spec = S.load_sweep(args.sweep)
    if args.budget is not None or args.trials is not None or args.random_n is not None:
        spec = S.scaled_sweep(spec, args.budget, args.trials, args.random_n)
    out = Path(args.out or Path("sweeps") / spec.name)
    if args.dry_run:
        print(S.plan_sweep(spec, out).describe())
        return 0
    if args.num_cpus is not None and args.address:
        raise ConfigError(
            "--num-cpus sizes the embedded Ray instance; drop it with --address (the cluster has its own)"
        )
    res = S.run_sweep(
        spec,
        out,
        address=args.address,
        num_cpus=args.num_cpus,
        max_parallel=args.max_parallel,
        retry_failed=not args.no_retry_failed,
    )
    status = S.sweep_status(out)
    print(S.format_status(status))
    print(f"results: {out}/results.parquet ({len(res)} rows), {out}/results.csv")
    return 1 if (status["state"] == "failed").any() else 0
