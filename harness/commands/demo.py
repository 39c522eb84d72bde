"""``uav-harness demo`` (``make demo``): the README's main job.

Flies the paper's test missions (``curriculum/scenarios.toml``) with the shipped policy
(when the package has one) and the scripted guidance pilot, on the point-mass backend and,
when it is available, on JSBSim, then writes the comparison report under ``reports/demo/``
(``report.pdf``, one PNG and one CSV per figure, the tidy tables under ``results/``) and the
scripted pilot's own report (its trajectories on both backends) under ``reports/demo/scripted/``.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

from harness.commands.argtypes import SEED, nonneg_int, out_dir, positive_int

#: The paper's test missions (Figures 8 and 9): scenario 1 and the redrawn scenario 2.
DEMO_SCENARIOS = ("scenario1", "scenario2")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=out_dir("report folder"), default="reports/demo", help="report folder")
    p.add_argument(
        "--trials", type=positive_int("trials per case"), default=30, help="trials per case on the point-mass backend"
    )
    p.add_argument(
        "--jsbsim-trials",
        type=nonneg_int("JSBSim trials per case"),
        default=4,
        help="trials per case on JSBSim (0 to skip)",
    )
    p.add_argument("--seed", type=SEED, default=0)


def run(args: argparse.Namespace) -> int:
    from harness.evaluate import evaluate_policy_to
    from harness.policies import shipped_policy_path
    from harness.reporting import build_report
    from harness.runfolder import refuse_foreign_folder

    t0 = time.perf_counter()
    out = Path(args.out)
    refuse_foreign_folder(out, "demo", "reports/demo")  # its report and results/ would mix into that folder's
    policies = ["scripted"]
    if shipped_policy_path().is_file():
        policies.insert(0, "shipped")
    else:
        print("no shipped policy in this checkout: flying the scripted pilot only", file=sys.stderr)
    backends = [("pointmass", args.trials)]
    if args.jsbsim_trials > 0 and importlib.util.find_spec("harness.dynamics.jsbsim_backend") is not None:
        backends.append(("jsbsim", args.jsbsim_trials))
    folders = []
    for backend, n in backends:
        for spec in policies:
            print(f"[demo] {spec} on {backend}: {n} trials per test mission", file=sys.stderr)
            folders.append(
                evaluate_policy_to(
                    out / "results" / f"{backend}-{spec}",
                    spec,
                    backend,
                    scenarios=list(DEMO_SCENARIOS),
                    trials=n,
                    seed=args.seed,
                ).out
            )
    summary = build_report(
        folders, out, title="uav-harness demo: test missions on " + " and ".join(b for b, _ in backends)
    )
    print(summary.describe())
    # the non-learning reference on its own: its trajectories on both backends (reports/demo/scripted/)
    scripted = [f for f in folders if f.name.endswith("-scripted")]
    if len(scripted) < len(folders):
        extra = build_report(scripted, out / "scripted", title="uav-harness demo: the scripted guidance pilot")
        print(f"[demo] scripted pilot alone: {extra.pdf}")
    print(f"[demo] done in {time.perf_counter() - t0:.0f} s; open {summary.pdf}")
    return 0
