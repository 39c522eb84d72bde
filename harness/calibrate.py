"""Calibrate the 3-DoF point-mass twin against its JSBSim model (``uav-harness calibrate --aircraft NAME``).

The flights below are the f16's plan; another airframe gives its own grid, turns, accelerations,
burst length, throttle limit and twin-check state in ``[calibration_flights]`` of its aircraft file
(:class:`CalibrationPlan`; ``aircraft/c172p.toml``). Flights (all in the JSBSim backend, autopilot
engaged, no afterburner):

1. **Level trims** on a grid of altitudes and speeds (JSBSim's own trim): the thrust that
   holds steady level flight is the point-mass drag at n = 1 (the point mass puts all
   thrust along the velocity, so its drag absorbs JSBSim's ``T (1 - cos alpha)``).
2. **Steady level turns** at 30-70 deg bank (n = 1/cos(phi), 1.15-3 g), speed held by a
   PI loop on thrust; drag from the energy balance ``D = T - m (dV/dt + g dh/dt / V)``
   over the last 20 s; n is the measured load factor over the level-flight value.
3. **Full-throttle (military) bursts** of 2 s from every level trim and long level
   accelerations at three altitudes: the thrust samples give T_max(h, M); the long
   accelerations' energy balance checks the drag fit.

Fits (numpy least squares):

* drag polar ``D = q S (cd0 + k CL^2)``, ``CL = n m g / (q S)``, linear in (cd0, k), on
  points up to Mach 0.80 (the f16 drag rise starts at Mach 0.81);
* available thrust ``T_max = T_sl sigma^a (1 + k_M M)``: linear in (ln T_sl, a) for each
  k_M of a grid, best k_M kept (least squares on ln T);
* fuel flow ``ff = ff_idle + tsfc T``, linear, on all trimmed and full-throttle points.

``calibrate()`` returns the fitted parameters, residuals and a twin check (the same 60 s
command sequence flown by both backends); ``--write`` puts the numbers into the aircraft
file (regex line replacement, comments kept) with a ``[pointmass.calibration]`` record.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from harness.atmosphere import G0_MPS2, RHO0_KGPM3, isa
from harness.config import AircraftConfig, data_dir, from_mapping, load_aircraft
from harness.units import FT_TO_M, LB_TO_KG

#: Level-trim grid: altitudes (m) and speeds (m/s); infeasible points (trim fails) are skipped.
LEVEL_ALTITUDES_M = (500.0, 2_000.0, 4_000.0, 6_000.0, 8_000.0, 10_000.0, 12_000.0)
LEVEL_SPEEDS_MPS = tuple(float(v) for v in range(100, 301, 20))
#: Steady-turn points: (altitude_m, airspeed_mps, bank_deg).
TURNS = (
    (2_000.0, 200.0, 30.0),
    (2_000.0, 200.0, 60.0),
    (5_000.0, 250.0, 30.0),
    (5_000.0, 250.0, 45.0),
    (5_000.0, 250.0, 60.0),
    (5_000.0, 250.0, 70.5),
    (8_000.0, 230.0, 45.0),
    (8_000.0, 230.0, 60.0),
)
#: Full-throttle accelerations: (altitude_m, start airspeed_mps).
ACCELERATIONS = ((1_000.0, 150.0), (5_000.0, 160.0), (9_000.0, 190.0))
MACH_DRAG_FIT_MAX = 0.80  #: the f16 drag rise (aero/coefficient/CDmach) starts at Mach 0.81
MACH_THRUST_FIT_MAX = 0.90
FUEL_KG = 1_600.0  #: fuel for every calibration flight (about half the internal tanks)


@dataclasses.dataclass(frozen=True)
class CalibrationPlan:
    """Which flights calibrate an airframe (``[calibration_flights]`` of its aircraft file; defaults: the f16's)."""

    level_altitudes_m: tuple[float, ...] = LEVEL_ALTITUDES_M  #: level-trim grid altitudes
    level_speeds_mps: tuple[float, ...] = LEVEL_SPEEDS_MPS  #: level-trim grid airspeeds
    turns: tuple[tuple[float, float, float], ...] = TURNS  #: steady turns (altitude_m, airspeed_mps, bank_deg)
    accelerations: tuple[tuple[float, float], ...] = (
        ACCELERATIONS  #: full-throttle runs (altitude_m, start airspeed_mps)
    )
    mach_drag_fit_max: float = MACH_DRAG_FIT_MAX  #: drag fit uses points up to this Mach
    mach_thrust_fit_max: float = MACH_THRUST_FIT_MAX  #: thrust fit (and accelerations) up to this Mach
    fuel_kg: float = FUEL_KG  #: fuel of every calibration flight
    throttle_max_norm: float = 0.5  #: level trims needing more throttle are dropped (f16: 0.5 = the dry range)
    burst_s: float = 2.0  #: full-throttle burst after each level trim (f16: the F100 spools in < 0.5 s)
    accel_max_s: int = 240  #: longest full-throttle acceleration
    thrust_speed_coeff_range: tuple[float, float] = (-0.5, 2.0)  #: grid of k_M in the thrust fit
    twin_altitude_m: float = 5_000.0  #: start of the twin check (harness.calibrate.twin_sequence)
    twin_airspeed_mps: float = 250.0
    twin_bank_deg: float = 45.0  #: bank of the twin check's turn (rolled in 10-deg steps)
    thrust_note: str = "military power; afterburner excluded"  #: what the [commands] thrust range is
    #: [commands] thrust_max_n = the fitted full thrust at this airspeed and altitude (0: the static sea-level
    #: fit value, the f16's; a propeller's static thrust is far above what it gives at flying speeds)
    command_thrust_airspeed_mps: float = 0.0
    command_thrust_altitude_m: float = 0.0

    def validate(self) -> None:
        for name in ("level_altitudes_m", "level_speeds_mps", "turns", "accelerations"):
            if not getattr(self, name):
                raise ValueError(f"calibration_flights.{name} must not be empty")


def calibration_plan(ac: AircraftConfig) -> CalibrationPlan:
    """The aircraft's :class:`CalibrationPlan` (its ``[calibration_flights]`` over the f16 defaults)."""
    return from_mapping(CalibrationPlan, dict(ac.calibration_flights), where="calibration_flights")


def start_state(altitude_m: float, airspeed_mps: float, fuel_kg: float = FUEL_KG) -> dict[str, np.ndarray]:
    """The reset of one calibration aircraft: at the origin, heading north, level, with ``fuel_kg``."""
    vals = dict(
        north_m=0.0,
        east_m=0.0,
        altitude_m=altitude_m,
        airspeed_mps=airspeed_mps,
        heading_rad=0.0,
        flight_path_rad=0.0,
        fuel_kg=fuel_kg,
    )
    return {k: np.array([v]) for k, v in vals.items()}


def _point(be, fdm, drag_n: float, n_pm: float, thrust_n: float) -> dict[str, float]:
    h = float(be.get("altitude_m")[0])
    v = float(be.get("airspeed_mps")[0])
    return dict(
        altitude_m=h,
        airspeed_mps=v,
        mach=fdm["velocities/mach"],
        mass_kg=float(be.get("mass_kg")[0]),
        qbar_pa=0.5 * float(isa(h)["density_kgpm3"][0]) * v * v,
        n=n_pm,
        drag_n=drag_n,
        thrust_n=thrust_n,
        fuel_flow_kgps=fdm["propulsion/engine/fuel-flow-rate-pps"] * LB_TO_KG,
    )


def fly_level_points(ac: AircraftConfig) -> tuple[list[dict[str, float]], list[dict[str, float]]]:
    """Trimmed level flight on the grid (drag = trimmed thrust at n = 1), each followed by a
    2 s full-throttle burst (military thrust at that Mach and altitude).

    Returns (level points, full-throttle points).
    """
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    plan = calibration_plan(ac)
    be = JSBSimBackend(ac, n=1, agent_dt_s=0.5)
    level, burst = [], []
    try:
        for h in plan.level_altitudes_m:
            for v in plan.level_speeds_mps:
                try:
                    be.reset(np.array([0]), start_state(h, v, plan.fuel_kg))
                except ValueError:
                    continue  # outside the trimmable envelope
                fdm = be.fdm(0)
                if (
                    fdm["fcs/throttle-cmd-norm"] > plan.throttle_max_norm + 1e-9
                    or abs(fdm["flight-path/gamma-rad"]) > 1e-3
                ):
                    continue  # needs more than the allowed throttle (f16: afterburner) or trim did not converge
                t = float(be.get("thrust_n")[0])
                p = _point(be, fdm, t, 1.0, t)
                for _ in range(30):  # 15 s: the F100 model's fuel flow ramps at 1000 lb/h per s after a reset
                    be.step(np.array([t]), np.zeros(1), np.ones(1))
                p["fuel_flow_kgps"] = fdm["propulsion/engine/fuel-flow-rate-pps"] * LB_TO_KG
                level.append(p)
                for _ in range(max(1, int(round(plan.burst_s / be.agent_dt_s)))):
                    code = be.step(np.array([1e6]), np.zeros(1), np.ones(1))  # above military: full dry thrust
                if code[0] == 0:
                    p = _point(be, fdm, float("nan"), 1.0, float(be.get("thrust_n")[0]))
                    p["fuel_flow_kgps"] = float("nan")  # not settled after the burst
                    p["sigma"] = float(isa(p["altitude_m"])["density_kgpm3"][0]) / RHO0_KGPM3
                    burst.append(p)
    finally:
        be.close()
    return level, burst


def _level_turn(be, v_target: float, bank_rad: float, seconds: float, t0_n: float) -> list[tuple[float, ...]]:
    """Level turn at ``bank_rad`` for ``seconds`` (0.25 s steps): PI speed hold on thrust and a
    PD altitude hold on the load factor around 1/cos(bank). Returns rows (t, V, h, T, n, n_level)."""
    m = float(be.get("mass_kg")[0])
    kp, ki = 0.8 * m, 0.08 * m  # N per (m/s), N per (m/s s)
    k_h, k_vs = 2e-3, 2e-2  # g per m of altitude error, g per m/s of climb rate
    h0 = float(be.get("altitude_m")[0])
    integ, dt = 0.0, be.agent_dt_s
    rows: list[tuple[float, ...]] = []
    fdm = be.fdm(0)
    for k in range(int(round(seconds / dt))):
        v = float(be.get("airspeed_mps")[0])
        err = v_target - v
        integ += err * dt
        t_cmd = max(t0_n + kp * err + ki * integ, 0.0)
        vs = v * math.sin(float(be.get("flight_path_rad")[0]))
        n_cmd = (1.0 + k_h * (h0 - float(be.get("altitude_m")[0])) - k_vs * vs) / math.cos(bank_rad)
        code = be.step(np.array([t_cmd]), np.array([bank_rad]), np.array([n_cmd]))
        if code[0]:
            raise RuntimeError(f"calibration flight diverged (code {int(code[0])}) at V={v_target} bank={bank_rad}")
        rows.append(
            (
                (k + 1) * dt,
                float(be.get("airspeed_mps")[0]),
                float(be.get("altitude_m")[0]),
                float(be.get("thrust_n")[0]),
                float(be.get("load_factor")[0]),
                fdm["ap/n-level"],
            )
        )
    return rows


def _energy_drag(rows: np.ndarray, m: float) -> tuple[float, float, float]:
    """(drag_n, mean thrust_n, mean n/n_level) over ``rows`` from the energy balance (linear fits of V, h)."""
    t, v, h, thr, n, nl = rows.T
    dvdt = np.polyfit(t, v, 1)[0]
    dhdt = np.polyfit(t, h, 1)[0]
    thrust = float(thr.mean())
    return thrust - m * (dvdt + G0_MPS2 * dhdt / float(v.mean())), thrust, float((n / nl).mean())


def fly_turns(ac: AircraftConfig) -> list[dict[str, float]]:
    """Steady level turns with speed hold; drag from the energy balance over the last 20 s."""
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    be = JSBSimBackend(ac, n=1, agent_dt_s=0.25)
    plan = calibration_plan(ac)
    out = []
    try:
        for h, v, bank_deg in plan.turns:
            be.reset(np.array([0]), start_state(h, v, plan.fuel_kg))
            phi = math.radians(bank_deg)
            rows = np.array(_level_turn(be, v, phi, 60.0, float(be.get("thrust_n")[0])))
            tail = rows[rows[:, 0] > 40.0]
            d, thrust, n_pm = _energy_drag(tail, float(be.get("mass_kg")[0]))
            p = _point(be, be.fdm(0), d, n_pm, thrust)
            p["bank_deg"] = bank_deg
            out.append(p)
    finally:
        be.close()
    return out


def fly_accelerations(ac: AircraftConfig) -> list[dict[str, float]]:
    """Military-power level accelerations; one sample per second (thrust, and energy-balance drag)."""
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    be = JSBSimBackend(ac, n=1, agent_dt_s=1.0)
    plan = calibration_plan(ac)
    out = []
    try:
        for h, v0 in plan.accelerations:
            be.reset(np.array([0]), start_state(h, v0, plan.fuel_kg))
            fdm = be.fdm(0)
            prev = None
            for k in range(plan.accel_max_s):
                code = be.step(np.array([1e6]), np.zeros(1), np.ones(1))  # thrust command above military: full dry
                if code[0] or fdm["velocities/mach"] > plan.mach_thrust_fit_max + 0.02:
                    break
                cur = (float(be.get("airspeed_mps")[0]), float(be.get("altitude_m")[0]))
                if prev is not None and k >= 15:  # thrust and fuel flow settled
                    m = float(be.get("mass_kg")[0])
                    thrust = float(be.get("thrust_n")[0])
                    vm = 0.5 * (cur[0] + prev[0])
                    d = thrust - m * ((cur[0] - prev[0]) + G0_MPS2 * (cur[1] - prev[1]) / vm)
                    p = _point(be, fdm, d, float(be.get("load_factor")[0]) / fdm["ap/n-level"], thrust)
                    p["sigma"] = float(isa(p["altitude_m"])["density_kgpm3"][0]) / RHO0_KGPM3
                    out.append(p)
                prev = cur
    finally:
        be.close()
    return out


def _drag_model(p: dict, s_m2: float, cd0: float, k: float) -> float:
    qs = p["qbar_pa"] * s_m2
    lift = p["n"] * p["mass_kg"] * G0_MPS2
    return qs * cd0 + k * lift * lift / qs


def fit_drag(points: list[dict], s_m2: float, mach_max: float = MACH_DRAG_FIT_MAX) -> tuple[float, float]:
    """Least-squares (cd0, k) of ``D/(qS) = cd0 + k CL^2`` on points up to ``mach_max`` (relative residuals)."""
    pts = [p for p in points if p["mach"] <= mach_max]
    qs = np.array([p["qbar_pa"] * s_m2 for p in pts])
    cl = np.array([p["n"] * p["mass_kg"] * G0_MPS2 for p in pts]) / qs
    d = np.array([p["drag_n"] for p in pts])
    a = np.stack([qs, qs * cl * cl], axis=1) / d[:, None]  # rows scaled so residuals are relative
    (cd0, k), *_ = np.linalg.lstsq(a, np.ones(len(pts)), rcond=None)
    return float(cd0), float(k)


def fit_thrust(
    points: list[dict], mach_max: float = MACH_THRUST_FIT_MAX, k_mach_range: tuple[float, float] = (-0.5, 2.0)
) -> tuple[float, float, float]:
    """(T_sl_n, lapse, k_mach) of ``T = T_sl sigma^lapse (1 + k_mach M)`` (least squares on ln T, k_mach on a grid)."""
    pts = [p for p in points if p["mach"] <= mach_max]
    lt = np.log([p["thrust_n"] for p in pts])
    ls = np.log([p["sigma"] for p in pts])
    mach = np.array([p["mach"] for p in pts])
    best: tuple[float, float, float, float] | None = None  # (sse, T_sl_n, lapse, k_mach)
    for k_m in np.arange(k_mach_range[0], k_mach_range[1], 0.001):
        y = lt - np.log1p(k_m * mach)
        a = np.stack([np.ones_like(ls), ls], axis=1)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        sse = float(np.sum((a @ coef - y) ** 2))
        if best is None or sse < best[0]:
            best = (sse, math.exp(coef[0]), float(coef[1]), float(k_m))
    if best is None:
        raise ValueError(f"k_mach_range={k_mach_range} holds no grid point; give (low, high) with low < high")
    return best[1], best[2], best[3]


def fit_fuel(points: list[dict]) -> tuple[float, float]:
    """(tsfc_kg_per_n_s, fuel_flow_idle_kgps) of ``ff = ff_idle + tsfc T`` on points with T > 0."""
    pts = [p for p in points if p["thrust_n"] > 0 and math.isfinite(p["fuel_flow_kgps"])]
    a = np.stack([np.array([p["thrust_n"] for p in pts]), np.ones(len(pts))], axis=1)
    (tsfc, ff0), *_ = np.linalg.lstsq(a, np.array([p["fuel_flow_kgps"] for p in pts]), rcond=None)
    return float(tsfc), float(max(ff0, 0.0))


def _rel_stats(pred: np.ndarray, meas: np.ndarray) -> dict[str, float]:
    if len(meas) == 0:  # e.g. no transonic points for a slow airframe
        return {"rms_pct": 0.0, "max_abs_pct": 0.0, "n_points": 0}
    rel = (pred - meas) / np.abs(meas)
    return {
        "rms_pct": float(100 * np.sqrt(np.mean(rel**2))),
        "max_abs_pct": float(100 * np.max(np.abs(rel))),
        "n_points": int(len(meas)),
    }


def twin_sequence(k: int, thrust0_n: float, bank_max_deg: float = 45.0) -> tuple[float, float, float]:
    """Commands (thrust_n, bank_rad, load_factor) of second ``k`` of the twin-check sequence.

    From trimmed level flight: hold 5 s, roll right to ``bank_max_deg`` (45) in 10-deg steps with
    n = 1/cos(phi) (a level turn), hold to 35 s, roll out the same way, thrust +20 % from 45 s.
    """
    b = bank_max_deg
    bank_deg = min(10.0 * max(k - 4, 0), b) if k < 35 else max(b - 10.0 * (k - 34), 0.0)
    phi = math.radians(bank_deg)
    return thrust0_n * (1.2 if k >= 45 else 1.0), phi, 1.0 / math.cos(phi)


def twin_check(
    ac: AircraftConfig,
    seconds: int = 60,
    altitude_m: float = 5_000.0,
    airspeed_mps: float = 250.0,
    fuel_kg: float = FUEL_KG,
    bank_deg: float = 45.0,
) -> dict[str, float]:
    """Fly :func:`twin_sequence` in both backends with identical commands (thrust from the
    JSBSim trim); differences (JSBSim - point mass) after ``seconds``."""
    from harness.dynamics import make_backend

    traj, thrust0 = {}, None
    for name in ("jsbsim", "pointmass"):
        be = make_backend(name, ac, n=1)
        try:
            be.reset(np.array([0]), start_state(altitude_m, airspeed_mps, fuel_kg))
            thrust0 = float(be.get("thrust_n")[0]) if thrust0 is None else thrust0
            rows = []
            for k in range(seconds):
                t, phi, n = twin_sequence(k, thrust0, bank_deg)
                be.step(np.array([t]), np.array([phi]), np.array([n]))
                rows.append(
                    [float(be.get(f)[0]) for f in ("airspeed_mps", "altitude_m", "heading_rad", "north_m", "east_m")]
                )
            traj[name] = np.array(rows)
        finally:
            be.close()
    d = traj["jsbsim"] - traj["pointmass"]
    return dict(
        seconds=seconds,
        airspeed_diff_mps=float(d[-1, 0]),
        altitude_diff_m=float(d[-1, 1]),
        heading_diff_rad=float((d[-1, 2] + math.pi) % (2 * math.pi) - math.pi),
        position_diff_m=float(math.hypot(d[-1, 3], d[-1, 4])),
    )


def _lift_state(be) -> dict[str, float]:
    """Measured n, CL = n W / (q S), angle of attack, airspeed and q S / W of JSBSim aircraft 0 now (SI)."""
    fdm = be.fdm(0)
    qs_per_w = fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"] / fdm["inertia/weight-lbs"]  # units cancel
    n = fdm["ap/n-measured"]
    v = fdm["velocities/vt-fps"] * FT_TO_M
    return dict(n=n, cl=n / qs_per_w, alpha_rad=fdm["aero/alpha-rad"], airspeed_mps=v, qs_per_w=qs_per_w)


def updraft_response(
    ac: AircraftConfig,
    updraft_mps: float = 5.0,
    altitude_m: float = 5_000.0,
    airspeed_mps: float = 250.0,
    fuel_kg: float = FUEL_KG,
) -> dict[str, float]:
    """JSBSim's gust response in calm air, frame by frame (the gust load of ``reports/robustness/gust_loads.py``).

    Trimmed lift-curve slope ``cl_alpha_per_rad`` from steady flight at 1 g (level) and 2 g (a
    60-deg level turn), 8 s each; then, 2 s into level flight, an updraft step of ``updraft_mps``
    (``atmosphere/wind-down-fps``) from one frame to the next: ``alpha_jump_rad`` (first frame),
    ``load_jump_g`` (the largest n increment within 0.1 s), ``decay_s`` (from that peak until the
    increment first falls below peak / e), and ``airspeed_mps`` / ``qs_per_w`` (q S / W) before the
    step. The sharp-edged-gust load to compare is ``qs_per_w * cl_alpha_per_rad * updraft_mps / airspeed_mps``.
    """
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    dt_s = float(ac.jsbsim["dt_s"])
    be = JSBSimBackend(ac, n=1, agent_dt_s=dt_s)  # one JSBSim frame an agent step

    def hold(seconds: float, load_factor: float) -> None:
        be.reset(np.array([0]), start_state(altitude_m, airspeed_mps, fuel_kg))
        thrust, bank = be.get("thrust_n").copy(), np.array([math.acos(1.0 / load_factor)])
        for _ in range(int(round(seconds / dt_s))):
            be.step(thrust, bank, np.array([load_factor]))

    try:
        steady = {}
        for load_factor in (1.0, 2.0):
            hold(8.0, load_factor)
            steady[load_factor] = _lift_state(be)
        hold(2.0, 1.0)
        before = _lift_state(be)
        be.fdm(0)["atmosphere/wind-down-fps"] = -updraft_mps / FT_TO_M
        thrust, after = be.get("thrust_n").copy(), []
        for _ in range(int(round(1.0 / dt_s))):
            be.step(thrust, np.zeros(1), np.ones(1))
            after.append(_lift_state(be))
    finally:
        be.close()
    dn = np.array([a["n"] - before["n"] for a in after])
    k_peak = int(np.argmax(dn[: max(1, int(round(0.1 / dt_s)))]))
    below = np.flatnonzero(dn[k_peak:] < dn[k_peak] / math.e)
    return dict(
        cl_alpha_per_rad=(steady[2.0]["cl"] - steady[1.0]["cl"])
        / (steady[2.0]["alpha_rad"] - steady[1.0]["alpha_rad"]),
        alpha_jump_rad=after[0]["alpha_rad"] - before["alpha_rad"],
        load_jump_g=float(dn[k_peak]),
        decay_s=float(below[0]) * dt_s if below.size else float("nan"),
        airspeed_mps=before["airspeed_mps"],
        qs_per_w=before["qs_per_w"],
        updraft_mps=updraft_mps,
    )


def calibrate(aircraft_name: str = "f16") -> dict[str, Any]:
    """Fly the calibration points in JSBSim and fit the point-mass parameters; nothing is written."""
    import jsbsim

    from harness.dynamics.jsbsim_backend import JSBSimBackend

    ac = load_aircraft(aircraft_name)
    plan = calibration_plan(ac)
    probe = JSBSimBackend(ac, n=1)
    try:
        fdm = probe.fdm(0)
        s_m2 = fdm["metrics/Sw-sqft"] * FT_TO_M**2
        probe.reset(np.array([0]), start_state(plan.twin_altitude_m, plan.twin_airspeed_mps, plan.fuel_kg))
        md = probe._md
        assert md is not None  # set by JSBSimBackend.__init__, cleared only by close()
        caps = md.tank_capacity_lb
        for t in range(len(caps)):
            fdm[f"propulsion/tank[{t}]/contents-lbs"] = 0.0
        fdm.run()
        mass_empty_kg = fdm["inertia/weight-lbs"] * LB_TO_KG
        fuel_capacity_kg = sum(caps[t] for t in probe.params.fuel_tanks) * LB_TO_KG
        notes_args = (
            probe.params.model,
            plan,
            fdm["inertia/weight-lbs"],
            list(caps),
            probe.params.fuel_tanks,
            fdm["metrics/Sw-sqft"],
        )
    finally:
        probe.close()
    level, burst = fly_level_points(ac)
    turns = fly_turns(ac)
    accel = fly_accelerations(ac)
    full = burst + accel
    cd0, k = fit_drag(level + turns, s_m2, plan.mach_drag_fit_max)
    t_sl, lapse, k_m = fit_thrust(full, plan.mach_thrust_fit_max, plan.thrust_speed_coeff_range)
    tsfc, ff0 = fit_fuel(level + full)

    def drag_stats(pts, lo=0.0, hi=plan.mach_drag_fit_max):
        pts = [p for p in pts if lo < p["mach"] <= hi]
        return _rel_stats(np.array([_drag_model(p, s_m2, cd0, k) for p in pts]), np.array([p["drag_n"] for p in pts]))

    thr_fit = [p for p in full if p["mach"] <= plan.mach_thrust_fit_max]
    thrust_pred = np.array([t_sl * p["sigma"] ** lapse * (1 + k_m * p["mach"]) for p in thr_fit])
    fuel_pts = [p for p in level + full if p["thrust_n"] > 0 and math.isfinite(p["fuel_flow_kgps"])]
    fuel_pred = np.array([ff0 + tsfc * p["thrust_n"] for p in fuel_pts])
    fitted: dict[str, Any] = dict(
        mass_empty_kg=mass_empty_kg,
        fuel_capacity_kg=fuel_capacity_kg,
        wing_area_m2=s_m2,
        cd0=cd0,
        induced_drag_k=k,
        thrust_max_sl_n=t_sl,
        thrust_lapse_exponent=lapse,
        thrust_speed_coeff_per_mach=k_m,
        tsfc_kg_per_n_s=tsfc,
        fuel_flow_idle_kgps=ff0,
    )
    calibration = {
        "date": _dt.date.today().isoformat(),
        "jsbsim_version": jsbsim.__version__,
        "jsbsim_model": ac.jsbsim.get("model", "f16"),
        "afterburner": False,
        "mach_drag_fit_max": plan.mach_drag_fit_max,
        "mach_thrust_fit_max": plan.mach_thrust_fit_max,
        "drag_level_residual": drag_stats(level),
        "drag_turn_residual": drag_stats(turns),
        "drag_acceleration_check_residual": drag_stats(accel),
        "drag_transonic_residual": drag_stats(level, plan.mach_drag_fit_max, 0.9),
        "thrust_residual": _rel_stats(thrust_pred, np.array([p["thrust_n"] for p in thr_fit])),
        "fuel_flow_residual": _rel_stats(fuel_pred, np.array([p["fuel_flow_kgps"] for p in fuel_pts])),
    }
    cal_ac = dataclasses.replace(ac, pointmass=dataclasses.replace(ac.pointmass, **fitted))
    calibration["twin_check"] = twin_check(
        cal_ac,
        altitude_m=plan.twin_altitude_m,
        airspeed_mps=plan.twin_airspeed_mps,
        fuel_kg=plan.fuel_kg,
        bank_deg=plan.twin_bank_deg,
    )
    t_cmd = t_sl  # f16: the static sea-level fit value; else the fit at the plan's (altitude, airspeed)
    cmd_note = f"= fitted thrust_max_sl_n ({plan.thrust_note})"
    if plan.command_thrust_airspeed_mps > 0:
        cmd_note = (
            f"= fitted full thrust at {plan.command_thrust_airspeed_mps:g} m/s, {plan.command_thrust_altitude_m:g} m "
            f"({plan.thrust_note})"
        )
        sound = float(isa(plan.command_thrust_altitude_m)["speed_of_sound_mps"][0])
        sigma = float(isa(plan.command_thrust_altitude_m)["density_kgpm3"][0]) / RHO0_KGPM3
        t_cmd = t_sl * sigma**lapse * (1 + k_m * plan.command_thrust_airspeed_mps / sound)
    step = round(t_cmd / 10.0, 0)
    return {
        "aircraft": aircraft_name,
        "pointmass": fitted,
        "commands": {"thrust_max_n": round(t_cmd, 0), "thrust_step_n": step},
        "calibration": calibration,
        "notes": _notes(*notes_args, turns),
        "commands_note": cmd_note,
        "points": {"level": level, "full_throttle": burst, "turns": turns, "accelerations": accel},
    }


# --------------------------------------------------------------------------------------
# Writing the aircraft file
# --------------------------------------------------------------------------------------

_SIG = {
    "mass_empty_kg": 1,
    "fuel_capacity_kg": 1,
    "wing_area_m2": 4,
    "cd0": 5,
    "induced_drag_k": 4,
    "thrust_max_sl_n": 0,
    "thrust_lapse_exponent": 4,
    "thrust_speed_coeff_per_mach": 4,
    "tsfc_kg_per_n_s": None,
    "fuel_flow_idle_kgps": 4,
}


def _fmt(key: str, value: float) -> str:
    nd = _SIG.get(key, 4)
    if nd is None:
        return f"{value:.4e}"
    if nd == 0:
        return f"{value:_.1f}"
    return f"{value:.{nd}f}"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(round(v, 4)) if isinstance(v, float) else str(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return json.dumps(str(v))


def _replace_key(text: str, section: str, key: str, value: str, comment: str) -> str:
    """Replace ``key = ...`` inside ``[section]`` (before the next table header), keeping alignment."""
    start = re.search(rf"^\[{re.escape(section)}\]\s*$", text, re.M)
    if start is None:
        raise ValueError(f"aircraft file has no [{section}] table")
    nxt = re.search(r"^\[", text[start.end() :], re.M)
    end = start.end() + (nxt.start() if nxt else len(text) - start.end())
    body = text[start.end() : end]
    pat = re.compile(rf"^({re.escape(key)}\s*=\s*)([^#\n]*?)(\s*)(#.*)?$", re.M)
    if not pat.search(body):
        raise ValueError(f"[{section}] has no key {key!r}")

    def sub(m):
        lhs = m.group(1)
        pad = max(1, len(m.group(1)) + len(m.group(2)) + len(m.group(3)) - len(lhs) - len(value))
        return f"{lhs}{value}{' ' * pad}# {comment}"

    return text[: start.end()] + pat.sub(sub, body, count=1) + text[end:]


#: Comments of the f16's calibrated keys (results written before notes were part of the result).
_F16_NOTES = {
    "mass_empty_kg": "JSBSim f16 empty weight 17,400 lb + 230 lb pilot point mass",
    "fuel_capacity_kg": "JSBSim f16 internal tanks 2 x 3,486 lb (external tanks empty)",
    "wing_area_m2": "JSBSim f16 metrics/Sw-sqft = 300 ft^2",
    "cd0": f"drag fit, M <= {MACH_DRAG_FIT_MAX}",
    "induced_drag_k": "drag fit, level trims + 1.15-3 g turns",
    "thrust_max_sl_n": "military (dry) thrust fit, T = T_sl sigma^a (1 + k M)",
    "thrust_lapse_exponent": "military thrust fit",
    "thrust_speed_coeff_per_mach": "military thrust fit",
    "tsfc_kg_per_n_s": "fuel-flow fit ff = ff_idle + tsfc T",
    "fuel_flow_idle_kgps": "fuel-flow fit intercept",
}


def _notes(
    model: str,
    plan: CalibrationPlan,
    mass_lb: float,
    caps_lb: list[float],
    tanks: tuple[int, ...],
    s_ft2: float,
    turns: list[dict],
) -> dict[str, str]:
    """Comments for the calibrated keys of ``model`` (the f16's read as they always did)."""
    if model == "f16":
        return dict(_F16_NOTES)
    n = [p["n"] for p in turns] or [1.0]
    return {
        "mass_empty_kg": f"JSBSim {model} weight with empty tanks ({mass_lb:,.0f} lb, pilot included)",
        "fuel_capacity_kg": f"JSBSim {model} tanks {list(tanks)}: "
        + " + ".join(f"{caps_lb[t]:,.0f}" for t in tanks)
        + " lb",
        "wing_area_m2": f"JSBSim {model} metrics/Sw-sqft = {s_ft2:.0f} ft^2",
        "cd0": f"drag fit, M <= {plan.mach_drag_fit_max}",
        "induced_drag_k": f"drag fit, level trims + {min(n):.2f}-{max(n):.2f} g turns",
        "thrust_max_sl_n": f"full-thrust fit ({plan.thrust_note}), T = T_sl sigma^a (1 + k M)",
        "thrust_lapse_exponent": "full-thrust fit",
        "thrust_speed_coeff_per_mach": "full-thrust fit",
        "tsfc_kg_per_n_s": "fuel-flow fit ff = ff_idle + tsfc T",
        "fuel_flow_idle_kgps": "fuel-flow fit intercept",
    }


def replace_table(text: str, table: str, block: str) -> str:
    """``text`` with the TOML table ``[table]`` (up to the next header) replaced by ``block``,
    or ``block`` inserted before ``[commands]`` when the table is not there yet."""
    old = re.search(rf"^\[{re.escape(table)}\]\s*$.*?(?=^\[)", text, re.M | re.S)
    if old:
        return text[: old.start()] + block + text[old.end() :]
    at = re.search(r"^\[commands\]\s*$", text, re.M)
    if at is None:
        raise ValueError(f"aircraft file has no [commands] table to put [{table}] before")
    return text[: at.start()] + block + text[at.start() :]


def write_calibration(result: dict[str, Any], path: str | Path | None = None) -> Path:
    """Write fitted [pointmass] numbers, [commands] thrust range and [pointmass.calibration] into the file."""
    p = Path(path) if path else data_dir("aircraft") / f"{result['aircraft']}.toml"
    text = p.read_text()
    cal = result["calibration"]
    notes = result.get("notes") or _F16_NOTES
    for key, val in result["pointmass"].items():
        text = _replace_key(text, "pointmass", key, _fmt(key, val), f"{notes[key]} [calibrated]")
    cmd = result["commands"]
    text = _replace_key(
        text,
        "commands",
        "thrust_max_n",
        f"{cmd['thrust_max_n']:_.1f}",
        result.get("commands_note", f"= fitted thrust_max_sl_n ({CalibrationPlan.thrust_note})"),
    )
    text = _replace_key(
        text,
        "commands",
        "thrust_step_n",
        f"{cmd['thrust_step_n']:_.1f}",
        "10 % of the range per 1 s step: idle to full in 10 s (spool-up time scale)",
    )
    lines = [
        "[pointmass.calibration]",
        "# Written by `uav-harness calibrate --aircraft <name> --write` (harness/calibrate.py). "
        "Keys marked [calibrated]",
        "# in [pointmass] come from this fit; residuals are (model - JSBSim)/JSBSim in percent; twin_check is",
        "# JSBSim minus point mass after the same 60 s command sequence (harness.calibrate.twin_sequence).",
    ]
    for k, v in cal.items():
        lines.append(f"{k} = {_toml_value(v)}")
    block = "\n".join(lines) + "\n\n"
    p.write_text(replace_table(text, "pointmass.calibration", block))
    load_aircraft(p)  # the written file must still validate
    return p
