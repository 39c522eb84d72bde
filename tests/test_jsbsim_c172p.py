"""The second airframe, JSBSim's c172p: its autopilot (fcs = "direct") and its calibrated point-mass twin.

Reference condition: the c172p's mission start, trimmed level flight at 2 km, 55 m/s, heading north
(``aircraft/c172p.toml`` ``[missions]``). Bounds are the measured values of docs/jsbsim.md (section 8)
plus margin. Failures print expected vs actual.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.config import load_aircraft
from harness.dynamics import make_backend

pytestmark = pytest.mark.jsbsim

AC = load_aircraft("c172p")
H0_M, V0_MPS, FUEL_KG = 2_000.0, 55.0, 80.0


def start(n: int = 1) -> dict[str, np.ndarray]:
    vals = dict(
        north_m=0.0,
        east_m=0.0,
        altitude_m=H0_M,
        airspeed_mps=V0_MPS,
        heading_rad=0.0,
        flight_path_rad=0.0,
        fuel_kg=FUEL_KG,
    )
    return {k: np.full(n, x, dtype=np.float64) for k, x in vals.items()}


def steady_turn_rate(backend: str, bank_deg: float, seconds: int = 40) -> tuple[float, float]:
    """Roll in at the env's bank rate (``bank_step_deg`` per 1 s step) to ``bank_deg`` with n = 1/cos(phi),
    speed held by the same PI loop on thrust in both backends; (turn rate rad/s over the last 20 s, mean V)."""
    be = make_backend(backend, AC, n=1)
    try:
        be.reset(np.array([0]), start())
        t0, m = float(be.get("thrust_n")[0]), float(be.get("mass_kg")[0])
        integ, psi, v = 0.0, [], []
        for k in range(seconds):
            phi = math.radians(min(AC.commands.bank_step_deg * (k + 1), bank_deg))
            err = V0_MPS - float(be.get("airspeed_mps")[0])
            integ += err
            code = be.step(
                np.array([t0 + m * (0.5 * err + 0.05 * integ)]), np.array([phi]), np.array([1.0 / math.cos(phi)])
            )
            assert not code.any(), f"{backend}: diverged (code {int(code[0])}) at {k + 1} s of the {bank_deg}-deg turn"
            psi.append(float(be.get("heading_rad")[0]))
            v.append(float(be.get("airspeed_mps")[0]))
    finally:
        be.close()
    psi_u = np.unwrap(psi)
    return float((psi_u[-1] - psi_u[-21]) / 20.0), float(np.mean(v[-20:]))


@pytest.mark.parametrize("bank_deg", [30.0, 45.0])
def test_twin_turn_rate_within_10_percent_of_jsbsim(bank_deg):
    rate_j, v_j = steady_turn_rate("jsbsim", bank_deg)
    rate_p, v_p = steady_turn_rate("pointmass", bank_deg)
    closed = 9.80665 * math.tan(math.radians(bank_deg)) / v_j
    assert abs(rate_j / closed - 1) <= 0.05, (
        f"JSBSim c172p {bank_deg}-deg turn: g tan(phi)/V = {closed:.5f}, actual {rate_j:.5f}"
    )
    assert abs(rate_p / rate_j - 1) <= 0.10, (
        f"{bank_deg}-deg turn rate: JSBSim {rate_j:.5f} rad/s, twin {rate_p:.5f} rad/s "
        f"(ratio {rate_p / rate_j:.4f}, allowed 0.90-1.10)"
    )


def test_autopilot_holds_level_flight_and_delivers_thrust():
    be = make_backend("jsbsim", AC, n=1, agent_dt_s=0.5)
    try:
        be.reset(np.array([0]), start())
        t0 = float(be.get("thrust_n")[0])
        assert 700.0 < t0 < 1_300.0, f"trim thrust at 2 km, 55 m/s: expected 700-1300 N, actual {t0:.0f} N"
        for _ in range(40):  # 20 s at the trim commands
            be.step(np.array([t0]), np.zeros(1), np.ones(1))
        dh, dv = float(be.get("altitude_m")[0]) - H0_M, float(be.get("airspeed_mps")[0]) - V0_MPS
        assert abs(dh) <= 2.0 and abs(dv) <= 0.5, (
            f"20 s of level flight: expected |dh| <= 2 m, |dV| <= 0.5 m/s; got {dh:.2f} m, {dv:.2f} m/s"
        )
        for _ in range(10):  # +300 N for 5 s: the PI thrust loop brings the propeller there
            be.step(np.array([t0 + 300.0]), np.zeros(1), np.ones(1))
        got = float(be.get("thrust_n")[0]) - t0
        assert abs(got - 300.0) <= 30.0, f"thrust step +300 N after 5 s: expected 300 +- 30 N, actual {got:+.0f} N"
    finally:
        be.close()


def test_scripted_pilot_flies_scaled_scenarios_on_jsbsim():
    """The same env, actions and evaluation as the f16: scenario 1/a (forward, 3 subgoals) and 2/a (round trip)
    scaled by the c172p's [missions] (x 0.22, 2 km), flown on JSBSim by the scripted pilot."""
    from harness.envs.goal_env import make_env_config
    from harness.evaluate import evaluate
    from harness.missionscale import scale_cases, scale_env_config
    from harness.policies import make_policy
    from harness.scenarios import load_scenarios, select_cases

    cfg = scale_env_config(
        make_env_config(dynamics="jsbsim", aircraft="c172p", max_episode_steps=2000, backend_options={"n_workers": 2})
    )
    cases = scale_cases(select_cases(load_scenarios(), ["scenario1/a", "scenario2/a"]), "c172p")
    trials, _, _ = evaluate(make_policy("scripted"), cases, 1, cfg, record_trajectories=False)
    assert trials["success"].all(), trials[["scenario", "case", "termination_reason", "time_s"]].to_string()
    assert set(trials["aircraft"]) == {"c172p"} and set(trials["backend"]) == {"jsbsim"}


def test_bench_missions_counts_whole_missions_over_two_workers():
    from harness.bench_jsbsim import bench_missions

    r = bench_missions("c172p", n_workers=2, trials=2, scenarios=("scenario2/a",))
    assert r["missions_flown"] == 2 and r["missions_success_rate"] == 1.0 and r["missions_workers"] == 2
    assert r["missions_workers_cpu_s"] > 0, "the two worker processes did the flying (their CPU time is counted)"
    assert r["missions_per_min"] == pytest.approx(60.0 * 2 / r["missions_wall_s"])
    assert 0 < r["missions_per_cpu_min"] and r["missions_agent_steps_per_s"] > 0
