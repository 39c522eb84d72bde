"""Wind and turbulence on the JSBSim backend (JSBSim's own models; harness.dynamics.jsbsim_wind)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.config import load_aircraft
from harness.disturbance import Disturbance, dryden_parameters, gust_correlation_times_s

pytestmark = pytest.mark.jsbsim

AC = load_aircraft("f16")


def _init(n=1, v=250.0, h=5000.0, psi=0.3):
    vals = dict(
        north_m=0.0, east_m=0.0, altitude_m=h, airspeed_mps=v, heading_rad=psi, flight_path_rad=0.0, fuel_kg=1000.0
    )
    return {k: np.full(n, x) for k, x in vals.items()}


def _backend(n=1, **kw):
    from harness.dynamics.jsbsim_backend import JSBSimBackend

    return JSBSimBackend(AC, n=n, **kw)


def test_jsbsim_reports_the_wind_it_was_given():
    """atmosphere/wind-* read back = the configured wind; the start is air-relative; the track drifts by W t."""
    d = Disturbance(wind_mps=15.0, wind_from_deg=60.0)
    wn, we = (float(x) for x in d.wind_ned_mps(5000.0))
    be = _backend(disturbance=d)
    calm = _backend()
    try:
        for _ in range(2):  # the second reset reuses the FGFDMExec (its IC keeps the last episode's state)
            be.reset([0], _init())
            f = be.fdm(0)
            assert f["atmosphere/wind-north-fps"] * 0.3048 == pytest.approx(wn, abs=1e-9)
            assert f["atmosphere/wind-east-fps"] * 0.3048 == pytest.approx(we, abs=1e-9)
            assert be.get("airspeed_mps")[0] == pytest.approx(250.0, abs=1e-6)
            assert abs(f["aero/beta-rad"]) < 1e-6 and f["attitude/psi-rad"] == pytest.approx(0.3, abs=1e-9)
            vn, ve = f["velocities/v-north-fps"] * 0.3048, f["velocities/v-east-fps"] * 0.3048
            assert vn == pytest.approx(250 * math.cos(0.3) + wn, abs=1e-6)
            assert ve == pytest.approx(250 * math.sin(0.3) + we, abs=1e-6)
        calm.reset([0], _init())
        t = be.get("thrust_n").copy()
        for _ in range(30):
            be.step(t, np.zeros(1), np.ones(1))
            calm.step(t, np.zeros(1), np.ones(1))
        assert be.get("wind_north_mps")[0] == pytest.approx(wn, abs=1e-9)
        assert be.get("wind_east_mps")[0] == pytest.approx(we, abs=1e-9)
        dn = be.get("north_m")[0] - calm.get("north_m")[0]
        de = be.get("east_m")[0] - calm.get("east_m")[0]
        assert math.hypot(dn - 30 * wn, de - 30 * we) < 0.01 * 30 * 15.0, (dn, de, 30 * wn, 30 * we)  # measured 0.3 m
    finally:
        be.close()
        calm.close()


def test_jsbsim_turbulence_statistics_and_seeds():
    """Milspec Dryden at 5 km, moderate, 4 aircraft x 1200 s: JSBSim's gust std and correlation times
    match MIL-F-8785C (the values the point mass uses) within 10 %; seeded runs repeat exactly, also
    on 2 workers, and a trial's gusts depend only on its own seed."""
    d = Disturbance(turbulence="moderate", seed=2)
    n, steps = 4, 1200
    be = _backend(n=n, disturbance=d, n_workers=2)
    try:
        be.reset(np.arange(n), _init(n, psi=0.0))
        g, v, h = [], [], []
        t = be.get("thrust_n").copy()
        for _ in range(steps):
            hh, vv, gam = be.get("altitude_m"), be.get("airspeed_mps"), be.get("flight_path_rad")
            be.step(t, np.zeros(n), np.cos(gam) + 2e-3 * (5000.0 - hh) - 2e-2 * vv * np.sin(gam))  # hold 5 km
            g.append([be.get(f).copy() for f in ("gust_north_mps", "gust_east_mps", "gust_down_mps")])
            v.append(be.get("airspeed_mps").copy())
            h.append(be.get("altitude_m").copy())
        assert (be._code == 0).all()
    finally:
        be.close()
    g = np.array(g)[20:]
    p = dryden_parameters(float(np.mean(h)), "moderate")
    taus = gust_correlation_times_s(float(np.mean(h)), float(np.mean(v)), "moderate")  # no wind: u north, v east
    for k, name in enumerate("uvw"):
        x = g[:, k, :]
        rho1 = float(np.mean(x[1:] * x[:-1]) / np.mean(x * x))
        assert float(x.std()) == pytest.approx(p["sigma_u_mps"], rel=0.10), f"{name}: std {x.std():.3f}"
        assert -1.0 / math.log(rho1) == pytest.approx(taus[k], rel=0.10), f"{name}: tau {-1 / math.log(rho1):.3f}"

    def short(n_workers, seeds):
        b = _backend(n=2, disturbance=d, n_workers=n_workers)
        try:
            b.seed_disturbance(np.arange(2), seeds)
            b.reset(np.arange(2), _init(2))
            out = []
            for _ in range(5):
                b.step(t[:2], np.zeros(2), np.ones(2))
                out.append(b.get("gust_down_mps").copy())
            return np.array(out)
        finally:
            b.close()

    a = short(1, [5, 6])
    assert np.array_equal(a, short(2, [5, 6])), "2 workers differ from in-process under turbulence"
    assert np.array_equal(a[:, 1], short(1, [9, 6])[:, 1]), "a trial's turbulence depends on another's seed"
    assert not np.array_equal(a[:, 0], short(1, [9, 6])[:, 0])
