"""Gust loads on the JSBSim f16: the load factor that turbulence adds to held commands.

Why every policy failed in severe turbulence on JSBSim until the backend's rate gyros sensed the
airframe (``jsbsim.rate_gyros``; ``commands.sh severe-detail-air-rates``: ``diverged``, detail
``overload``): the f16 backend ends a flight once the measured load factor
``n = Nz cos(alpha) + Nx sin(alpha)`` leaves the structural [-3, +9] g (``docs/jsbsim.md``,
Divergence). The point mass that the policies train on commands n directly, so its gusts move
the air mass but never load the airframe; on JSBSim a vertical gust w changes the angle of
attack by about w / V and the lift with it. And the wheel's f16 FCS read its rates against the
air (``velocities/[pqr]-aero-rad_sec``: body rates less JSBSim's turbulence rotation), so its
pitch loop turned the aircraft with the air's rotation: backend ``jsbsim-air-rates`` flies that
model (``rate_gyros = "air"``), ``jsbsim`` the default rate gyros on the airframe.

This flies one aircraft from the evaluation start (5 km, 250 m/s, 10 m/s wind from 270 deg)
under held commands, frame by frame (120 Hz), for each turbulence level and three manoeuvres
inside the policies' command range (n 0-4 g): level flight (n 1), a level 4-g turn (bank
acos(1/4)) and a 0-g pushover (10 s, before the dive reaches the flight-path limit). One row per
backend x level x manoeuvre x seed: the lowest and highest n over the frames, the vertical gust's
std and largest magnitude, JSBSim's pitch-rate turbulence std (``atmosphere/q-turb-rad_sec``),
the time flown and the divergence, if any. Thrust is held at 40 kN.
The point mass flies its lagged twin (the closest to JSBSim) at a 1/120 s agent step in its own
Dryden gusts of the same level: its n follows the command whatever the gusts do. For its rows,
``n_est_*`` estimate what a first-order gust-load term would add (not modelled in the point mass):
each change of the vertical gust moves a gust angle of attack by dw cos(bank) / V, which decays
with the time constant of JSBSim's own response and loads q S CL_alpha alpha_g / W; CL_alpha and
that time constant are measured first on JSBSim (:func:`harness.calibrate.updraft_response`: a 5 m/s updraft step in
level flight, as ``tests/test_jsbsim.py`` checks against the sharp-edged-gust formula).
A second table (:func:`linear_gusts_alone`, ``*_linear_only.csv``) splits JSBSim's load in severe
level flight into its linear gusts and the rest (its rotational turbulence), for both rate
gyros. A last one (:func:`wind_axes`, ``*_wind_axes.csv``) shows why the air rates' load depends
on the heading: JSBSim turns its turbulence rotation by the steady wind's azimuth, so flying
across the wind the body pitch axis carries its roll-gust process.

    python reports/robustness/gust_loads.py [--seeds 3] [--csv reports/robustness/results/gust_loads.csv]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd

from harness.atmosphere import G0_MPS2, isa_density_sound
from harness.calibrate import updraft_response
from harness.config import load_aircraft
from harness.disturbance import Disturbance
from harness.dynamics import Divergence, make_backend
from harness.units import FT_TO_M

LEVELS = ("none", "light", "moderate", "severe")
#: name -> (n command in g, bank in rad, seconds)
MANOEUVRES = {
    "level, n 1": (1.0, 0.0, 60.0),
    "turn, n 4": (4.0, math.acos(0.25), 60.0),
    "pushover, n 0": (0.0, 0.0, 10.0),
}
FRAME_HZ = 120
THRUST_N = 40_000.0


BACKENDS = ("jsbsim", "jsbsim-air-rates", "pointmass")


def _backend(backend: str, disturbance: Disturbance):
    """One f16 stepped one frame (1/120 s) a call: JSBSim (``BACKENDS``), or the point mass's lagged twin."""
    if backend == "pointmass":  # the twin closest to JSBSim
        return make_backend("pointmass", "f16", n=1, agent_dt_s=1.0 / FRAME_HZ, disturbance=disturbance, twin="lagged")
    ac = load_aircraft("f16")
    gyros = "air" if backend == "jsbsim-air-rates" else ac.jsbsim["rate_gyros"]
    ac = dataclasses.replace(ac, jsbsim={**ac.jsbsim, "rate_gyros": gyros})
    return make_backend("jsbsim", ac, n=1, agent_dt_s=1.0 / FRAME_HZ, disturbance=disturbance)


def _start(heading_rad: float = 0.0) -> dict[str, np.ndarray]:
    """The evaluation start of every flight here: 5 km, 250 m/s, level."""
    s = dict(north_m=0.0, east_m=0.0, altitude_m=5000.0, airspeed_mps=250.0, heading_rad=heading_rad)
    return {k: np.array([v]) for k, v in {**s, "flight_path_rad": 0.0, "fuel_kg": 2000.0}.items()}


def gust_load_estimate(gust_down_mps, altitude_m, airspeed_mps, mass_kg, bank_rad, cl_alpha, tau_s) -> np.ndarray:
    """The first-order gust load of the module docstring along one flight, frame by frame (g)."""
    wing_area_m2 = load_aircraft("f16").pointmass.wing_area_m2
    decay, alpha_g, out = math.exp(-1.0 / (FRAME_HZ * tau_s)), 0.0, []
    for k in range(len(gust_down_mps)):
        dw_up = -(gust_down_mps[k] - gust_down_mps[k - 1]) if k else 0.0
        alpha_g = alpha_g * decay + dw_up * math.cos(bank_rad) / airspeed_mps[k]
        q_pa = 0.5 * isa_density_sound(altitude_m[k])[0] * airspeed_mps[k] ** 2
        out.append(q_pa * wing_area_m2 * cl_alpha * alpha_g / (mass_kg[k] * G0_MPS2))
    return np.array(out)


def fly(backend: str, level: str, n_cmd: float, bank_rad: float, seconds: float, seed: int, response: dict) -> dict:
    """One held-command flight: the row of the module docstring (``response``: ``updraft_response``'s)."""
    disturbance = Disturbance(wind_mps=10.0, wind_from_deg=270.0, turbulence=level)
    be = _backend(backend, disturbance)
    try:
        be.seed_disturbance(np.array([0]), [seed])
        be.reset(np.array([0]), _start())
        n, w, z, v, m, q = [], [], [], [], [], []  # q: JSBSim's pitch-rate turbulence (the point mass has none)
        code = 0
        for _ in range(int(seconds * FRAME_HZ)):
            code = int(be.step(np.array([THRUST_N]), np.array([bank_rad]), np.array([n_cmd]))[0])
            if backend != "pointmass":
                fdm = be.fdm(0)
                n.append(fdm["ap/n-measured"])
                w.append(fdm["atmosphere/turb-down-fps"] * FT_TO_M)
                q.append(fdm["atmosphere/q-turb-rad_sec"])
            else:
                n.append(float(be.get("load_factor")[0]))
                w.append(float(be.get("gust_down_mps")[0]))
                z.append(float(be.get("altitude_m")[0]))
                v.append(float(be.get("airspeed_mps")[0]))
                m.append(float(be.get("mass_kg")[0]))
            if code:
                break
    finally:
        be.close()
    n_arr, w_arr = np.array(n), np.array(w)
    est = np.full(1, np.nan)
    if backend == "pointmass":
        est = n_arr + gust_load_estimate(w, z, v, m, bank_rad, response["cl_alpha_per_rad"], response["decay_s"])
    return {
        "backend": backend,
        "turbulence": level,
        "n_command_g": n_cmd,
        "bank_deg": round(math.degrees(bank_rad), 1),
        "seed": seed,
        "seconds_flown": len(n) / FRAME_HZ,
        "n_min_g": float(n_arr.min()),
        "n_max_g": float(n_arr.max()),
        "n_std_g": float(n_arr.std()),
        "gust_down_std_mps": float(w_arr.std()),
        "gust_down_max_abs_mps": float(np.abs(w_arr).max()),
        "pitch_turb_std_radps": float(np.std(q)) if q else 0.0,
        "divergence": Divergence(code).name.lower() if code else "",
        "n_est_min_g": float(est.min()),
        "n_est_max_g": float(est.max()),
    }


def _level_flight(
    backend: str,
    disturbance: Disturbance,
    seed: int,
    seconds: float,
    heading_rad: float = 0.0,
    replay: list | None = None,
) -> dict:
    """Held level flight (n 1, 40 kN) on a JSBSim backend; ``replay``: per-frame NED wind (fps) to set.

    Returns the n std / min / max, the std of JSBSim's pitch-axis turbulence rotation and of the
    body pitch rate, and the total wind of every frame (``wind``: steady + linear turbulence).
    """
    be = _backend(backend, disturbance)
    n, q_turb, q_body, wind = [], [], [], []
    try:
        be.seed_disturbance(np.array([0]), [seed])
        be.reset(np.array([0]), _start(heading_rad))
        fdm = be.fdm(0)
        for k in range(int(seconds * FRAME_HZ)):
            if replay is not None:
                for axis, value in zip(("north", "east", "down"), replay[k]):
                    fdm[f"atmosphere/wind-{axis}-fps"] = value
            if be.step(np.array([THRUST_N]), np.zeros(1), np.ones(1))[0]:
                break
            n.append(fdm["ap/n-measured"])
            q_turb.append(fdm["atmosphere/q-turb-rad_sec"])
            q_body.append(fdm["velocities/q-rad_sec"])
            wind.append(tuple(fdm[f"atmosphere/total-wind-{a}-fps"] for a in ("north", "east", "down")))
    finally:
        be.close()
    return {
        "n_std_g": float(np.std(n)),
        "n_min_g": min(n),
        "n_max_g": max(n),
        "q_turb_std_radps": float(np.std(q_turb)),
        "q_body_std_radps": float(np.std(q_body)),
        "wind": wind,
    }


def linear_gusts_alone(seed: int, seconds: float = 60.0) -> dict:
    """Severe level flight on JSBSim (both rate gyros), then its own linear gusts replayed as wind in calm air.

    The first flight (default rate gyros) records JSBSim's total wind (steady + linear turbulence,
    NED) every frame; the replay flies the same commands with turbulence off, setting that wind
    frame by frame (``atmosphere/wind-*-fps``), so it has every linear gust but none of JSBSim's
    rotational turbulence (``atmosphere/p/q/r-turb-rad_sec``). Returns each flight's n std and range.
    """
    out: dict = {"seed": seed}
    severe = Disturbance(10.0, 270.0, turbulence="severe")
    flights = {"turbulence": _level_flight("jsbsim", severe, seed, seconds)}
    flights["turbulence_air_rates"] = _level_flight("jsbsim-air-rates", severe, seed, seconds)
    flights["replayed"] = _level_flight("jsbsim", Disturbance(), seed, seconds, replay=flights["turbulence"]["wind"])
    for name, f in flights.items():
        out.update({f"{name}_{k}": f[k] for k in ("n_std_g", "n_min_g", "n_max_g")})
    return out


def wind_axes(seed: int = 0, seconds: float = 60.0) -> list[dict]:
    """Severe level flight north and east, in a 10 m/s west wind and in still air, both rate gyros."""
    rows = []
    for wind_mps in (10.0, 0.0):
        for heading_deg in (0.0, 90.0):
            for backend in ("jsbsim", "jsbsim-air-rates"):
                f = _level_flight(
                    backend, Disturbance(wind_mps, 270.0, turbulence="severe"), seed, seconds, math.radians(heading_deg)
                )
                rows.append(
                    {"wind_mps": wind_mps, "heading_deg": heading_deg, "backend": backend}
                    | {k: v for k, v in f.items() if k != "wind"}
                )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="turbulence seeds per level and manoeuvre")
    ap.add_argument("--csv", type=Path, default=None, help="write the rows here")
    args = ap.parse_args()
    response = updraft_response(load_aircraft("f16"))
    r = response
    sharp_edged_g = r["qs_per_w"] * r["cl_alpha_per_rad"] * r["updraft_mps"] / r["airspeed_mps"]
    print(
        f"JSBSim f16, 5 km / 250 m/s: trimmed CL_alpha {r['cl_alpha_per_rad']:.2f} per rad; a {r['updraft_mps']:g} m/s "
        f"updraft step loads {r['load_jump_g']:.2f} g (sharp-edged-gust formula: {sharp_edged_g:.2f} g), decaying to "
        f"1/e in {r['decay_s']:.3f} s"
    )
    rows = [
        {"manoeuvre": name, **fly(backend, level, n_cmd, bank, seconds, seed, response)}
        for backend in BACKENDS
        for level in LEVELS
        for name, (n_cmd, bank, seconds) in MANOEUVRES.items()
        for seed in range(args.seeds)
    ]
    df = pd.DataFrame(rows)
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.csv, index=False, float_format="%.3f")
    summary = df.groupby(["backend", "turbulence", "manoeuvre"], sort=False).agg(
        n_min_g=("n_min_g", "min"),
        n_max_g=("n_max_g", "max"),
        n_std_g=("n_std_g", "mean"),
        gust_std_mps=("gust_down_std_mps", "mean"),
        gust_max_mps=("gust_down_max_abs_mps", "max"),
        pitch_turb_std=("pitch_turb_std_radps", "mean"),
        n_est_min_g=("n_est_min_g", "min"),
        n_est_max_g=("n_est_max_g", "max"),
        diverged=(
            "divergence",
            lambda d: f"{int((d != '').sum())} of {len(d)} ({', '.join(sorted(set(d) - {''})) or '-'})",
        ),
    )
    print(summary.to_string(float_format=lambda v: f"{v:.2f}"))
    split = pd.DataFrame([linear_gusts_alone(seed) for seed in range(args.seeds)])
    if args.csv:
        split.to_csv(args.csv.with_name(args.csv.stem + "_linear_only.csv"), index=False, float_format="%.3f")
    print("\nJSBSim, severe level flight (n 1), 60 s: with its turbulence (rate gyros on the airframe, and air")
    print("rates), and its linear gusts alone replayed as wind")
    print(split.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    axes = pd.DataFrame(wind_axes())
    if args.csv:
        axes.to_csv(args.csv.with_name(args.csv.stem + "_wind_axes.csv"), index=False, float_format="%.3f")
    print("\nJSBSim, severe level flight (n 1), 60 s, seed 0: heading against the steady wind's azimuth")
    print(axes.to_string(index=False, float_format=lambda v: f"{v:.3f}"))


if __name__ == "__main__":
    main()
