"""The JSBSim backend: autopilot step responses, the point-mass twin, divergence, determinism, workers.

Reference condition: trimmed level flight at 5 km, 250 m/s, heading north. Settling
bounds are the measured values of docs/jsbsim.md ("Autopilot step responses") plus margin.
Failures print expected vs actual.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.atmosphere import G0_MPS2
from harness.calibrate import twin_check, updraft_response
from harness.config import load_aircraft
from harness.disturbance import Disturbance
from harness.dynamics import STATE_FIELDS, Divergence, make_backend
from harness.dynamics.autopilot import AIR_RATE_PROPS, GYRO_RATE_PROPS
from harness.dynamics.jsbsim_backend import JSBSimBackend

pytestmark = pytest.mark.jsbsim

AC = load_aircraft("f16")
DT_S = 0.05  #: agent step of the response tests (6 JSBSim frames)

#: Documented settling times (docs/jsbsim.md table 3.6: measured 1.90 s / 1.45 s / 0.45 s) with margin.
BANK_45_SETTLE_S = 2.5  #: bank step 0 -> 45 deg into 2 deg of the command
NZ_STEP_SETTLE_S = 2.0  #: load-factor step 1 -> 2 g (wings level) into 0.1 g of the target
TURN_ENTRY_NZ_SETTLE_S = 1.0  #: load factor of a 45-deg turn entry (with the bank step) into 0.1 g
#: Documented twin tolerances after the 60 s sequence of harness.calibrate.twin_sequence (docs/jsbsim.md
#: 5.3: measured -0.96 m/s, -8.9 m, -0.0046 rad, 186 m at 5 km / 250 m/s).
TWIN_AIRSPEED_TOL_MPS, TWIN_ALTITUDE_TOL_M, TWIN_HEADING_TOL_RAD, TWIN_POSITION_TOL_M = 3.0, 50.0, 0.02, 400.0


def init(
    n: int = 1,
    h: float = 5_000.0,
    v: float = 250.0,
    psi: float = 0.0,
    north: float = 0.0,
    east: float = 0.0,
    fuel: float = 1_500.0,
) -> dict[str, np.ndarray]:
    vals = dict(
        north_m=north, east_m=east, altitude_m=h, airspeed_mps=v, heading_rad=psi, flight_path_rad=0.0, fuel_kg=fuel
    )
    return {k: np.full(n, x, dtype=np.float64) for k, x in vals.items()}


def check(name: str, expected: float, actual: float, tol: float) -> None:
    assert abs(actual - expected) <= tol, f"{name}: expected {expected!r} +- {tol}, actual {actual!r}"


def settle_time_s(t: np.ndarray, x: np.ndarray, target: float, tol: float) -> float:
    """Time after which |x - target| stays within tol."""
    bad = np.flatnonzero(np.abs(x - target) > tol)
    return float(t[bad[-1] + 1]) if len(bad) else 0.0


@pytest.fixture(scope="module")
def fast():
    be = JSBSimBackend(AC, n=1, agent_dt_s=DT_S)
    yield be
    be.close()


def fly(be, seconds: float, thrust_n=None, bank_rad=0.0, load_factor=1.0, **kw):
    """Reset at ``init(**kw)`` and hold constant commands; returns (t, state rows by field, codes)."""
    be.reset(np.arange(be.n), init(be.n, **kw))
    t = be.get("thrust_n").copy() if thrust_n is None else np.full(be.n, thrust_n)
    rows, codes = [], []
    for _ in range(int(round(seconds / be.agent_dt_s))):
        codes.append(be.step(t, np.full(be.n, bank_rad), np.full(be.n, load_factor)).copy())
        rows.append({k: be.get(k).copy() for k in STATE_FIELDS})
    time_s = be.agent_dt_s * np.arange(1, len(rows) + 1)
    return time_s, {k: np.array([r[k][0] for r in rows]) for k in STATE_FIELDS}, np.array(codes)


def test_reset_is_trimmed_level_flight(fast):
    fast.reset(np.array([0]), init(north=5_000.0, east=-3_000.0, psi=0.5))
    s = {k: float(fast.get(k)[0]) for k in STATE_FIELDS}
    for k, exp, tol in (
        ("north_m", 5_000.0, 1e-6),
        ("east_m", -3_000.0, 1e-6),
        ("altitude_m", 5_000.0, 1e-3),
        ("airspeed_mps", 250.0, 1e-3),
        ("heading_rad", 0.5, 1e-4),
        ("flight_path_rad", 0.0, 1e-3),
        ("bank_rad", 0.0, 1e-4),
        ("load_factor", 1.0, 0.01),
        ("fuel_kg", 1_500.0, 1e-6),
    ):
        check(k, exp, s[k], tol)
    assert 5_000 < s["thrust_n"] < 40_000, f"trim thrust {s['thrust_n']} N outside the plausible range"
    check("mass_kg = empty + fuel", AC.pointmass.mass_empty_kg + 1_500.0, s["mass_kg"], 1.0)


def test_bank_step_settles_and_holds(fast):
    phi = math.radians(45.0)
    t, s, codes = fly(fast, 10.0, bank_rad=phi, load_factor=1.0 / math.cos(phi))
    assert not codes.any()
    ts = settle_time_s(t, s["bank_rad"], phi, math.radians(2.0))
    assert ts <= BANK_45_SETTLE_S, f"bank settling: expected <= {BANK_45_SETTLE_S} s, actual {ts} s"
    err = np.degrees(np.abs(s["bank_rad"][t >= 5.0] - phi)).max()
    assert err <= 2.0, f"steady bank error: expected <= 2 deg, actual {err:.2f} deg"
    n_level = fast.fdm(0)["ap/n-level"]
    tn = settle_time_s(t, s["load_factor"], n_level / math.cos(phi), 0.1)
    assert tn <= TURN_ENTRY_NZ_SETTLE_S, f"turn-entry n settling: expected <= {TURN_ENTRY_NZ_SETTLE_S} s, actual {tn} s"


@pytest.mark.parametrize("n_cmd", [2.0, 0.5])
def test_load_factor_step_settles_and_holds(fast, n_cmd):
    t, s, codes = fly(fast, 4.0, load_factor=n_cmd)
    assert not codes.any()
    target = n_cmd * fast.fdm(0)["ap/n-level"]  # earth compensation: n_cmd = 1 is level flight
    ts = settle_time_s(t, s["load_factor"], target, 0.1)
    assert ts <= NZ_STEP_SETTLE_S, f"n step to {n_cmd}: settling expected <= {NZ_STEP_SETTLE_S} s, actual {ts} s"
    err = np.abs(s["load_factor"][t >= NZ_STEP_SETTLE_S] - target).max()
    assert err <= 0.1, f"steady load-factor error: expected <= 0.1 g, actual {err:.3f} g"


def test_thrust_command_is_delivered(fast):
    t, s, _ = fly(fast, 1.0, thrust_n=30_000.0)
    check("thrust after 1 s (N)", 30_000.0, float(s["thrust_n"][-1]), 300.0)
    _, s, _ = fly(fast, 1.0, thrust_n=1e7)  # above military power: clipped to the dry maximum
    assert 40_000 < s["thrust_n"][-1] < 60_000, f"military thrust at 5 km, M 0.78: got {s['thrust_n'][-1]} N"


def test_level_turn_rate_matches_closed_form_and_twin():
    phi = math.radians(45.0)
    rates = {}
    for name in ("jsbsim", "pointmass"):
        be = make_backend(name, AC, n=1)
        t, s, codes = fly(be, 30.0, bank_rad=phi, load_factor=1.0 / math.cos(phi))
        be.close()
        assert not codes.any()
        psi = np.unwrap(s["heading_rad"])
        rates[name] = (psi[-1] - psi[9]) / (t[-1] - t[9])  # steady part, 10-30 s
        v = s["airspeed_mps"][9:].mean()
        closed = G0_MPS2 * math.tan(phi) / v
        assert abs(rates[name] / closed - 1) <= 0.10, (
            f"{name} turn rate: expected {closed:.5f} rad/s +-10 %, actual {rates[name]:.5f}"
        )
    assert abs(rates["jsbsim"] / rates["pointmass"] - 1) <= 0.10, (
        f"turn rates: pointmass {rates['pointmass']:.5f}, jsbsim {rates['jsbsim']:.5f}"
    )


def test_twin_agrees_after_60_s():
    d = twin_check(AC)
    for key, tol in (
        ("airspeed_diff_mps", TWIN_AIRSPEED_TOL_MPS),
        ("altitude_diff_m", TWIN_ALTITUDE_TOL_M),
        ("heading_diff_rad", TWIN_HEADING_TOL_RAD),
        ("position_diff_m", TWIN_POSITION_TOL_M),
    ):
        assert abs(d[key]) <= tol, f"twin check {key}: expected |jsbsim - pointmass| <= {tol}, actual {d[key]:.4f}"


def test_dive_into_ground_diverges_and_freezes():
    be = JSBSimBackend(AC, n=1)
    t, s, codes = fly(be, 30.0, load_factor=0.0, h=800.0)
    hit = np.flatnonzero(codes[:, 0])
    assert len(hit), f"no divergence in 30 s of zero-g from 800 m; final altitude {s['altitude_m'][-1]:.1f} m"
    code = Divergence(int(codes[hit[0], 0]))
    assert code == Divergence.GROUND and code.reason.label == "ground" and code.detail == "ground", (
        f"expected GROUND, actual {code!r}"
    )
    frozen = be.state().fields
    assert be.step(np.ones(1), np.zeros(1), np.ones(1))[0] == Divergence.GROUND
    for k in STATE_FIELDS:
        assert np.isfinite(frozen[k]).all() and be.get(k)[0] == frozen[k][0], f"{k} changed after divergence"
    be.reset(np.array([0]), init())
    assert be.step(be.get("thrust_n").copy(), np.zeros(1), np.ones(1))[0] == Divergence.OK, (
        "reset must clear divergence"
    )
    be.close()


def test_overload_limit_diverges():
    ac = dataclasses.replace(AC, jsbsim={**AC.jsbsim, "load_factor_max": 3.0})
    be = JSBSimBackend(ac, n=1)
    _, _, codes = fly(be, 5.0, load_factor=4.0)
    be.close()
    assert Divergence.OVERLOAD in codes[:, 0], (
        f"a 4 g pull with a 3 g limit must end OVERLOAD, codes {set(codes[:, 0])}"
    )


def test_updraft_step_loads_the_airframe_as_the_sharp_edged_gust_formula():
    """The linear gust load on the f16 (README, robustness; reports/robustness/gust_loads.py).

    A vertical gust w changes the angle of attack by w / V at once and the load factor by the
    sharp-edged-gust load dn = q S CL_alpha (w / V) / W (CL_alpha from two trimmed flights at 1 and
    2 g), before the autopilot answers. The point mass commands n, so its gusts never load it.
    Measured: dalpha = w / V to 0.1 %, dn 0.50 g against 0.54 g from the formula (CL_alpha 3.95 per rad).
    """
    r = updraft_response(AC, updraft_mps=5.0)
    check("trimmed CL_alpha of the f16 (1/rad)", 4.0, r["cl_alpha_per_rad"], 0.6)  # about 0.07 per deg for an F-16
    w_over_v = 5.0 / r["airspeed_mps"]
    check("angle-of-attack jump (rad)", w_over_v, r["alpha_jump_rad"], 0.002 * w_over_v)
    gust_load = r["qs_per_w"] * r["cl_alpha_per_rad"] * w_over_v
    check("load-factor jump (g)", gust_load, r["load_jump_g"], 0.15 * gust_load)


def _severe_level_flight(
    rate_gyros: str, seconds: float, seed: int = 0, wind_mps: float = 0.0
) -> dict[str, np.ndarray]:
    """Level flight (5 km, 250 m/s, heading north, held commands) in severe turbulence, frame by frame.

    ``wind_mps``: a steady wind from the west as well (the robustness evaluations' 270 deg).

    Returns, after each JSBSim frame: ``n``, the body pitch rate ``q_body`` (``velocities/q-rad_sec``),
    JSBSim's turbulence pitch rotation ``q_turb``, the f16 FCS's pitch-rate input divided by its gain
    6.2 (``fcs/pitch-rate-norm``) and, with body gyros, the gyro ``q_gyro``.
    """
    ac = dataclasses.replace(AC, jsbsim={**AC.jsbsim, "rate_gyros": rate_gyros})
    be = JSBSimBackend(
        ac,
        n=1,
        agent_dt_s=float(ac.jsbsim["dt_s"]),
        disturbance=Disturbance(wind_mps=wind_mps, wind_from_deg=270.0, turbulence="severe"),
    )
    out: dict[str, list[float]] = {k: [] for k in ("n", "q_body", "q_turb", "q_fcs", "q_gyro")}
    try:
        be.seed_disturbance(np.array([0]), [seed])
        be.reset(np.array([0]), init())
        thrust = be.get("thrust_n").copy()
        for _ in range(int(round(seconds / be.agent_dt_s))):
            be.step(thrust, np.zeros(1), np.ones(1))
            fdm = be.fdm(0)
            out["n"].append(fdm["ap/n-measured"])
            out["q_body"].append(fdm["velocities/q-rad_sec"])
            out["q_turb"].append(fdm["atmosphere/q-turb-rad_sec"])
            out["q_fcs"].append(fdm["fcs/pitch-rate-norm"] / 6.2)  # f16.xml: pure_gain 6.2 on the pitch rate
            if rate_gyros == "body":
                out["q_gyro"].append(fdm[GYRO_RATE_PROPS[1]])
    finally:
        be.close()
    return {k: np.array(v) for k, v in out.items()}


def test_rate_gyros_sense_the_airframe_not_the_turbulent_air():
    """The f16's FCS reads a rate gyro: last frame's body pitch rate, not JSBSim's rate against the air.

    JSBSim's air rate is the body rate less its turbulence's rotation (FGAuxiliary), which in severe
    turbulence is 0.13-0.19 rad/s std; the wheel's f16 feeds it to its pitch loop, which then turns
    the aircraft with the air (docs/jsbsim.md, section 2, "Rate quirk"). Body gyros add that rotation back.
    """
    body = _severe_level_flight("body", 5.0)
    assert np.std(body["q_turb"]) > 0.08, "no turbulence rotation to test against"
    # the systems run before FGAuxiliary: each frame's gyro reads the previous frame's body rate
    assert np.allclose(body["q_gyro"][1:], body["q_body"][:-1], rtol=0.0, atol=1e-9), "gyro != last body rate"
    assert np.allclose(body["q_fcs"], body["q_gyro"], rtol=0.0, atol=1e-9), "the f16 FCS does not read the gyro"
    air = _severe_level_flight("air", 5.0)
    miss = air["q_fcs"][1:] - air["q_body"][:-1]  # the FCS reads (body - turbulence) rate
    assert np.allclose(miss, -air["q_turb"][:-1], rtol=0.0, atol=1e-9), "air rates are not body - turbulence"


def test_body_gyros_hold_the_airframe_and_its_gust_loads_in_severe_turbulence():
    """Held level flight in severe turbulence across a 10 m/s wind: air rates turn the f16 with the air.

    JSBSim turns its turbulence rotation by the wind's azimuth: flying north in a west wind its body
    pitch axis carries 0.19 rad/s std (0.13 flying east or in still air), and the air-rate pitch
    loop follows it. Measured over 60 s (docs/jsbsim.md, section 2, "Rate quirk";
    reports/robustness/gust_loads.py): n std 0.96-1.04 g, body pitch rate 0.19 rad/s with air
    rates; 0.46-0.50 g and 0.05 rad/s with body gyros, near JSBSim's linear gusts alone (0.38-0.42 g).
    Over 20 s here.
    """
    air, body = (_severe_level_flight(g, 20.0, wind_mps=10.0) for g in ("air", "body"))
    assert np.std(air["q_turb"]) > 0.15, "expected the roll-gust process on the pitch axis (0.18 rad/s)"
    assert np.std(air["q_body"]) > 0.8 * np.std(air["q_turb"]), "air rates: the airframe turns with the air"
    assert np.std(body["q_body"]) < 0.4 * np.std(body["q_turb"]), "body gyros: the airframe holds its rotation"
    n_air, n_body = float(np.std(air["n"])), float(np.std(body["n"]))
    assert 0.3 < n_body < 0.65 < 0.8 < n_air, f"n std {n_body:.2f} g with body gyros, {n_air:.2f} g with air rates"


def test_calm_air_model_is_the_same_for_both_rate_gyros():
    """Without turbulence the two settings fly the very same XML (so calm-air results did not move)."""
    texts = {}
    for gyros in ("body", "air"):
        ac = dataclasses.replace(AC, jsbsim={**AC.jsbsim, "rate_gyros": gyros})
        for disturbance in (Disturbance(), Disturbance(wind_mps=10.0), Disturbance(turbulence="light")):
            be = JSBSimBackend(ac, n=1, disturbance=disturbance)
            md = be._md
            assert md is not None
            root = md.path / "aircraft" / md.model
            texts[gyros, disturbance.turbulence, disturbance.wind_mps] = (root / f"{md.model}.xml").read_text() + (
                root / "Systems" / "uav_autopilot.xml"
            ).read_text()
            be.close()
    assert texts["body", "none", 0.0] == texts["air", "none", 0.0] == texts["air", "light", 0.0]
    assert texts["body", "none", 10.0] == texts["air", "none", 10.0]
    turbulent = texts["body", "light", 0.0]
    fcs = turbulent[turbulent.index("<flight_control") : turbulent.index("</flight_control>")]
    assert not any(p in fcs for p in AIR_RATE_PROPS) and all(g in fcs for g in GYRO_RATE_PROPS)
    aero = turbulent[turbulent.index("<aerodynamics") : turbulent.index("</aerodynamics>")]
    assert all(p in aero for p in AIR_RATE_PROPS), "aerodynamic damping must keep the air's rates"


def _episode(be, seconds: int = 25) -> np.ndarray:
    be.reset(np.arange(be.n), init(be.n, h=3_000.0, v=220.0))
    t0 = be.get("thrust_n").copy()
    rows = []
    for k in range(seconds):
        phi = np.full(be.n, math.radians(min(10.0 * k, 40.0)) if k < 15 else 0.0)
        be.step(t0 * 1.2, phi * (1 + 0.2 * np.arange(be.n)), 1.0 / np.cos(phi))
        rows.append(np.stack([be.get(f) for f in STATE_FIELDS]))
    return np.array(rows)


def test_same_inputs_same_trajectory():
    a, b = JSBSimBackend(AC, n=1), JSBSimBackend(AC, n=1)
    ta, tb = _episode(a), _episode(b)
    np.testing.assert_array_equal(ta, tb, err_msg="two fresh backends, same commands: trajectories differ")
    a.close()
    b.close()


def test_reset_reuse_equals_fresh_exec():
    reused, fresh = JSBSimBackend(AC, n=1), JSBSimBackend(AC, n=1, reuse_exec=False)
    _episode(reused), _episode(fresh)  # first episodes dirty the FGFDMExecs
    np.testing.assert_allclose(
        _episode(reused),
        _episode(fresh),
        rtol=0,
        atol=1e-9,
        err_msg="re-initialised FGFDMExec differs from a newly built one",
    )
    reused.close()
    fresh.close()


def test_two_workers_equal_in_process():
    inproc = JSBSimBackend(AC, n=2)
    pool = JSBSimBackend(AC, n=2, n_workers=2)
    assert pool.n_workers == 2
    procs = list(pool._pool.procs)
    np.testing.assert_array_equal(_episode(pool), _episode(inproc), err_msg="2-worker backend differs from in-process")
    pool.reset(np.array([1]), {k: v[:1] for k, v in init(1, h=4_000.0).items()})  # partial reset on worker 1
    check("partial reset altitude (m)", 4_000.0, float(pool.get("altitude_m")[1]), 1e-3)
    pool.close()
    inproc.close()
    assert all(p.poll() is not None for p in procs), "close() must stop the worker processes"


def test_jsbsim_is_silent(capfd):
    be = JSBSimBackend(AC, n=1)
    fly(be, 2.0)
    be.close()
    out, err = capfd.readouterr()
    assert out == "" and err == "", f"JSBSim printed to the console: {out[:200]!r} {err[:200]!r}"


def test_bad_agent_step_is_rejected():
    with pytest.raises(ValueError, match="whole number of JSBSim steps"):
        JSBSimBackend(AC, n=1, agent_dt_s=0.013)
