"""The figures the README's beyond-training bullets quote besides success rates, from the results and a few flights.

Tables (from the ``evaluate --out`` folders under RESULTS_DIR, no simulation):

- per folder and preset: median fuel used, median flight time, median ground speed (path length
  over flight time; calm air, so about the airspeed), missions ended out of fuel, success rate;
- JSBSim against the paper twin on the same missions (``jsbsim-NAME`` and ``pointmass-NAME-60`` for the
  policy shipped until the polish and the polished one, paired by case): the median ratios of fuel used
  and of flight time, per preset;
- the scripted pilot's ``altitude_wide`` missions failed with a skipped subgoal: the altitude of
  the first goal it did not reach (quartiles).

Flights (``--flights N``, simulation): ``--policy`` (default: the shipped one) flies the first N ten-subgoal ``long``
missions on the point mass and on JSBSim, one trial each (seed 0), and the backends' own state is
read after every step. Printed per flight: mean thrust, mean fuel flow (the fall of ``fuel_kg`` per
second) and the point-mass law ``ff = ff_idle + tsfc T`` evaluated at that backend's thrust, mean
airspeed and altitude. Where the law at JSBSim's thrust matches JSBSim's fuel flow, the fuel gap is
thrust demand, not the fuel-flow fit.

    python reports/beyond-training/explain.py RESULTS_DIR [--flights 3 [--policy FILE.zip]]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from harness.reasons import Reason

FOLDERS = (
    "pointmass-shipped-60",
    "pointmass-lagged-shipped-60",
    "jsbsim-shipped",
    "pointmass-polish_wide_s2-60",
    "jsbsim-polish_wide_s2",
)
#: (point mass, JSBSim) folders of the same missions, per policy
PAIRS = {
    "shipped": ("pointmass-shipped-60", "jsbsim-shipped"),
    "polish_wide_s2": ("pointmass-polish_wide_s2-60", "jsbsim-polish_wide_s2"),
}


def _trials(results: Path, name: str) -> pd.DataFrame:
    t = pd.read_parquet(results / name / "trials.parquet")
    return t.assign(preset=t["scenario"].str.removeprefix("random_"), ground_speed_mps=t.path_length_m / t.time_s)


def fuel_table(results: Path) -> pd.DataFrame:
    """Per folder and preset: median fuel, time and ground speed, fuel-outs, success (the module docstring)."""
    rows = []
    for name in FOLDERS:
        t = _trials(results, name)
        g = t.groupby("preset").agg(
            missions=("success", "size"),
            success_pct=("success", lambda s: 100 * s.mean()),
            fuel_used_kg_median=("fuel_used_kg", "median"),
            time_s_median=("time_s", "median"),
            ground_speed_mps_median=("ground_speed_mps", "median"),
            out_of_fuel=("termination_reason", lambda r: int((r == Reason.FUEL.label).sum())),
        )
        rows.append(g.reset_index().assign(results=name))
    return pd.concat(rows, ignore_index=True)[["results", "preset", *g.columns]]


def paired_ratios(results: Path, pm_name: str, js_name: str) -> pd.DataFrame:
    """JSBSim over the paper twin on the same missions: median fuel and time ratios per preset."""
    pm, js = _trials(results, pm_name), _trials(results, js_name)
    m = pm.merge(js, on=["scenario", "case", "trial"], suffixes=("_pm", "_js"))
    m = m.assign(fuel=m.fuel_used_kg_js / m.fuel_used_kg_pm, time=m.time_s_js / m.time_s_pm)
    return m.groupby("preset_pm")[["fuel", "time"]].median().rename_axis("preset")


def scripted_missed_altitudes(results: Path) -> pd.Series:
    """Altitude of the first goal the scripted pilot missed on the ``altitude_wide`` missions it failed by a skip."""
    t = _trials(results, "pointmass-scripted")
    goals = pd.read_csv(results / "pointmass-scripted" / "missions.csv")
    goals = goals[goals.kind != "start"].sort_values("goal_index")
    failed = t[(t.preset == "altitude_wide") & ~t.success]
    skipped = failed[failed.termination_reason == Reason.SUCCESS.label]  # final goal reached, a subgoal skipped
    alts = []
    for r in skipped.itertuples():
        g = goals[(goals.scenario == r.scenario) & (goals.case == r.case)]
        first_missed = str(r.reached_mask).index("0")
        alts.append(float(g.iloc[first_missed].altitude_m))
    return pd.Series(alts, name="first_missed_goal_altitude_m").describe()


def flights(n: int, policy_name: str = "shipped") -> pd.DataFrame:
    """The flights of the module docstring: per backend and mission, mean thrust, fuel flow and the law's fuel flow."""
    from harness.config import load_aircraft
    from harness.envs.goal_env import make_env_config
    from harness.evaluate import run_case
    from harness.policies import make_policy
    from harness.scenarios import draw_random_cases, random_preset

    policy = make_policy(policy_name)
    pm = load_aircraft("f16").pointmass
    base = make_env_config(max_episode_steps=2000)
    cases = draw_random_cases(random_preset("long"), [10], n, 0, base.start, base.world)
    rows = []
    for backend in ("pointmass", "jsbsim"):
        cfg = make_env_config(dynamics=backend, max_episode_steps=2000, obs_mode=(policy.card or {})["obs_mode"])
        for scen, case, mission in cases:
            seen: list[dict[str, float]] = []

            def record(core, done, seen=seen) -> None:
                if not (seen and seen[-1]["done"]):
                    st = core.backend.state()
                    names = ("thrust_n", "fuel_kg", "airspeed_mps", "altitude_m")
                    seen.append({k: float(st[k][0]) for k in names} | {"done": bool(done[0])})

            out, _ = run_case(
                policy, mission, [0], cfg, scenario=scen, case=case, record_trajectories=False, on_step=record
            )
            d = pd.DataFrame(seen)
            flow = -np.diff(d.fuel_kg.to_numpy()) / cfg.agent_dt_s
            law = pm.fuel_flow_idle_kgps + pm.tsfc_kg_per_n_s * d.thrust_n.to_numpy()[1:]
            rows.append(
                {
                    "backend": backend,
                    "case": case,
                    "steps": len(d),
                    "result": out[0]["termination_reason"],
                    "thrust_kn_mean": d.thrust_n.mean() / 1e3,
                    "fuel_flow_kgps_mean": flow.mean(),
                    "law_fuel_flow_kgps_mean": law.mean(),
                    "airspeed_mps_mean": d.airspeed_mps.mean(),
                    "altitude_m_mean": d.altitude_m.mean(),
                }
            )
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="folder holding the evaluate --out folders of commands.sh")
    ap.add_argument("--flights", type=int, default=0, help="also fly this many ten-subgoal missions (0: none)")
    ap.add_argument("--policy", default="shipped", help="the policy of those flights (default: the shipped one)")
    a = ap.parse_args(argv)
    with pd.option_context("display.width", 200, "display.max_columns", None, "display.precision", 3):
        print(fuel_table(a.results).to_string(index=False))
        for name, (pm_name, js_name) in PAIRS.items():
            print(f"\nJSBSim / paper twin, same missions (median ratio), {name}:")
            print(paired_ratios(a.results, pm_name, js_name))
        print("\nscripted pilot, altitude_wide, first goal not reached:")
        print(scripted_missed_altitudes(a.results))
        if a.flights:
            print(f"\nthe first {a.flights} ten-subgoal long missions, policy {a.policy}:")
            print(flights(a.flights, a.policy).to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
