"""Fit and check the lagged twin (``[pointmass.twin]``) against JSBSim (``uav-harness calibrate --twin``).

The paper's point mass takes bank and load factor instantly and has no lift limit or wave
drag; JSBSim's f16 under the project's autopilot lags the commands (bank settles in ~2 s),
cannot pull more lift than its flight-control system allows, and meets a drag rise above
Mach 0.81. Fits (all flights in the JSBSim backend sampled every 0.05 s):

* ``bank_time_constant_s``: the env's bank staircase (10 deg per second to 45 deg, hold, back)
  with n = 1/cos(phi) at three flight conditions; the first-order response
  ``phi[k+1] = c + (phi[k] - c) exp(-dt/tau)`` to the same commands is fitted by least squares
  on the measured bank angle (grid over tau, then golden-section refinement);
* ``load_factor_time_constant_s``: wings-level load-factor staircase 1 -> 2 g (0.25 g per
  second) and back, fitted the same way on n / n_level (the earth-compensated g-meter value);
* ``cl_max``: from a 4 g wings-level pull at low dynamic pressure: the highest lift
  coefficient ``CL = n W / (q S)`` sustained over 0.5 s (the f16's FCS alpha limiter sets it);
* ``drag_rise_mach``, ``drag_rise_cd_per_mach``: ``dCD = k (M - M_0)`` above ``M_0`` on the
  calibration's level trims and full-throttle accelerations (drag beyond the fitted polar),
  grid over M_0, k linear least squares; ``drag_rise_mach_max`` (where the rise stops) has no
  level-flight data (military thrust ends near Mach 0.92) and stays at the JSBSim f16 table's
  peak, Mach 1.1 (``aero/coefficient/CDmach``).

The report compares JSBSim with the paper twin ("before") and the lagged twin ("after") on
the same commands: steady turn rate at 45/60 deg bank, the climb through the env's staircase
roll-in to a 45-deg level turn, the speed decay of a 60-deg turn at level-flight thrust, and
the 60 s twin sequence (:func:`harness.calibrate.twin_sequence`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from harness.atmosphere import G0_MPS2
from harness.calibrate import start_state
from harness.config import AircraftConfig, data_dir, load_aircraft

#: Flight conditions (altitude_m, airspeed_mps) of the response fits.
RESPONSE_POINTS = ((2_000.0, 180.0), (5_000.0, 250.0), (9_000.0, 230.0))
#: Low-dynamic-pressure points of the CLmax pulls (altitude_m, airspeed_mps); untrimmable ones are skipped.
STALL_POINTS = ((6_000.0, 130.0), (8_000.0, 150.0), (10_000.0, 170.0))
DT_S = 0.05
DRAG_RISE_MACH_MAX = 1.1  #: JSBSim f16 CDmach table peak (not fitted: no level-flight data above ~M 0.92)


def bank_staircase(t_s: float, bank_max_deg: float = 45.0) -> float:
    """The env's roll-in/roll-out: +10 deg each second to ``bank_max_deg`` from 1 s, hold to 10 s, back (rad)."""
    k = int(math.floor(t_s + 1e-9))
    if k < 10:
        deg = min(10.0 * k, bank_max_deg)
    else:
        deg = max(bank_max_deg - 10.0 * (k - 9), 0.0)
    return math.radians(deg)


def nz_staircase(t_s: float) -> float:
    """Wings-level load factor: +0.25 g each second from 1 g to 2 g, hold to 10 s, back."""
    k = int(math.floor(t_s + 1e-9))
    return 1.0 + (min(0.25 * k, 1.0) if k < 10 else max(1.0 - 0.25 * (k - 9), 0.0))


def first_order(cmd: np.ndarray, y0: float, tau_s: float, dt_s: float = DT_S) -> np.ndarray:
    """Response of ``y' = (c - y)/tau`` to the held commands ``cmd[k]`` (value after each step)."""
    a = math.exp(-dt_s / tau_s) if tau_s > 0 else 0.0
    y, out = y0, np.empty(len(cmd))
    for k, c in enumerate(cmd):
        y = c + (y - c) * a
        out[k] = y
    return out


def fit_time_constant(runs: list[tuple[np.ndarray, np.ndarray, float]], dt_s: float = DT_S) -> tuple[float, float]:
    """Least-squares tau over runs of (commands, measured, initial value); returns (tau_s, rms residual)."""

    def sse(tau):
        return sum(float(np.sum((first_order(c, y0, tau, dt_s) - y) ** 2)) for c, y, y0 in runs)

    grid = np.geomspace(0.02, 3.0, 60)
    i = int(np.argmin([sse(t) for t in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5) - 1) / 2
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    for _ in range(40):
        if sse(a) < sse(b):
            hi, b = b, a
            a = hi - g * (hi - lo)
        else:
            lo, a = a, b
            b = lo + g * (hi - lo)
    tau = 0.5 * (lo + hi)
    n = sum(len(y) for _, y, _ in runs)
    return float(tau), float(math.sqrt(sse(tau) / n))


def _fly(
    be, seconds: float, command: Callable[[float], tuple[float, float, float]], record: Callable[[Any], list[float]]
) -> np.ndarray:
    rows = []
    for k in range(int(round(seconds / be.agent_dt_s))):
        t, phi, n = command(k * be.agent_dt_s)
        code = be.step(np.array([t]), np.array([phi]), np.array([n]))
        if code[0]:
            raise RuntimeError(f"twin calibration flight diverged (code {int(code[0])})")
        rows.append(record(be))
    return np.array(rows)


def fly_responses(ac: AircraftConfig) -> dict[str, list]:
    """Bank and load-factor staircases in JSBSim: per point (commands, measured, initial) for the fits."""
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    be = JSBSimBackend(ac, n=1, agent_dt_s=DT_S)
    bank_runs, nz_runs = [], []
    try:
        fdm = be.fdm(0)
        for h, v in RESPONSE_POINTS:
            be.reset(np.array([0]), start_state(h, v))
            t0 = float(be.get("thrust_n")[0])
            cmd = lambda t: (t0, bank_staircase(t), 1.0 / math.cos(bank_staircase(t)))  # noqa: E731
            y = _fly(be, 20.0, cmd, lambda b: [float(b.get("bank_rad")[0])])[:, 0]
            c = np.array([bank_staircase(k * DT_S) for k in range(len(y))])
            bank_runs.append((c, y, 0.0))
            be.reset(np.array([0]), start_state(h, v))
            cmd = lambda t: (t0, 0.0, nz_staircase(t))  # noqa: E731
            y = _fly(be, 20.0, cmd, lambda b: [float(b.get("load_factor")[0]) / fdm["ap/n-level"]])[:, 0]
            c = np.array([nz_staircase(k * DT_S) for k in range(len(y))])
            nz_runs.append((c, y, 1.0))
    finally:
        be.close()
    return {"bank": bank_runs, "load_factor": nz_runs}


def fly_stall_pulls(ac: AircraftConfig) -> list[dict[str, float]]:
    """4 g wings-level pulls at low dynamic pressure: the highest CL sustained over 0.5 s at each point."""
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    be = JSBSimBackend(ac, n=1, agent_dt_s=DT_S)
    out = []
    try:
        fdm = be.fdm(0)
        s_m2 = ac.pointmass.wing_area_m2
        for h, v in STALL_POINTS:
            try:
                be.reset(np.array([0]), start_state(h, v))
            except ValueError:
                continue
            t0 = float(be.get("thrust_n")[0])
            rows = []
            for _ in range(int(3.0 / DT_S)):
                code = be.step(np.array([t0]), np.zeros(1), np.array([4.0]))
                if code[0]:
                    break
                q = fdm["aero/qbar-psf"] * 47.88025898
                rows.append(float(be.get("load_factor")[0]) * float(be.get("mass_kg")[0]) * G0_MPS2 / (q * s_m2))
            if len(rows) >= 10:
                w = int(0.5 / DT_S)
                cl = np.convolve(rows, np.ones(w) / w, mode="valid")
                out.append({"altitude_m": h, "airspeed_mps": v, "cl_max": float(cl.max())})
    finally:
        be.close()
    return out


def fit_drag_rise(points: list[dict], s_m2: float, cd0: float, k_ind: float) -> tuple[float, float, float]:
    """(mach_0, cd_per_mach, rms relative residual) of dCD = k (M - M_0)+ on drag points above Mach 0.6."""
    pts = [p for p in points if p["mach"] > 0.6 and math.isfinite(p["drag_n"])]
    mach = np.array([p["mach"] for p in pts])
    qs = np.array([p["qbar_pa"] * s_m2 for p in pts])
    lift = np.array([p["n"] * p["mass_kg"] * G0_MPS2 for p in pts])
    base = qs * cd0 + k_ind * lift * lift / qs
    d = np.array([p["drag_n"] for p in pts])
    best = None
    for m0 in np.arange(0.70, 0.905, 0.005):
        x = qs * np.maximum(mach - m0, 0.0)
        if not x.any():
            continue
        k = max(float(np.sum(x * (d - base) / d**2) / np.sum(x * x / d**2)), 0.0)  # relative least squares
        rms = float(np.sqrt(np.mean(((base + k * x) - d) ** 2 / d**2)))
        if best is None or rms < best[2]:
            best = (float(m0), k, rms)
    assert best is not None, "no drag points above Mach 0.6"
    return best


def twin_with(ac: AircraftConfig, twin: dict[str, float]) -> AircraftConfig:
    """``ac`` with ``[pointmass.twin]`` replaced by ``twin``."""
    return dataclasses.replace(ac, pointmass=dataclasses.replace(ac.pointmass, twin=dict(twin)))


def _metrics(ac: AircraftConfig, name: str, twin: str) -> dict[str, float]:
    """The report's numbers for one backend/twin: turn rates, climb through the roll-in, speed decay, twin sequence."""
    from harness.calibrate import twin_sequence
    from harness.dynamics import make_backend

    opts = {"twin": twin} if name == "pointmass" else {}
    out: dict[str, float] = {}
    be = make_backend(name, ac, n=1, agent_dt_s=1.0, **opts)
    try:
        for bank in (45.0, 60.0):  # steady level turn: rate from 15 to 35 s
            be.reset(np.array([0]), start_state(5_000.0, 250.0))
            t0 = float(be.get("thrust_n")[0])
            phi = math.radians(bank)
            psi = []
            for _ in range(35):
                be.step(np.array([t0]), np.array([phi]), np.array([1 / math.cos(phi)]))
                psi.append(float(be.get("heading_rad")[0]))
            out[f"turn_rate_{bank:g}deg_radps"] = float((np.unwrap(psi)[-1] - np.unwrap(psi)[14]) / 20.0)
        be.reset(np.array([0]), start_state(5_000.0, 250.0))  # the env's roll-in to 45 deg: climb and heading
        t0 = float(be.get("thrust_n")[0])
        h0 = float(be.get("altitude_m")[0])
        for k in range(10):
            phi = bank_staircase(float(k))
            be.step(np.array([t0]), np.array([phi]), np.array([1 / math.cos(phi)]))
        out["climb_through_rollin_m"] = float(be.get("altitude_m")[0]) - h0
        out["heading_after_rollin_rad"] = float(be.get("heading_rad")[0])
        be.reset(np.array([0]), start_state(5_000.0, 250.0))  # 60-deg turn at level-flight thrust: speed decay
        t0 = float(be.get("thrust_n")[0])
        v0 = float(be.get("airspeed_mps")[0])
        for _ in range(30):
            be.step(np.array([t0]), np.array([math.radians(60.0)]), np.array([2.0]))
        out["speed_decay_60deg_30s_mps"] = float(be.get("airspeed_mps")[0]) - v0
        be.reset(np.array([0]), start_state(5_000.0, 250.0))  # the 60 s twin sequence
        t0 = float(be.get("thrust_n")[0])
        for k in range(60):
            t, phi, n = twin_sequence(k, t0)
            be.step(np.array([t]), np.array([phi]), np.array([n]))
        for f in ("north_m", "east_m", "altitude_m", "airspeed_mps"):
            out[f"twin_sequence_{f}"] = float(be.get(f)[0])
    finally:
        be.close()
    return out


def compare_twins(ac: AircraftConfig, twin: dict[str, float]) -> dict[str, dict[str, float]]:
    """JSBSim, the paper twin and the lagged twin on the same commands (see :func:`_metrics`)."""
    lagged = twin_with(ac, twin)
    res = {
        "jsbsim": _metrics(ac, "jsbsim", "paper"),
        "paper": _metrics(ac, "pointmass", "paper"),
        "lagged": _metrics(lagged, "pointmass", "lagged"),
    }
    for m in ("paper", "lagged"):
        r = res[m]
        j = res["jsbsim"]
        r["twin_sequence_position_error_m"] = math.hypot(
            r["twin_sequence_north_m"] - j["twin_sequence_north_m"],
            r["twin_sequence_east_m"] - j["twin_sequence_east_m"],
        )
        r["twin_sequence_altitude_error_m"] = r["twin_sequence_altitude_m"] - j["twin_sequence_altitude_m"]
    return res


def calibrate_twin(aircraft: str | AircraftConfig = "f16", calibration: dict[str, Any] | None = None) -> dict[str, Any]:
    """Fit ``[pointmass.twin]`` (see module docstring) and compare before/after; nothing is written.

    ``calibration`` is :func:`harness.calibrate.calibrate`'s result (its drag points and fitted
    polar feed the drag-rise fit); without it the aircraft file's polar and a fresh set of level
    trims are used.
    """
    ac = load_aircraft(aircraft) if isinstance(aircraft, str) else aircraft
    if calibration is not None:
        pm = dataclasses.replace(ac.pointmass, **calibration["pointmass"])
        ac = dataclasses.replace(ac, pointmass=pm)
        drag_points = calibration["points"]["level"] + calibration["points"]["accelerations"]
    else:
        from harness.calibrate import fly_accelerations, fly_level_points

        drag_points = fly_level_points(ac)[0] + fly_accelerations(ac)
    resp = fly_responses(ac)
    tau_b, rms_b = fit_time_constant(resp["bank"])
    tau_n, rms_n = fit_time_constant(resp["load_factor"])
    pulls = fly_stall_pulls(ac)
    cl_max = float(np.median([p["cl_max"] for p in pulls])) if pulls else 0.0
    pm = ac.pointmass
    m0, kcd, rms_d = fit_drag_rise(drag_points, pm.wing_area_m2, pm.cd0, pm.induced_drag_k)
    twin = {
        "bank_time_constant_s": round(tau_b, 4),
        "load_factor_time_constant_s": round(tau_n, 4),
        "cl_max": round(cl_max, 4),
        "drag_rise_mach": round(m0, 4),
        "drag_rise_cd_per_mach": round(kcd, 5),
        "drag_rise_mach_max": DRAG_RISE_MACH_MAX,
    }
    fit = {
        "bank_rms_residual_deg": math.degrees(rms_b),
        "load_factor_rms_residual_g": rms_n,
        "cl_max_points": pulls,
        "drag_rise_rms_residual_pct": 100 * rms_d,
        "response_points": [list(p) for p in RESPONSE_POINTS],
    }
    return {"twin": twin, "fit": fit, "comparison": compare_twins(ac, twin)}


_NOTES = {
    "bank_time_constant_s": "first-order fit to JSBSim's bank on the env's 10-deg/s staircase",
    "load_factor_time_constant_s": "first-order fit to JSBSim's n on a 0.25-g/s staircase",
    "cl_max": "highest CL JSBSim's f16 sustains in 4-g pulls at low qbar (FCS alpha limit)",
    "drag_rise_mach": "wave-drag onset fitted on level trims + accelerations",
    "drag_rise_cd_per_mach": "dCD per Mach above the onset (same fit)",
    "drag_rise_mach_max": "not fitted: JSBSim f16 CDmach table peak (no level data above M 0.92)",
}


def write_twin(result: dict[str, Any], aircraft: str, path: str | Path | None = None) -> Path:
    """Write ``[pointmass.twin]`` (replacing an earlier one) into the aircraft file; returns its path."""
    p = Path(path) if path else data_dir("aircraft") / f"{aircraft}.toml"
    text = p.read_text()
    lines = [
        "[pointmass.twin]",
        "# Written by `uav-harness calibrate --aircraft <name> --twin --write` (harness/calibrate_twin.py).",
        '# Used only with twin = "lagged" (EnvConfig.twin / evaluate --twin); the default twin stays the paper\'s.',
    ]
    fit = result.get("fit", {})
    if fit:
        lines.append(
            f"# fit: bank rms residual {fit['bank_rms_residual_deg']:.2f} deg, load-factor rms residual "
            f"{fit['load_factor_rms_residual_g']:.3f} g, CL_max points "
            + ", ".join(f"{p['cl_max']:.3f}" for p in fit.get("cl_max_points", []))
            + f", drag-rise rms residual {fit['drag_rise_rms_residual_pct']:.1f} %"
        )
    if "comparison" in result:
        lines += ["# JSBSim vs the paper twin vs this lagged twin, same commands:"]
        lines += ["#   " + row for row in format_comparison(result).splitlines()]
    width = max(len(k) for k in result["twin"])
    for k, v in result["twin"].items():
        lines.append(f"{k.ljust(width)} = {v!r}  # {_NOTES.get(k, '')}")
    from harness.calibrate import replace_table

    p.write_text(replace_table(text, "pointmass.twin", "\n".join(lines) + "\n\n"))
    load_aircraft(p)  # must still validate
    return p


def format_comparison(result: dict[str, Any]) -> str:
    """A plain-text before/after table (JSBSim, paper twin, lagged twin)."""
    c = result["comparison"]
    keys = [
        ("turn_rate_45deg_radps", "turn rate, 45 deg level turn (rad/s)", "{:.4f}"),
        ("turn_rate_60deg_radps", "turn rate, 60 deg level turn (rad/s)", "{:.4f}"),
        ("climb_through_rollin_m", "climb through the 10-s roll-in to 45 deg (m)", "{:+.1f}"),
        ("heading_after_rollin_rad", "heading after the roll-in (rad)", "{:.4f}"),
        ("speed_decay_60deg_30s_mps", "speed change, 60 deg turn at level thrust, 30 s (m/s)", "{:+.2f}"),
        ("twin_sequence_position_error_m", "60 s twin sequence: position vs JSBSim (m)", "{:.0f}"),
        ("twin_sequence_altitude_error_m", "60 s twin sequence: altitude vs JSBSim (m)", "{:+.1f}"),
    ]
    rows = [f"{'quantity':56s} {'JSBSim':>10s} {'paper twin':>11s} {'lagged twin':>12s}"]
    for k, label, fmt in keys:
        j = c["jsbsim"].get(k)
        rows.append(
            f"{label:56s} {fmt.format(j) if j is not None else '-':>10s} {fmt.format(c['paper'][k]):>11s} "
            f"{fmt.format(c['lagged'][k]):>12s}"
        )
    return "\n".join(rows)


__all__ = [
    "bank_staircase",
    "calibrate_twin",
    "compare_twins",
    "first_order",
    "fit_drag_rise",
    "fit_time_constant",
    "format_comparison",
    "nz_staircase",
    "write_twin",
]
