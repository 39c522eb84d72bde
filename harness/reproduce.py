"""The paper's experiments end to end, printed beside its numbers (:func:`reproduce`; ``uav-harness reproduce``).

For each training seed: train the curriculum agent (``--config``, default
``curriculum/paper.toml``) and the goal-conditioned-only baseline (``--baseline-config``,
default ``curriculum/baseline.toml``, stage 1 only; ``none`` skips it); evaluate both on the
test missions (scenario 1, the redrawn scenario 2 and ``scenario2_gentle``) and on random
missions of the ``paper`` and ``hard`` presets; evaluate the curriculum agent's policy after
every curriculum step on scenario 2 (paper Figure 14); evaluate the scripted pilot on the
same missions as a non-learning row. Then print Table 1 (one row per policy label, the
paper's rows beside), Figure 14, Figure 15 and the random-mission tables (by subgoal count
and by max-turn bin, scripted pilot beside the policies), and write the report.

``--label NAME`` prefixes run folders, result folders and policy labels (``NAME:curriculum``,
``NAME:baseline``), so reproductions of several configs can share one ``--out``: the
tables and the report then show every label's rows (evaluated on the same scenario file),
each pooled over its seeds and listed per seed.

Runs resume: an interrupted ``reproduce`` picks up each training run from its last
checkpoint, finished runs are not retrained and finished evaluations (same request, same
policy file, same scenario file) are not flown again.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from harness.config import REPO_ROOT, ConfigError, data_file
from harness.runfolder import is_evaluation

if TYPE_CHECKING:
    from harness.reporting import ReportSummary

#: Fixed test missions every final policy is evaluated on.
SCENARIOS = ("scenario1", "scenario2", "scenario2_gentle")
#: Random-mission presets every final policy is evaluated on (one trial per mission).
PRESETS = ("paper", "hard")
#: Seed of the random-mission draws: the same missions for every policy, seed and label.
MISSION_SEED = 0
#: The curriculum agent's and the baseline's training configs.
DEFAULT_CONFIG = str(Path("curriculum") / "paper.toml")
DEFAULT_BASELINE_CONFIG = str(Path("curriculum") / "baseline.toml")


def random_missions_per_count(trials: int) -> int:
    """Random missions per subgoal count: 300 at >= 100 trials per case, 3 per trial below (at least 10)."""
    return 300 if trials >= 100 else max(10, 3 * trials)


def _train(config: Path, run_dir: Path, seed: int, budget: str) -> Path:
    from harness.train import Trainer, load_train_config

    final = run_dir / "final_policy.zip"
    if final.is_file():
        print(f"[reproduce] {run_dir}: already trained", file=sys.stderr)
        return final
    if (run_dir / "checkpoints" / "latest.json").is_file():
        print(f"[reproduce] {run_dir}: resuming", file=sys.stderr)
        trainer = Trainer.resume(run_dir)
    else:
        trainer = Trainer.create(load_train_config(config, seed=seed, budget=budget), run_dir)
    return trainer.run()


def _stage_names(config: Path) -> list[str]:
    from harness.train import load_train_config

    return [s.name for s in load_train_config(config).curriculum.stages]


def _scenarios_sha256() -> str:
    from harness.scenarios import default_scenarios_file

    return hashlib.sha256(default_scenarios_file().read_bytes()).hexdigest()


def _pct(x: float) -> str:
    return "  n/a" if pd.isna(x) else f"{100 * x:5.1f}"


def result_folders(results_dir: Path, scenarios_sha256: str | None = None) -> list[Path]:
    """Evaluation folders under ``results_dir`` (one level), optionally only those of one scenario file.

    A folder counts when it has ``trials.parquet`` and a ``meta.json``; with
    ``scenarios_sha256`` only folders evaluated on that scenario-file content are kept, so an
    earlier reproduction on other missions (e.g. before scenario 2 was redrawn) never mixes in.
    """
    out = []
    for f in sorted(p for p in Path(results_dir).glob("*") if p.is_dir()):
        if not is_evaluation(f):
            continue
        if scenarios_sha256 is not None:
            try:
                meta = json.loads((f / "meta.json").read_text())
            except json.JSONDecodeError:
                continue
            if (meta.get("request") or {}).get("scenarios_sha256") != scenarios_sha256:
                continue
        out.append(f)
    return out


def print_tables(folders: list[Path]) -> str:
    """Table 1 (per label, pooled and per seed), Figures 14 and 15 and the random-mission tables (text)."""
    from harness.reporting import load_results
    from harness.reporting import tables as T
    from harness.results import format_random_tables

    loaded = [load_results(f) for f in folders]
    seeds = [(r.meta or {}).get("train_seed") for r in loaded]
    trials = pd.concat([r.trials.assign(train_seed=s) for r, s in zip(loaded, seeds)], ignore_index=True)
    paper = T.load_paper_results()
    lines = []
    trials = trials[trials["backend"] == "pointmass"]
    final = trials[(trials["policy_stage"] == "final") & trials["scenario"].isin(["scenario1", "scenario2"])]
    t1 = T.table1(final, paper)
    cols = paper["table1"]["columns"]
    lines.append("Table 1: success rate (%) [Wilson 95% CI], point-mass backend, pooled over training seeds")
    lines.append(f"{'method':<38}" + "".join(f"{c:>30}" for c in cols))
    for (src, method, policy), g in t1.groupby(["source", "method", "policy"], sort=False):
        label = f"paper: {method}" if src == "paper" else f"this project: {policy}"
        cells = []
        for c in cols:
            r = g[g["column"] == c].iloc[0]
            if src == "paper":
                cells.append(f"{_pct(r.success_rate):>30}")
            else:
                cells.append(
                    f"{_pct(r.success_rate)} [{_pct(r.ci_low)},{_pct(r.ci_high)}] n={int(r.trials):<4}".rjust(30)
                )
        lines.append(f"{label:<38}" + "".join(cells))
    per_seed = []
    for seed, fin in final.groupby("train_seed", dropna=True):
        t = T.table1(fin, paper)
        for _, r in t[t["source"] == "project"].iterrows():
            per_seed.append(
                dict(policy=r.policy, seed=int(seed), column=r.column, rate=r.success_rate, trials=r.trials)
            )
    if per_seed:
        ps = pd.DataFrame(per_seed)
        lines.append("\nTable 1 per training seed: success (%)")
        lines.append(f"{'policy':<38}" + "".join(f"{c:>30}" for c in cols))
        for (policy, seed), g in sorted(
            ps.groupby(["policy", "seed"]), key=lambda kv: (T.policy_key(kv[0][0]), kv[0][1])
        ):
            cells = [
                f"{_pct(g[g['column'] == c].rate.iloc[0])} n={int(g[g['column'] == c].trials.iloc[0]):<4}".rjust(30)
                for c in cols
            ]
            lines.append(f"{f'{policy} seed {seed}':<38}" + "".join(cells))
        lines.append("\nSpread over training seeds: mean (min-max) success %")
        for policy, g in sorted(ps.groupby("policy"), key=lambda kv: T.policy_key(kv[0])):
            cells = [
                f"{100 * x.rate.mean():5.1f} ({100 * x.rate.min():.1f}-{100 * x.rate.max():.1f})".rjust(30)
                for c in cols
                for x in [g[g["column"] == c]]
            ]
            lines.append(f"{policy + f' ({g.seed.nunique()} seeds)':<38}" + "".join(cells))
    steps = T.curriculum_steps(trials[trials["policy"].map(T.policy_role) == "curriculum"])
    if len(steps):
        lines.append(
            "\nFigure 14: scenario-2 success (%) after each curriculum step (paper: 0 % for stage 1, >70 % final)"
        )
        piv = steps.pivot_table(index=["policy", "policy_stage"], columns="case", values="success_rate")
        piv = piv.loc[sorted(piv.index, key=lambda k: (T.policy_key(k[0]), T.stage_key(k[1])))]
        lines.append((100 * piv).round(1).to_string())
    reach = T.subgoal_reach(final[final["policy"].map(T.policy_role) == "curriculum"])
    if len(reach):
        lines.append(
            "\nFigure 15: curriculum agent, scenario 2, reach rate (%) per goal (paper case a: 93.3 % all subgoals)"
        )
        reach = reach.assign(rate=(100 * reach["success_rate"]).round(1))
        piv = reach.pivot_table(index=["policy", "case"], columns="goal", values="rate", sort=False)
        order = sorted(piv.columns, key=lambda g: (g == "final goal", g))
        lines.append(piv[order].to_string())
    gentle = trials[(trials["policy_stage"] == "final") & (trials["scenario"] == "scenario2_gentle")]
    if len(gentle):
        lines.append("\nscenario2_gentle (the round trips before the redraw): success (%) per case")
        g = T.rate_table(gentle, ["policy", "case"])
        piv = g.pivot_table(index="policy", columns="case", values="success_rate", sort=False)
        lines.append((100 * piv).round(1).to_string())
    rnd = trials[trials["policy_stage"] == "final"]
    text = format_random_tables(rnd)
    if text:
        sc = paper.get("subgoal_count", {})
        bounds = " / ".join(f">={b:.0f}" for b in sc.get("min_success_percent", []))
        lines.append(
            f"\n(paper, section 6.2: success {bounds} % with 1 / 2 / 3 subgoals on its own missions; "
            "compare with preset 'paper')"
        )
        lines.append(text)
    return "\n".join(lines)


@dataclass(frozen=True)
class _Eval:
    """One evaluation reproduce runs (all on the point-mass backend)."""

    name: str  #: result folder name under OUT/results
    policy: Path | str
    label: str
    stage: str
    train_seed: int | None
    scenarios: tuple[str, ...]
    presets: tuple[str, ...]


def _config_path(text: str) -> Path:
    p = data_file(text)  # curriculum/NAME: the data folder's when not here
    if not p.is_file() and (REPO_ROOT / p).is_file():
        p = REPO_ROOT / p
    if not p.is_file():
        raise ConfigError(f"config file {text!r} does not exist; pass a training TOML such as curriculum/paper.toml")
    return p


@dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` produced: the printed tables (also ``OUT/tables.txt``) and the report."""

    tables: str
    report: ReportSummary


def reproduce(
    out: str | Path,
    *,
    budget: str = "quick",
    seeds: int = 1,
    trials: int = 100,
    config: str | Path = DEFAULT_CONFIG,
    baseline_config: str | Path | None = DEFAULT_BASELINE_CONFIG,
    label: str = "",
    runs_dir: str | Path = "runs/reproduce",
) -> Reproduction:
    """Train ``seeds`` seeds of ``config`` (and of ``baseline_config`` unless None), evaluate, tabulate, report.

    Training runs go to ``runs_dir/budget/[LABEL_]curriculum_sS`` (and ``..._baseline_sS``), results
    to ``out/results/``, the tables to ``out/tables.txt`` and the report into ``out`` (module
    docstring: what is evaluated and how reruns resume). Bad inputs raise :class:`ConfigError`
    before anything trains.
    """
    from harness.evaluate import evaluate_policy_to
    from harness.reporting import build_report

    if seeds < 1 or trials < 1:
        raise ConfigError(f"--seeds {seeds} and --trials {trials} must be >= 1")
    label = label.strip()
    if label and not all(ch.isalnum() or ch in "-_." for ch in label):
        raise ConfigError(f"--label {label!r}: use letters, digits, '-', '_' or '.' (it names folders)")
    for flag, given, folder, example in (
        ("--runs-dir", runs_dir, Path(runs_dir) / budget, "runs/reproduce"),
        ("--out", out, Path(out) / "results", "reports/reproduce"),
    ):
        for q in (folder, *folder.parents):
            if q.exists() and not q.is_dir():
                where = "is" if q == Path(given) else f"cannot hold folders: {str(q)!r} is"
                raise ConfigError(
                    f"{flag} {str(given)!r} {where} an existing file, not a folder; give a folder path (created "
                    f"if missing), e.g. {flag} {example}"
                )
    config = _config_path(str(config))
    baseline = None if baseline_config is None else _config_path(str(baseline_config))
    prefix = f"{label}_" if label else ""
    role = (lambda r: f"{label}:{r}") if label else (lambda r: r)
    runs, out = Path(runs_dir) / budget, Path(out)
    res = out / "results"
    stages = _stage_names(config)
    evals: list[_Eval] = []
    run_dirs = []
    for s in range(seeds):
        if baseline is not None:
            base = _train(baseline, runs / f"{prefix}baseline_s{s}", s, budget)
            run_dirs.append(base.parent)
            evals.append(_Eval(f"{prefix}baseline_s{s}", base, role("baseline"), "final", s, SCENARIOS, PRESETS))
        cur = _train(config, runs / f"{prefix}curriculum_s{s}", s, budget)
        run_dirs.append(cur.parent)
        evals.append(_Eval(f"{prefix}curriculum_s{s}", cur, role("curriculum"), "final", s, SCENARIOS, PRESETS))
        for stage in stages[:-1]:
            pol = cur.parent / "policies" / f"{stage}.zip"
            if pol.is_file():
                evals.append(
                    _Eval(f"{prefix}curriculum_s{s}_{stage}", pol, role("curriculum"), stage, s, ("scenario2",), ())
                )
    evals.append(_Eval("scripted", "scripted", "scripted", "final", None, SCENARIOS, PRESETS))
    n_random = random_missions_per_count(trials)
    folders = []
    for ev in evals:
        folders.append(
            evaluate_policy_to(
                res / ev.name,
                str(ev.policy),
                "pointmass",
                scenarios=list(ev.scenarios),
                random_missions=list(ev.presets),
                random_n=n_random,
                random_trials=1,
                mission_seed=MISSION_SEED,
                trials=trials,
                seed=1000 * (ev.train_seed or 0),
                label=ev.label,
                policy_stage=ev.stage,
                extra_meta={"train_seed": ev.train_seed},
                reuse=True,
            ).out
        )
    # every label's folders evaluated on the same scenario file (earlier reproductions into this --out)
    shown = result_folders(res, _scenarios_sha256())
    others = [f for f in shown if f not in folders]
    if others:
        print(
            f"[reproduce] also showing {len(others)} earlier result folder(s) of {res}: "
            + ", ".join(f.name for f in others),
            file=sys.stderr,
        )
    text = print_tables(shown)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.txt").write_text(text + "\n")
    summary = build_report(
        shown,
        out,
        runs=run_dirs,
        title=f"uav-harness reproduce ({budget} budget, {seeds} seed(s), {trials} trials per case)",
    )
    return Reproduction(text, summary)
