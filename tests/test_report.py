"""The report builds from the committed fixture tables and its CSVs hold the plotted numbers.

Every expected number is recomputed here from the fixture trials with plain pandas, not
with harness.reporting.tables, so a wrong aggregation in the report cannot hide.
"""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from harness.commands.report import add_arguments as add_report_arguments
from harness.commands.report import run as run_report
from harness.reasons import SUBGOAL_MISSED, normalize_label
from harness.reporting import SchemaError, build_report
from harness.stats import newcombe_interval, wilson_interval
from tests.import_scan import imported_modules

FIX = Path(__file__).parent / "fixtures"
PM, JSB, RUN = FIX / "results_pointmass", FIX / "results_jsbsim", FIX / "run_curriculum"
DPI = 60  # small PNGs keep the suite fast; the report's default is 150


def page_px(dpi: int) -> tuple[int, int]:
    """Pixel size (rows, columns) of an A4-landscape page rendered at ``dpi``."""
    return int(8.27 * dpi), int(11.69 * dpi)


def pdf_page_count(path: Path) -> int:
    """Count page objects (``/Type /Page``, not ``/Pages``) in an uncompressed-object PDF."""
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", path.read_bytes()))


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("report_full")
    summary = build_report([PM, JSB], out, runs=[RUN], title="fixture report", dpi=DPI)
    return summary, out


@pytest.fixture(scope="module")
def trials() -> pd.DataFrame:
    t = pd.concat([pd.read_parquet(PM / "trials.parquet"), pd.read_parquet(JSB / "trials.parquet")])
    return t.reset_index(drop=True)


@pytest.fixture(scope="module")
def final(trials) -> pd.DataFrame:
    return trials[trials["policy_stage"] == "final"]


def read(out: Path, name: str) -> pd.DataFrame:
    return pd.read_csv(out / f"{name}.csv", keep_default_na=False, na_values=[""])


def rates(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    g = df.groupby(by)["success"]
    r = pd.DataFrame({"successes": g.sum(), "trials": g.size()}).reset_index()
    r["success_rate"] = r["successes"] / r["trials"]
    r["ci_low"], r["ci_high"] = wilson_interval(r["successes"].to_numpy(), r["trials"].to_numpy())
    return r


def assert_same(got: pd.DataFrame, want: pd.DataFrame, keys: list[str], values: list[str]) -> None:
    got = got.sort_values(keys).reset_index(drop=True)
    want = want.sort_values(keys).reset_index(drop=True)
    assert len(got) == len(want), (len(got), len(want))
    for k in keys:
        assert list(got[k].astype(str)) == list(want[k].astype(str)), k
    for v in values:
        np.testing.assert_allclose(got[v].astype(float), want[v].astype(float), atol=1e-12, err_msg=v)


# ----------------------------------------------------------------------------- full report
def test_pdf_has_one_page_per_figure(full):
    summary, out = full
    # title, Table 1, success by case, transfer gap, subgoal reach, subgoal count,
    # curriculum steps, 1 learning curve, 7 trajectory cases (scenario1 a-c, scenario2 a-d),
    # failure reasons
    assert summary.pages == 16 == len(summary.figures)
    assert pdf_page_count(out / "report.pdf") == 16
    assert summary.missing == []
    assert not [f for f in out.iterdir() if f.name.startswith(".") or f.suffix == ".tmp"]


def test_every_png_is_a_nonempty_page_image(full):
    summary, out = full
    manifest = pd.read_csv(out / "figures.csv", keep_default_na=False)
    assert list(manifest["name"]) == [r.name for r in summary.figures]
    for name in manifest["png"]:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
        img = matplotlib.image.imread(out / name)
        assert img.shape[:2] == page_px(DPI), (name, img.shape)
        assert img[..., :3].std() > 0.02, f"{name} looks blank"
    assert all(manifest["csv"] != "") and all(manifest["missing"] == "")


def test_table1_csv(full, final):
    _, out = full
    got = read(out, "01_table1")
    paper = got[got["source"] == "paper"]
    assert list(paper["success_rate"]) == [0.80, 0.0, 0.0, 0.95, 0.92, 0.77]
    groups = {
        "Simple tasks": ("scenario1", ["a", "b", "c"]),
        "Complex tasks (Case 1 & 2)": ("scenario2", ["a", "b"]),
        "Round trip (Case 3 & 4)": ("scenario2", ["c", "d"]),
    }
    rows = []
    for col, (scen, cases) in groups.items():
        sel = final[(final["scenario"] == scen) & final["case"].isin(cases)]
        r = rates(sel, ["policy", "backend"])
        rows.append(r.assign(column=col))
    want = pd.concat(rows)
    proj = got[got["source"] == "project"]
    assert_same(
        proj, want, ["policy", "backend", "column"], ["successes", "trials", "success_rate", "ci_low", "ci_high"]
    )
    cur = proj[proj["policy"] == "curriculum"]
    assert set(cur["method"]) == {"Our Method"} and list(cur["paper_success_rate"][:3]) == [0.95, 0.92, 0.77]
    assert set(proj.loc[proj["policy"] == "baseline", "method"]) == {"Goal-Conditioned Only"}


def test_success_by_case_csv(full, final):
    _, out = full
    want = rates(final, ["policy", "policy_stage", "scenario", "case", "backend"])
    assert_same(
        read(out, "02_success_by_case"),
        want,
        ["policy", "policy_stage", "scenario", "case", "backend"],
        ["successes", "trials", "success_rate", "ci_low", "ci_high"],
    )


def test_random_preset_missions_pool_per_subgoal_count():
    # a preset names one case per mission (n2_000, ...): the per-case table pools them per count
    from harness.reporting.tables import success_by_case

    final = pd.DataFrame(
        {
            "policy": "p",
            "policy_stage": "final",
            "scenario": ["random_hard"] * 3 + ["scenario2"],
            "case": ["n2_000", "n2_001", "n3_000", "c"],
            "n_subgoals": [2, 2, 3, 3],
            "backend": "pointmass",
            "success": [True, False, True, True],
        }
    )
    got = success_by_case(final).set_index(["scenario", "case"])
    assert got.loc[("random_hard", "2 subgoals"), "trials"] == 2
    assert got.loc[("random_hard", "2 subgoals"), "successes"] == 1
    assert got.loc[("random_hard", "3 subgoals"), "trials"] == 1
    assert got.loc[("scenario2", "c"), "trials"] == 1 and len(got) == 3


def test_transfer_gap_csv(full, final):
    _, out = full
    r = rates(final, ["policy", "scenario", "case", "backend"]).set_index(["policy", "scenario", "case", "backend"])
    got = read(out, "03_transfer_gap")
    assert len(got) == len(r) // 2
    for _, row in got.iterrows():
        js = r.loc[(row["policy"], row["scenario"], row["case"], "jsbsim")]
        pm = r.loc[(row["policy"], row["scenario"], row["case"], "pointmass")]
        d, lo, hi = newcombe_interval(js["successes"], js["trials"], pm["successes"], pm["trials"])
        assert row["gap"] == pytest.approx(js["success_rate"] - pm["success_rate"])
        assert (row["gap_low"], row["gap_high"]) == pytest.approx((lo, hi))


def test_subgoal_reach_csv(full, final):
    _, out = full
    got = read(out, "04_subgoal_reach")
    s2 = final[final["scenario"] == "scenario2"]
    rows = []
    for (p, b, c), g in s2.groupby(["policy", "backend", "case"]):
        n = g["reached_mask"].str.len().iloc[0]
        for k in range(n):
            rows.append(
                dict(
                    policy=p,
                    backend=b,
                    case=c,
                    goal_index=k,
                    goal="final goal" if k == n - 1 else f"subgoal {k + 1}",
                    successes=int((g["reached_mask"].str[k] == "1").sum()),
                    trials=len(g),
                )
            )
    want = pd.DataFrame(rows)
    want["success_rate"] = want["successes"] / want["trials"]
    assert_same(got, want, ["policy", "backend", "case", "goal_index", "goal"], ["successes", "trials", "success_rate"])


def test_subgoal_count_csv(full, final):
    _, out = full
    want = rates(final, ["policy", "backend", "n_subgoals"])
    got = read(out, "05_subgoal_count")
    assert_same(got, want, ["policy", "backend", "n_subgoals"], ["successes", "trials", "success_rate", "ci_low"])
    bound = got.groupby("n_subgoals")["paper_min_success_rate"].first()
    assert list(bound[[1, 2, 3]]) == [0.95, 0.90, 0.75] and np.isnan(bound[4])


def test_curriculum_steps_csv(full, trials):
    _, out = full
    s2 = trials[(trials["scenario"] == "scenario2") & (trials["policy"] == "curriculum")]
    want = rates(s2, ["policy", "policy_stage", "case", "backend"])
    got = read(out, "06_curriculum_steps")
    assert set(got["policy_stage"]) == {"stage1", "stage2_step1", "stage2_step2", "final"}
    assert_same(got, want, ["policy", "policy_stage", "case", "backend"], ["successes", "trials", "success_rate"])


def test_learning_curve_csv(full):
    _, out = full
    ep = pd.read_csv(RUN / "episodes.csv")
    got = read(out, "07_learning_curve_run_curriculum")
    assert len(got) == len(ep) and (got["window_episodes"] == 10).all()  # 400 episodes // 50 -> 10
    want_success = ep.groupby("stage_index")["success"].transform(
        lambda s: s.astype(float).rolling(10, min_periods=1).mean()
    )
    want_return = ep.groupby("stage_index")["return"].transform(lambda s: s.rolling(10, min_periods=1).mean())
    np.testing.assert_allclose(got["success_rate_rolling"], want_success)
    np.testing.assert_allclose(got["return_rolling"], want_return)
    np.testing.assert_allclose(
        got["goals_fraction_rolling"],
        ep.groupby("stage_index")
        .apply(lambda g: (g["subgoals_reached"] / g["n_goals"]).rolling(10, min_periods=1).mean(), include_groups=False)
        .to_numpy(),
    )


def test_trajectory_csvs_are_fixture_points(full, final):
    _, out = full
    traj = pd.concat([pd.read_parquet(PM / "trajectories.parquet"), pd.read_parquet(JSB / "trajectories.parquet")])
    key = ["scenario", "case", "backend", "policy", "policy_stage", "seed", "trial", "t_s"]
    for scen, cases in (("scenario1", "abc"), ("scenario2", "abcd")):
        for case in cases:
            got = read(out, f"08_trajectories_{scen}_{case}")
            m = got.merge(traj, on=key, suffixes=("", "_fix"), how="left")
            for c in ("north_m", "east_m", "altitude_m"):
                np.testing.assert_allclose(m[c], m[f"{c}_fix"])
            # The success outcome per trial and backend is the fixture's.
            o = got.drop_duplicates(key[:-1]).merge(final, on=key[:-1], suffixes=("", "_t"))
            assert (o["success"] == o["success_t"]).all()
            cell = final[(final["scenario"] == scen) & (final["case"] == case)]
            assert "success" in set(got["role"])
            assert ("failure" in set(got["role"])) == (~cell["success"]).any()
            for role, g in got.groupby("role"):
                assert g["backend"].nunique() == 2, "the same mission is drawn on both backends"
                assert g[["policy", "seed", "trial"]].drop_duplicates().shape[0] == 1


def test_failure_reasons_csv(full, final):
    _, out = full
    fail = final[~final["success"]].copy()
    # the fixtures carry the labels of before the reasons were unified: the loader maps them
    fail["reason"] = fail["termination_reason"].map(normalize_label).replace({"success": SUBGOAL_MISSED})
    want = fail.groupby(["policy", "backend", "reason"]).size().rename("count").reset_index()
    totals = final.groupby(["policy", "backend"]).size()
    want["fraction"] = [c / totals[(p, b)] for p, b, c in zip(want["policy"], want["backend"], want["count"])]
    assert_same(read(out, "09_failure_reasons"), want, ["policy", "backend", "reason"], ["count", "fraction"])


def test_failure_reasons_name_the_divergence_where_the_trials_record_it():
    from harness.reporting.tables import failure_reasons

    rows = [("diverged", "overload"), ("diverged", "overload"), ("diverged", ""), ("ground", "ground"), ("success", "")]
    final = pd.DataFrame(
        [
            {"policy": "p", "policy_stage": "final", "backend": "jsbsim", "success": False, "termination_reason": r}
            | {"termination_detail": d}
            for r, d in rows
        ]
        + [
            {
                "policy": "p",
                "policy_stage": "final",
                "backend": "jsbsim",
                "success": True,
                "termination_reason": "success",
            }
        ]
    )
    got = failure_reasons(final).set_index("reason")["count"].to_dict()
    assert got == {"diverged (overload)": 2, "diverged": 1, "ground": 1, SUBGOAL_MISSED: 1}
    older = failure_reasons(final.drop(columns="termination_detail")).set_index("reason")["count"].to_dict()
    assert older == {"diverged": 3, "ground": 1, SUBGOAL_MISSED: 1}


def test_failure_reason_panels_wrap_three_a_row():
    """Seven policies side by side squeezed their reason labels into each other: 3 a row, 3 rows."""
    from harness.reporting.figures import FAILURE_PANELS_PER_ROW, draw_failure_reasons

    rows = [
        {"policy": f"p{k}", "policy_stage": "final", "backend": "pointmass", "reason": "diverged", "count": k + 1}
        for k in range(7)
    ]
    df = pd.DataFrame(rows).assign(fraction=0.01)
    fig = draw_failure_reasons(df)
    shown = [ax for ax in fig.axes if ax.get_visible() and ax.get_title(loc="left")]
    assert len(shown) == 7
    tops = sorted({round(ax.get_position().y0, 3) for ax in shown})
    lefts = sorted({round(ax.get_position().x0, 3) for ax in shown})
    assert FAILURE_PANELS_PER_ROW == 3 and len(tops) == 3 and len(lefts) == 3


def test_table1_policy_labels_fit_their_cells():
    """The label of polish_economy_15-s1:curriculum (final) ran past both edges of the table's first column."""
    from harness.reporting.figures import draw_table1

    rows = [
        dict(
            source="project",
            method="Our Method",
            policy=name,
            policy_stage="final",
            backend="pointmass",
            column=col,
            success_rate=1.0,
            ci_low=0.96,
            ci_high=1.0,
            successes=100,
            trials=100,
        )
        for name in ("s-s0:curriculum", "polish_economy_15-s1:curriculum", "a_much_longer_config_name_15-s1:curriculum")
        for col in ("Simple tasks", "Round trip")
    ]
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.table import Table

    fig = draw_table1(pd.DataFrame(rows))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    tab = fig.findobj(Table)[0]
    for row in (1, 2, 3):
        cell = tab[row, 0]
        text, box = cell.get_text().get_window_extent(renderer), cell.get_window_extent(renderer)
        assert box.x0 <= text.x0 and text.x1 <= box.x1, (cell.get_text().get_text(), text, box)


def test_page_title_clears_a_wide_legend():
    """A centred page title ran under the right-hand legend when a policy label was long."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from harness.reporting.figures import draw_transfer_gap

    label = "polish-economy-15-s1:curriculum"
    df = pd.DataFrame(
        [
            dict(
                policy=label,
                policy_stage="final",
                scenario="random_hard",
                case=f"{k} subgoals",
                gap=0.0,
                gap_low=-0.06,
                gap_high=0.06,
            )
            for k in range(1, 6)
        ]
    )
    fig = draw_transfer_gap(df)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)  # type: ignore[union-attr]
    legend = fig.legends[0].get_window_extent(renderer)
    assert title.x1 < legend.x0 or title.y0 > legend.y1, (title, legend)


@pytest.mark.parametrize("n_cases", [7, 16])
def test_case_axis_tilts_crowded_labels_only(n_cases):
    """Table 1 cases plus five `hard` counts (16 bars) ran "hard 2sg" into "hard 3sg": tilted past 12."""
    import matplotlib.pyplot as plt

    from harness.reporting.figures import _case_axis

    cases = [("scenario2", "abcd"[k % 4]) if k < 8 else ("random_hard", f"{k - 7} subgoals") for k in range(n_cases)]
    fig, ax = plt.subplots()
    _case_axis(ax, cases)
    angles = {t.get_rotation() for t in ax.get_xticklabels()}
    plt.close(fig)
    assert angles == ({35.0} if n_cases == 16 else {0.0})


# ----------------------------------------------------------------------------- missing inputs
def test_missing_inputs_are_reported_not_fatal(tmp_path):
    """One point-mass folder with only trials.csv at the final stage: no JSBSim, no runs,
    no trajectories, missions or meta, a single policy_stage."""
    src = pd.read_csv(PM / "trials.csv", dtype={"reached_mask": str, "case": str})
    folder = tmp_path / "pm_final_only"
    folder.mkdir()
    src[src["policy_stage"] == "final"].to_csv(folder / "trials.csv", index=False)
    out = tmp_path / "report"
    out.mkdir()
    (out / "08_trajectories_scenario9_z.png").write_bytes(b"stale")  # left by an earlier report
    summary = build_report([folder, folder], out, dpi=30)  # the same folder twice is read once
    text = "\n".join(summary.missing)
    for phrase in (
        "given more than once were read once",
        "no JSBSim results",
        "no training logs",
        "no trajectories.parquet",
        "no missions.csv",
        "no meta.json",
        "only one policy_stage",
    ):
        assert phrase in text, phrase
    placeholders = {r.name: r for r in summary.figures if r.missing}
    assert set(placeholders) == {"03_transfer_gap", "06_curriculum_steps", "07_learning_curve", "08_trajectories"}
    for r in placeholders.values():
        assert r.csv is None and r.png.is_file() and not (out / f"{r.name}.csv").exists()
        assert matplotlib.image.imread(r.png).shape[:2] == page_px(30)
    # title, table 1, success, gap*, reach, count, steps*, curve*, trajectories*, failures
    assert summary.pages == 10 == pdf_page_count(out / "report.pdf")
    assert not (out / "08_trajectories_scenario9_z.png").exists()
    assert set(read(out, "02_success_by_case")["backend"]) == {"pointmass"}
    # reached_mask strings (e.g. "0111") survive the CSV round trip
    reach = read(out, "04_subgoal_reach")
    want = src[(src["policy_stage"] == "final") & (src["scenario"] == "scenario2")]
    assert reach["successes"].sum() == want["reached_mask"].str.count("1").sum()


def test_folders_sharing_trial_keys_are_pooled(tmp_path):
    """Two training seeds of one policy evaluated with the same seeds: both count."""
    from harness.reporting import build, tables
    from harness.reporting.io import load_results

    twin = tmp_path / "seed1"
    shutil.copytree(PM, twin)
    folders = [load_results(PM), load_results(twin)]
    pages, missing, trials = build._collect(folders, [], tables.load_paper_results())
    assert len(trials) == 2 * len(folders[0].trials)
    assert any("are pooled in every rate" in m for m in missing)
    by_case = next(p for p in pages if p.name == "02_success_by_case").data
    assert (by_case["trials"] == 8).all()  # 2 folders x 4 trials per cell
    traj = next(p for p in pages if p.name == "08_trajectories_scenario2_a").data
    assert not traj.duplicated(["role", "backend", "t_s"]).any()


# ----------------------------------------------------------------------------- malformed tables
def test_missing_columns_give_a_clear_error(tmp_path):
    folder = tmp_path / "bad"
    shutil.copytree(PM, folder, ignore=shutil.ignore_patterns("trials.parquet"))
    t = pd.read_csv(folder / "trials.csv").drop(columns=["success", "reached_mask"])
    t.to_csv(folder / "trials.csv", index=False)
    with pytest.raises(SchemaError) as e:
        build_report([folder], tmp_path / "r")
    msg = str(e.value)
    assert str(folder / "trials.csv") in msg
    assert "missing columns: ['success', 'reached_mask']" in msg
    assert "expected schema" in msg and "success: bool" in msg and "reached_mask: str" in msg
    assert not (tmp_path / "r" / "report.pdf").exists()


def test_wrong_types_give_a_clear_error(tmp_path):
    folder = tmp_path / "bad"
    shutil.copytree(PM, folder)
    t = pd.read_parquet(folder / "trials.parquet")
    t["success"] = "maybe"
    t["seed"] = t["seed"] + 0.5
    t.to_parquet(folder / "trials.parquet", index=False)
    with pytest.raises(SchemaError, match=r"trials\.parquet: malformed trials table") as e:
        build_report([folder], tmp_path / "r")
    assert "success (expected bool, got" in str(e.value) and "with 'maybe'" in str(e.value)
    assert "seed (expected int, got float64 with 1000.5)" in str(e.value)


def test_malformed_episodes_and_missions(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    ep = pd.read_csv(RUN / "episodes.csv")
    ep["return"] = "high"
    ep.drop(columns=["stage"]).to_csv(run / "episodes.csv", index=False)
    with pytest.raises(SchemaError) as e:
        build_report([PM], tmp_path / "r", runs=[run])
    assert "episodes.csv: malformed episodes table" in str(e.value)
    assert "missing columns: ['stage']" in str(e.value) and "return (expected float" in str(e.value)
    folder = tmp_path / "m"
    shutil.copytree(PM, folder)
    pd.read_csv(folder / "missions.csv").drop(columns=["radius_m"]).to_csv(folder / "missions.csv", index=False)
    with pytest.raises(SchemaError, match=r"missions\.csv: malformed missions table: missing columns: \['radius_m'\]"):
        build_report([folder], tmp_path / "r2")
    with pytest.raises(SchemaError, match="results folder does not exist"):
        build_report([tmp_path / "nope"], tmp_path / "r3")


# ----------------------------------------------------------------------------- CLI and isolation
def test_cli_glue(tmp_path, capsys):
    parser = add_report_arguments(argparse.ArgumentParser())
    bad = tmp_path / "empty"
    bad.mkdir()
    assert run_report(parser.parse_args([str(bad), "--out", str(tmp_path / "r")])) == 2
    assert "no trials.parquet or trials.csv" in capsys.readouterr().err
    args = parser.parse_args(
        [str(PM), "--out", str(tmp_path / "r"), "--run", str(RUN), "--run", str(RUN), "--dpi", "30"]
    )
    assert args.runs == [RUN, RUN]
    # the parsed arguments reach the report: its folders, --run's learning curve, --title and --dpi
    out = tmp_path / "glue"
    args = parser.parse_args([str(PM), "--out", str(out), "--run", str(RUN), "--title", "glue title", "--dpi", "30"])
    assert run_report(args) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and "pages" in printed, printed
    manifest = pd.read_csv(out / "figures.csv", keep_default_na=False)
    assert "07_learning_curve_run_curriculum" in set(manifest["name"]), list(manifest["name"])
    assert manifest.loc[manifest["name"] == "07_learning_curve_run_curriculum", "missing"].item() == ""
    assert pdf_page_count(out / "report.pdf") == len(manifest)
    for png in manifest["png"]:
        assert matplotlib.image.imread(out / png).shape[:2] == page_px(30), png
    assert b"(glue title)" in (out / "report.pdf").read_bytes(), "--title must become the PDF's title"


def test_report_modules_import_no_simulation_code():
    """Static check of every import (including ones inside functions) of the plotting code."""
    root = Path(__file__).parent.parent / "harness"
    files = [
        root / "commands" / "report.py",
        root / "commands" / "export_acmi.py",
        root / "acmi.py",
        root / "stats.py",
        *sorted((root / "reporting").glob("*.py")),
    ]
    forbidden = ("harness.dynamics", "harness.envs", "harness.algos", "harness.evaluate")
    for f in files:
        for _, n in imported_modules(f):
            assert not n.startswith(forbidden), f"{f.name} imports {n}"
