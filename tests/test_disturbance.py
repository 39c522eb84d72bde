"""Wind, Dryden turbulence and the lagged twin on the point mass (harness.disturbance, pointmass_ext).

The calm-air default must stay the paper model bit for bit (the lead trains on it): the first
test replays a trajectory recorded before these options existed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.config import ConfigError, data_dir, load_aircraft
from harness.disturbance import Disturbance, dryden_parameters, gust_correlation_times_s
from harness.dynamics.pointmass import PointMassBackend, level_flight_thrust_n
from harness.envs.config import EnvConfig
from harness.envs.core import GoalCore
from tests.calm_baseline import FIXTURE, calm_trajectory, digest

AC = load_aircraft("f16")


def _init(n, v=250.0, h=5000.0, psi=0.0):
    psi = np.broadcast_to(np.asarray(psi, dtype=float), (n,)).copy()
    return dict(
        north_m=np.zeros(n),
        east_m=np.zeros(n),
        altitude_m=np.full(n, h),
        airspeed_mps=np.full(n, v),
        heading_rad=psi,
        flight_path_rad=np.zeros(n),
        fuel_kg=np.full(n, 1000.0),
    )


def _fly(b, steps, bank=0.0, nz=1.0, fields=("north_m", "east_m", "altitude_m", "airspeed_mps", "heading_rad")):
    t = b.get("thrust_n").copy()
    out = []
    for _ in range(steps):
        b.step(t, np.full(b.n, bank), np.full(b.n, nz))
        out.append(np.array([b.get(f).copy() for f in fields]))
    return np.array(out)


def test_calm_air_default_is_bit_identical():
    """Default env + backend reproduce the trajectory recorded before wind/turbulence/twin existed."""
    ref = np.load(FIXTURE)
    small = calm_trajectory(6, 300)
    assert digest(small) == str(ref["small_sha256"]), (
        f"calm-air trajectory changed: max |diff| {np.abs(small - ref['small']).max():.3e}"
    )
    assert digest(calm_trajectory(600, 60)) == str(ref["big_sha256"]), "calm-air parallel-kernel trajectory changed"
    # explicit calm options build the paper model too
    explicit = EnvConfig(disturbance=Disturbance(), twin="paper")
    assert explicit.backend_kwargs() == {}
    assert digest(calm_trajectory(6, 300, config=explicit)) == str(ref["small_sha256"])
    assert PointMassBackend(AC, n=2, disturbance=Disturbance(), twin="paper")._ext is None


def test_constant_wind_drifts_exactly_wind_times_time():
    """Zero bank, constant wind: same air-relative flight as calm air, ground track moved by W t."""
    wind = Disturbance(wind_mps=12.0, wind_from_deg=230.0)
    wn, we = (float(x) for x in wind.wind_ned_mps(5000.0))
    psi = np.array([0.0, 1.0, -2.0])
    calm = PointMassBackend(AC, n=3)
    windy = PointMassBackend(AC, n=3, disturbance=wind)
    for b in (calm, windy):
        b.reset(np.arange(3), _init(3, psi=psi))
    fields = ("north_m", "east_m", "altitude_m", "airspeed_mps", "air_heading_rad", "fuel_kg")
    a, w = _fly(calm, 100, fields=fields), _fly(windy, 100, fields=fields)
    t = np.arange(1, 101)[:, None]
    np.testing.assert_allclose(
        w[:, 0] - a[:, 0], np.broadcast_to(wn * t, (100, 3)), atol=1e-6, rtol=0, err_msg="north drift != W_N t"
    )
    np.testing.assert_allclose(
        w[:, 1] - a[:, 1], np.broadcast_to(we * t, (100, 3)), atol=1e-6, rtol=0, err_msg="east drift != W_E t"
    )
    assert np.array_equal(w[:, 2:], a[:, 2:]), "air-relative states differ from calm air"
    # the reported heading is the ground track
    v = windy.get("airspeed_mps")
    track = np.arctan2(v * np.sin(psi) + we, v * np.cos(psi) + wn)
    np.testing.assert_allclose(windy.get("heading_rad"), track, atol=1e-12)
    np.testing.assert_allclose(windy.get("wind_north_mps"), wn, atol=1e-12)


def test_shear_sets_the_wind_at_the_flight_altitude():
    """Level flight at 8 km with 2 m/s per km of shear above 5 km: drift (w + 6 m/s) t."""
    d = Disturbance(wind_mps=10.0, wind_from_deg=270.0, shear_mps_per_km=2.0)
    b = PointMassBackend(AC, n=1, disturbance=d)
    b.reset([0], _init(1, h=8000.0))
    calm = PointMassBackend(AC, n=1)
    calm.reset([0], _init(1, h=8000.0))
    out, ref = _fly(b, 50), _fly(calm, 50)
    # level flight: no climb, so no dW/dt; only the drift of a 16 m/s westerly
    np.testing.assert_allclose(out[-1, 1] - ref[-1, 1], 16.0 * 50, atol=1e-6)
    np.testing.assert_allclose(out[-1, 2], ref[-1, 2], atol=1e-9)


def hold_altitude_n(b, h0: float) -> np.ndarray:
    """Load-factor command holding altitude ``h0`` (PD on altitude and climb rate), wings level."""
    h, v, gam = b.get("altitude_m"), b.get("airspeed_mps"), b.get("flight_path_rad")
    return np.cos(gam) + 2e-3 * (h0 - h) - 2e-2 * v * np.sin(gam)


def test_turbulence_statistics_match_dryden():
    """64 aircraft x 1500 s at 5 km: gust std and correlation times within 10 % of MIL-F-8785C Dryden."""
    n, steps = 64, 1500
    b = PointMassBackend(AC, n=n, disturbance=Disturbance(turbulence="moderate", seed=11))
    b.reset(np.arange(n), _init(n))
    g, v, h = [], [], []
    t = b.get("thrust_n").copy()
    for _ in range(steps):
        b.step(t, np.zeros(n), hold_altitude_n(b, 5000.0))
        g.append([b.get(f).copy() for f in ("gust_north_mps", "gust_east_mps", "gust_down_mps")])
        v.append(b.get("airspeed_mps").copy())
        h.append(b.get("altitude_m").copy())
    assert (b._code == 0).all()
    g = np.array(g)[100:]  # (steps, 3, n): drop the start-up (filters start at 0, as JSBSim's)
    d = dryden_parameters(float(np.mean(h)), "moderate")
    taus = gust_correlation_times_s(float(np.mean(h)), float(np.mean(v)), "moderate")  # u north (no wind), v east, w
    for k, (name, sigma, tau) in enumerate(
        zip(("u", "v", "w"), (d["sigma_u_mps"], d["sigma_v_mps"], d["sigma_w_mps"]), taus)
    ):
        x = g[:, k, :]
        std = float(x.std())
        rho1 = float(np.mean(x[1:] * x[:-1]) / np.mean(x * x))
        tau_est = -1.0 / math.log(rho1)
        assert std == pytest.approx(sigma, rel=0.10), f"{name}: std {std:.3f} vs Dryden {sigma:.3f} m/s"
        assert tau_est == pytest.approx(tau, rel=0.10), f"{name}: correlation time {tau_est:.3f} vs {tau:.3f} s"


def test_seeded_turbulence_is_bitwise_reproducible():
    """Same seed: identical runs; per-trial seeds give a trial the same flight alone or in a batch."""
    d = Disturbance(wind_mps=8.0, wind_from_deg=45.0, turbulence="severe", seed=3)

    def run(n, seeds=None, steps=60):
        b = PointMassBackend(AC, n=n, disturbance=d)
        if seeds is not None:
            b.seed_disturbance(np.arange(n), seeds)
        b.reset(np.arange(n), _init(n))
        return _fly(b, steps, bank=0.2, nz=1.02)

    a, b_ = run(4), run(4)
    assert np.array_equal(a, b_)
    assert not np.array_equal(a, run(4, seeds=[1, 2, 3, 4]))
    alone = run(1, seeds=[42])
    batch = run(5, seeds=[7, 8, 9, 42, 10])
    assert np.array_equal(alone[:, :, 0], batch[:, :, 3]), "a seeded trial differs alone and in a batch"
    big = run(520, seeds=np.arange(520) + 35, steps=20)  # the parallel kernel
    assert np.array_equal(big[:, :, 7], run(1, seeds=[42], steps=20)[:, :, 0])
    assert not np.array_equal(a[:, :, 0], a[:, :, 1]), "aircraft share one random stream"


def _lagged(**twin):
    pm = dataclasses.replace(AC.pointmass, twin=twin)
    return dataclasses.replace(AC, pointmass=pm)


def test_lagged_twin_bank_and_load_factor_respond_first_order():
    ac = _lagged(bank_time_constant_s=0.7, load_factor_time_constant_s=0.4)
    b = PointMassBackend(ac, n=1, twin="lagged")
    b.reset([0], _init(1))
    t = b.get("thrust_n").copy()
    b.step(t, np.array([0.5]), np.array([1.5]))
    assert b.get("bank_rad")[0] == pytest.approx(0.5 * (1 - math.exp(-1 / 0.7)), rel=1e-12)
    assert b.get("load_factor")[0] == pytest.approx(1 + 0.5 * (1 - math.exp(-1 / 0.4)), rel=1e-12)
    b.step(t, np.array([0.5]), np.array([1.5]))
    assert b.get("bank_rad")[0] == pytest.approx(0.5 * (1 - math.exp(-2 / 0.7)), rel=1e-12)
    # the paper twin turns at once: the lagged one is behind in heading
    p = PointMassBackend(AC, n=1)
    p.reset([0], _init(1))
    q = PointMassBackend(ac, n=1, twin="lagged")
    q.reset([0], _init(1))
    for _ in range(5):
        for be in (p, q):
            be.step(t, np.array([0.5]), np.array([1 / math.cos(0.5)]))
    assert 0 < q.get("heading_rad")[0] < p.get("heading_rad")[0]


def test_lagged_twin_stall_limit_and_mach_drag_rise():
    ac = _lagged(cl_max=1.2, drag_rise_mach=0.8, drag_rise_cd_per_mach=0.08, drag_rise_mach_max=1.1)
    # CLmax: at 120 m/s and 10 km a 4 g command gets n = q S CLmax / W
    b = PointMassBackend(ac, n=1, twin="lagged")
    b.reset([0], _init(1, v=120.0, h=10_000.0))
    b.step(b.get("thrust_n").copy(), np.zeros(1), np.array([4.0]))
    from harness.atmosphere import G0_MPS2, isa

    rho = float(isa(b.get("altitude_m")[0])["density_kgpm3"][0])
    v = float(b.get("airspeed_mps")[0])
    n_stall = 0.5 * rho * v * v * AC.pointmass.wing_area_m2 * 1.2 / (b.get("mass_kg")[0] * G0_MPS2)
    assert 1.0 < b.get("load_factor")[0] == pytest.approx(n_stall, rel=0.02)
    # drag rise: at Mach 0.95 the lagged twin decelerates faster than the paper twin at the same thrust
    fast = []
    for twin_ac, mode in ((AC, "paper"), (ac, "lagged")):
        be = PointMassBackend(twin_ac, n=1, twin=mode)
        be.reset([0], _init(1, v=300.0, h=8000.0))
        t = level_flight_thrust_n(AC.pointmass, [8000.0], [300.0], [1000.0])
        be.step(t, np.zeros(1), np.ones(1))
        fast.append(be.get("airspeed_mps")[0])
    assert fast[1] < fast[0] - 0.5


def test_lagged_twin_needs_the_table_and_bad_options_are_config_errors():
    bare = dataclasses.replace(AC, pointmass=dataclasses.replace(AC.pointmass, twin={}))
    with pytest.raises(ConfigError, match="calibrate"):
        PointMassBackend(bare, n=1, twin="lagged")
    with pytest.raises(ConfigError, match="twin"):
        PointMassBackend(AC, n=1, twin="fancy")
    with pytest.raises(ConfigError, match="wind_mps"):
        PointMassBackend(AC, n=1, disturbance={"wind_mps": -3.0})


def test_env_flies_in_wind_and_turbulence():
    """The env passes [env.disturbance] and twin to the backend; the observation stays finite."""
    from harness.envs.goal_env import make_env_config
    from harness.envs.missions import Mission

    cfg = make_env_config({"disturbance": {"wind_mps": 15.0, "wind_from_deg": 90.0, "turbulence": "light"}})
    core = GoalCore(cfg, n=4)
    assert core.backend._ext is not None
    core.reset_indices(np.arange(4), [Mission(((60_000.0, 0.0, 5000.0),))] * 4)
    for _ in range(50):
        core.step(np.ones((4, 3), np.int64))
    assert np.isfinite(core.obs).all()
    assert (core.backend.get("east_m") < -600).all(), "an easterly (from 90 deg) must push the aircraft west"


def test_twin_fit_helpers_recover_known_values(tmp_path):
    """calibrate --twin's pieces: first-order fit, drag-rise fit, the staircases, writing [pointmass.twin]."""
    import shutil

    from harness import calibrate_twin as ct

    cmd = np.array([ct.bank_staircase(k * ct.DT_S) for k in range(400)])
    assert math.degrees(ct.bank_staircase(3.5)) == pytest.approx(30.0) and ct.bank_staircase(19.5) == 0.0
    assert ct.nz_staircase(2.2) == pytest.approx(1.5) and ct.nz_staircase(30.0) == pytest.approx(1.0)
    y = ct.first_order(cmd, 0.0, 0.61) + 0.002 * np.sin(np.arange(400))
    tau, rms = ct.fit_time_constant([(cmd, y, 0.0)])
    assert tau == pytest.approx(0.61, rel=0.01) and rms < 0.003
    s_m2, cd0, k = 27.87, 0.022, 0.138
    pts = []
    for mach in np.linspace(0.62, 0.92, 25):
        q, m = 20_000.0, 9000.0
        cl = m * 9.80665 / (q * s_m2)
        pts.append(
            {
                "mach": mach,
                "qbar_pa": q,
                "n": 1.0,
                "mass_kg": m,
                "drag_n": q * s_m2 * (cd0 + k * cl * cl + 0.09 * max(mach - 0.81, 0.0)),
            }
        )
    m0, kcd, rms = ct.fit_drag_rise(pts, s_m2, cd0, k)
    assert m0 == pytest.approx(0.81, abs=0.006) and kcd == pytest.approx(0.09, rel=0.05) and rms < 0.01
    f = tmp_path / "f16.toml"
    shutil.copy(data_dir("aircraft") / "f16.toml", f)
    twin = {
        "bank_time_constant_s": 0.5,
        "load_factor_time_constant_s": 0.3,
        "cl_max": 1.3,
        "drag_rise_mach": 0.8,
        "drag_rise_cd_per_mach": 0.09,
        "drag_rise_mach_max": 1.1,
    }
    ct.write_twin({"twin": twin}, "f16", f)
    ct.write_twin({"twin": dict(twin, cl_max=1.25)}, "f16", f)  # replaces, never duplicates
    assert load_aircraft(f).pointmass.twin["cl_max"] == 1.25
    assert f.read_text().count("[pointmass.twin]") == 1
    assert load_aircraft(f).pointmass.cd0 == AC.pointmass.cd0  # the paper twin's numbers untouched
