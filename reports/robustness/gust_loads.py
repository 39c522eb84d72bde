"""Gust loads on the JSBSim f16: the load factor that turbulence adds to held commands.

Why every policy fails in severe turbulence on JSBSim (``commands.sh curves``: ``diverged``,
detail ``overload``): the f16 backend ends a flight once the measured load factor
``n = Nz cos(alpha) + Nx sin(alpha)`` leaves the structural [-3, +9] g (``docs/jsbsim.md``,
Divergence). The point mass that the policies train on commands n directly, so its gusts move
the air mass but never load the airframe; on JSBSim a vertical gust w changes the angle of
attack by about w / V and the lift with it.

This flies one aircraft from the evaluation start (5 km, 250 m/s, 10 m/s wind from 270 deg)
under held commands, frame by frame (120 Hz), for each turbulence level and three manoeuvres
inside the policies' command range (n 0-4 g): level flight (n 1), a level 4-g turn (bank
acos(1/4)) and a 0-g pushover (10 s, before the dive reaches the flight-path limit). One row per
backend x level x manoeuvre x seed: the lowest and highest n over the frames, the vertical gust's
std and largest magnitude, the time flown and the divergence, if any. Thrust is held at 40 kN.
The point mass flies its lagged twin (the closest to JSBSim) at a 1/120 s agent step in its own
Dryden gusts of the same level: its n follows the command whatever the gusts do.

    python reports/robustness/gust_loads.py [--seeds 3] [--csv reports/robustness/results/gust_loads.csv]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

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


def fly(backend: str, level: str, n_cmd: float, bank_rad: float, seconds: float, seed: int) -> dict:
    """One held-command flight; the row of the module docstring."""
    disturbance = Disturbance(wind_mps=10.0, wind_from_deg=270.0, turbulence=level)
    if backend == "jsbsim":
        be = make_backend("jsbsim", "f16", n=1, disturbance=disturbance)
    else:
        be = make_backend("pointmass", "f16", n=1, agent_dt_s=1.0 / FRAME_HZ, disturbance=disturbance, twin="lagged")
    try:
        be.seed_disturbance(np.array([0]), [seed])
        start = dict(north_m=0.0, east_m=0.0, altitude_m=5000.0, airspeed_mps=250.0, heading_rad=0.0)
        initial = {**start, "flight_path_rad": 0.0, "fuel_kg": 2000.0}
        be.reset(np.array([0]), {k: np.array([v]) for k, v in initial.items()})
        n, w = [], []
        code = 0
        for _ in range(int(seconds * FRAME_HZ)):
            if backend == "jsbsim":
                fdm = be.fdm(0)
                code = be._sims[0].step(THRUST_N, bank_rad, n_cmd, 1)  # one frame of the in-process aircraft
                n.append(fdm["ap/n-measured"])
                w.append(fdm["atmosphere/turb-down-fps"] * FT_TO_M)
            else:
                code = int(be.step(np.array([THRUST_N]), np.array([bank_rad]), np.array([n_cmd]))[0])
                n.append(float(be.get("load_factor")[0]))
                w.append(float(be.get("gust_down_mps")[0]))
            if code:
                break
    finally:
        be.close()
    n_arr, w_arr = np.array(n), np.array(w)
    return {
        "backend": backend,
        "turbulence": level,
        "n_command_g": n_cmd,
        "bank_deg": round(math.degrees(bank_rad), 1),
        "seed": seed,
        "seconds_flown": len(n) / FRAME_HZ,
        "n_min_g": float(n_arr.min()),
        "n_max_g": float(n_arr.max()),
        "gust_down_std_mps": float(w_arr.std()),
        "gust_down_max_abs_mps": float(np.abs(w_arr).max()),
        "divergence": Divergence(code).name.lower() if code else "",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="turbulence seeds per level and manoeuvre")
    ap.add_argument("--csv", type=Path, default=None, help="write the rows here")
    args = ap.parse_args()
    rows = [
        {"manoeuvre": name, **fly(backend, level, n_cmd, bank, seconds, seed)}
        for backend in ("jsbsim", "pointmass")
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
        gust_std_mps=("gust_down_std_mps", "mean"),
        gust_max_mps=("gust_down_max_abs_mps", "max"),
        diverged=(
            "divergence",
            lambda d: f"{int((d != '').sum())} of {len(d)} ({', '.join(sorted(set(d) - {''})) or '-'})",
        ),
    )
    print(summary.to_string(float_format=lambda v: f"{v:.2f}"))


if __name__ == "__main__":
    main()
