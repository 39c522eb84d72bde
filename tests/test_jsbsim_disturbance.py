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


def _rotary_gust_std_radps(sigma_w_fps: float, scale_ft: float, span_ft: float, airspeed_fps: float, dt_s: float):
    """Closed forms of the roll and pitch gust std (rad/s) at medium/high altitude (L_w >> span b).

    MIL-F-8785C sec. 3.7.2 (Dryden), one-sided spectra in spatial frequency Omega:
    Phi_p = sigma_w^2 / L_w 0.8 (pi L_w / 4b)^(1/3) / (1 + (4b Omega / pi)^2), so
    sigma_p = sigma_w sqrt(0.8 pi^2 / (8 L_w b)) (pi L_w / 4b)^(1/6); Phi_q = Omega^2 / (1 + (4b Omega / pi)^2) Phi_w
    with the Dryden Phi_w, integrated numerically. JSBSim's Milspec form (FGWinds.cpp eqs. 33-34,
    MIL-STD-1797A first order): sigma_p = 1.9 sigma_w / sqrt(L_w b) and q = (s / V) / (1 + 4b s / (pi V)) of a
    first-order w of time constant L_w / 2V, i.e. sigma_q = sigma_w sqrt(pi / (2 L_w b)); its Euler steps of
    dt_s inflate the variances by 1 / (1 - dt / 2 tau_p) and 1 / (1 - pi V dt / 8b).
    Returns ((dryden_p, dryden_q), (jsbsim_p, jsbsim_q)).
    """
    lw, b, v = scale_ft, span_ft, airspeed_fps
    dryden_p = sigma_w_fps * math.sqrt(0.8 * math.pi**2 / (8 * lw * b)) * (math.pi * lw / (4 * b)) ** (1 / 6)
    omega = np.logspace(-9, 4, 400_001)  # rad/ft
    phi_w = sigma_w_fps**2 * (lw / math.pi) * (1 + 3 * (lw * omega) ** 2) / (1 + (lw * omega) ** 2) ** 2
    phi_q = omega**2 / (1 + (4 * b * omega / math.pi) ** 2) * phi_w
    dryden_q = math.sqrt(float(np.sum(0.5 * (phi_q[1:] + phi_q[:-1]) * np.diff(omega))))
    tau_p = math.sqrt(lw * b) / 2.6 / v
    jsbsim_p = 1.9 * sigma_w_fps / math.sqrt(lw * b) / math.sqrt(1 - dt_s / (2 * tau_p))
    jsbsim_q = sigma_w_fps * math.sqrt(math.pi / (2 * lw * b)) / math.sqrt(1 - math.pi * v * dt_s / (8 * b))
    return (dryden_p, dryden_q), (jsbsim_p, jsbsim_q)


def test_jsbsim_rotary_gusts_against_their_closed_forms_and_mil_f_8785c():
    """Are JSBSim's rotary gusts the right size for the f16 (span 30 ft)? Severe, 5 km, 250 m/s, 60 s.

    JSBSim turns its p/q gust by the wind's azimuth psiw, then into body axes; undone here, the
    roll and pitch gust processes match JSBSim's own closed forms within 5 %. Against MIL-F-8785C's
    Dryden forms: the roll gust is within 5 % (measured 0.185 rad/s against 0.179), the pitch gust
    21 % larger (0.123 against 0.102 rad/s): JSBSim's first-order w (+17 %) and its 120 Hz steps (+5 %).
    """
    d = Disturbance(wind_mps=10.0, wind_from_deg=270.0, turbulence="severe")
    be = _backend(agent_dt_s=float(AC.jsbsim["dt_s"]), disturbance=d)  # one JSBSim frame a step
    rows = []
    try:
        be.seed_disturbance(np.array([0]), [3])
        be.reset([0], _init(psi=0.0))
        t = be.get("thrust_n").copy()
        props = ("p-turb-rad_sec", "q-turb-rad_sec", "r-turb-rad_sec", "psiw-rad")
        for _ in range(60 * 120):
            be.step(t, np.zeros(1), np.ones(1))
            f = be.fdm(0)
            rows.append(
                [f[f"atmosphere/{p}"] for p in props] + [f[f"attitude/{a}-rad"] for a in ("phi", "theta", "psi")]
            )
            rows[-1] += [f["velocities/vt-fps"], f["position/h-sl-ft"]]
    finally:
        be.close()
    r = np.array(rows)
    pqr_body, psiw = r[:, :3], r[:, 3]
    assert np.ptp(psiw) < 1e-9 and psiw[0] == pytest.approx(math.pi / 2, abs=1e-9), "wind towards the east"
    local = []
    for (phi, theta, psi), x in zip(r[:, 4:7], pqr_body):  # body -> local (NED): Rz(psi) Ry(theta) Rx(phi)
        cf, sf, ct, st, cp, sp = (
            math.cos(phi),
            math.sin(phi),
            math.cos(theta),
            math.sin(theta),
            math.cos(psi),
            math.sin(psi),
        )
        rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
        ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
        rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
        local.append(rz @ ry @ rx @ x)
    n_, e_ = np.array(local)[:, 0], np.array(local)[:, 1]
    c, s = np.cos(psiw), np.sin(psiw)  # FGWinds: N = c p_g + s q_g, E = -s p_g + c q_g
    p_g, q_g = c * n_ - s * e_, s * n_ + c * e_
    v_fps, h_m = float(np.mean(r[:, 7])), float(np.mean(r[:, 8])) * 0.3048
    sigma_w_fps = dryden_parameters(h_m, "severe")["sigma_w_mps"] / 0.3048
    (dryden_p, dryden_q), (jsbsim_p, jsbsim_q) = _rotary_gust_std_radps(
        sigma_w_fps, 1750.0, 30.0, v_fps, float(AC.jsbsim["dt_s"])
    )
    assert float(p_g.std()) == pytest.approx(jsbsim_p, rel=0.05), f"roll gust {p_g.std():.4f} rad/s"
    assert float(q_g.std()) == pytest.approx(jsbsim_q, rel=0.05), f"pitch gust {q_g.std():.4f} rad/s"
    assert float(p_g.std()) == pytest.approx(dryden_p, rel=0.05), f"roll gust {p_g.std():.4f}, Dryden {dryden_p:.4f}"
    assert 1.15 < float(q_g.std()) / dryden_q < 1.35, f"pitch gust {q_g.std():.4f}, Dryden {dryden_q:.4f}"
