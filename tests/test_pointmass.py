"""Physics of the 3-DoF point-mass backend against closed forms (flight.md).

Failures print expected vs actual with the tolerance used.
"""

import math

import numpy as np
import pytest

from harness.atmosphere import G0_MPS2, isa
from harness.config import load_aircraft
from harness.dynamics import Divergence, make_backend
from harness.dynamics.pointmass import PointMassBackend, level_flight_thrust_n

AC = load_aircraft("f16")


def _backend(n=1, **kw):
    return PointMassBackend(AC, n=n, **kw)


def _init(n=1, v=250.0, h=5000.0, psi=0.0, gam=0.0, fuel=1000.0):
    return dict(
        north_m=np.zeros(n),
        east_m=np.zeros(n),
        altitude_m=np.full(n, h),
        airspeed_mps=np.full(n, v),
        heading_rad=np.full(n, psi),
        flight_path_rad=np.full(n, gam),
        fuel_kg=np.full(n, fuel),
    )


def check(name, expected, actual, rel=None, abs_=None):
    ok = actual == pytest.approx(expected, rel=rel, abs=abs_)
    assert ok, f"{name}: expected {expected!r}, actual {actual!r} (rel={rel}, abs={abs_})"


def test_isa_reference_values():
    # ICAO standard atmosphere table values at geopotential altitude
    a = isa([0.0, 5000.0, 11000.0, 20000.0])
    for h, rho_ref, t_ref in zip(
        [0, 5000, 11000, 20000], [1.2250, 0.73612, 0.36392, 0.08803], [288.15, 255.65, 216.65, 216.65]
    ):
        i = [0, 5000, 11000, 20000].index(h)
        check(f"density at {h} m", rho_ref, a["density_kgpm3"][i], rel=2e-4)
        check(f"temperature at {h} m", t_ref, a["temperature_K"][i], rel=1e-6)


def test_steady_level_flight_holds():
    """n cos(phi) = cos(gamma) = 1 and T = D: speed, altitude and heading stay put."""
    t = level_flight_thrust_n(AC.pointmass, [5000.0], [250.0], [1000.0])
    b = _backend()
    b._p = b._p[:-2] + (0.0, 0.0)  # no fuel burn: constant mass, so T = D holds exactly
    b.reset([0], _init(fuel=1000.0))
    for _ in range(120):
        code = b.step(t, np.zeros(1), np.ones(1))
    assert code[0] == 0
    check("airspeed after 120 s", 250.0, b.get("airspeed_mps")[0], abs_=1e-6)
    check("altitude after 120 s", 5000.0, b.get("altitude_m")[0], abs_=1e-6)
    check("heading after 120 s", 0.0, b.get("heading_rad")[0], abs_=1e-12)
    check("distance flown", 250.0 * 120, b.get("north_m")[0], rel=1e-9)


@pytest.mark.parametrize("bank_deg", [30.0, 45.0, 60.0])
def test_level_coordinated_turn_rate_and_radius(bank_deg):
    """n = 1/cos(phi): turn rate g tan(phi)/V and radius V^2/(g tan(phi)) within 1 %."""
    v = 250.0
    phi = math.radians(bank_deg)
    b = _backend()
    b._p = b._p[:-2] + (0.0, 0.0)  # constant mass
    b.reset([0], _init(v=v))
    n = 1.0 / math.cos(phi)
    # thrust = drag at load factor n keeps the speed constant
    rho = isa(5000.0)["density_kgpm3"][0]
    pm = AC.pointmass
    qs = 0.5 * rho * v * v * pm.wing_area_m2
    mass = pm.mass_empty_kg + 1000.0
    drag = qs * pm.cd0 + pm.induced_drag_k * (n * mass * G0_MPS2) ** 2 / qs
    psi, east, north = [], [], []
    for _ in range(30):
        b.step(np.array([drag]), np.array([phi]), np.array([n]))
        psi.append(b.get("heading_rad")[0])
        north.append(b.get("north_m")[0])
        east.append(b.get("east_m")[0])
    rate = np.unwrap(psi)[-1] / 30.0
    check("turn rate (rad/s)", G0_MPS2 * math.tan(phi) / v, rate, rel=0.01)
    # circle centre is at (0, R) for a right turn starting northbound at the origin
    r_expected = v * v / (G0_MPS2 * math.tan(phi))
    radius = np.hypot(np.array(north), np.array(east) - r_expected)
    check("turn radius (m)", r_expected, radius.mean(), rel=0.01)
    check("altitude (m)", 5000.0, b.get("altitude_m")[0], abs_=1e-6)
    check("airspeed (m/s)", v, b.get("airspeed_mps")[0], abs_=1e-6)


def test_energy_relation():
    """d/dt(V^2/(2g) + z) = (T - D) V / (m g): integrate the right side along a manoeuvre."""
    b = _backend(substep_s=0.05)
    b._p = b._p[:-2] + (0.0, 0.0)
    b.reset([0], _init())
    pm = AC.pointmass
    mass = pm.mass_empty_kg + 1000.0
    e0 = 250.0**2 / (2 * G0_MPS2) + 5000.0
    work = 0.0
    thrust, bank, nz = np.array([40_000.0]), np.array([0.5]), np.array([1.6])

    def specific_excess_power():
        """(T - D) V / (m g) at the current state."""
        v, h = b.get("airspeed_mps")[0], b.get("altitude_m")[0]
        rho = isa(h)["density_kgpm3"][0]
        qs = 0.5 * rho * v * v * pm.wing_area_m2
        d = qs * pm.cd0 + pm.induced_drag_k * (nz[0] * mass * G0_MPS2) ** 2 / qs
        return (b.get("thrust_n")[0] - d) * v / (mass * G0_MPS2)

    b._thrust[:] = thrust  # the delivered thrust (below the available limit at 5 km)
    prev = specific_excess_power()
    for _ in range(40):
        b.step(thrust, bank, nz)
        cur = specific_excess_power()
        work += 0.5 * (prev + cur) * 1.0  # trapezoid over the 1 s step
        prev = cur
    v, h = b.get("airspeed_mps")[0], b.get("altitude_m")[0]
    e1 = v * v / (2 * G0_MPS2) + h
    check("energy height change (m)", work, e1 - e0, rel=0.01)
    assert abs(e1 - e0) > 100.0, "manoeuvre must change the energy noticeably for the test to mean anything"


@pytest.mark.parametrize("integrator,order", [("rk4", 4), ("euler", 1)])
def test_integrator_converges_at_its_order(integrator, order):
    """Halving the substep divides the error by 2^order (reference: RK4 at 1/64 s)."""

    def final_state(sub, integ):
        b = _backend(substep_s=sub, integrator=integ)
        b.reset([0], _init(v=200.0))
        for _ in range(20):
            b.step(np.array([60_000.0]), np.array([1.0]), np.array([2.5]))
        return np.array([b.get(k)[0] for k in ("north_m", "east_m", "altitude_m", "airspeed_mps")])

    ref = final_state(1 / 64, "rk4")
    subs = [1.0, 0.5, 0.25] if integrator == "rk4" else [0.1, 0.05, 0.025]
    errs = [np.abs(final_state(s, integrator) - ref).max() for s in subs]
    ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
    for r in ratios:
        check(f"{integrator} error ratio per halving (errors {errs})", 2.0**order, r, rel=0.25)


def test_nonfinite_and_envelope_reported_not_returned():
    b = _backend(n=3)
    b.reset(np.arange(3), _init(n=3, v=250.0))
    # aircraft 0: healthy; 1: zero thrust in a steep climb -> airspeed below the envelope;
    # 2: NaN command -> non-finite
    for _ in range(200):
        code = b.step(np.array([20_000.0, 0.0, np.nan]), np.array([0.0, 0.0, 0.0]), np.array([1.0, 4.0, 1.0]))
    assert code[0] == Divergence.OK
    assert code[1] in (Divergence.AIRSPEED, Divergence.FLIGHT_PATH)
    assert code[2] == Divergence.NON_FINITE
    for k in ("north_m", "airspeed_mps", "altitude_m"):
        assert np.all(np.isfinite(b.get(k))), f"{k} must stay finite: {b.get(k)}"


@pytest.mark.parametrize("load_factor", [1e3, 1e6, -1e6, 1e9, 1e300])
def test_extreme_commands_end_diverged_not_in_an_error(load_factor):
    # |n| >= 1e6 used to drive V through 0 inside the step: ZeroDivisionError in the kernel
    b = _backend(n=2)
    b.reset(np.arange(2), _init(n=2))
    code = b.step(np.array([3e4, 1e12]), np.array([0.0, 1e9]), np.array([load_factor, load_factor]))
    assert np.all(code != Divergence.OK), f"n={load_factor}: codes {code}, expected a divergence for both aircraft"
    for k in ("north_m", "east_m", "altitude_m", "airspeed_mps", "heading_rad", "flight_path_rad", "fuel_kg"):
        assert np.all(np.isfinite(b.get(k))), f"n={load_factor}: {k} = {b.get(k)} must stay finite"


KERNELS = {
    "paper-rk4": {},
    "paper-euler": {"integrator": "euler"},
    "lagged-twin": {"twin": "lagged"},
    "wind-turbulence": {"disturbance": {"wind_mps": 10.0, "wind_from_deg": 90.0, "turbulence": "severe"}},
}


@pytest.mark.parametrize("kernel", KERNELS, ids=list(KERNELS))
@pytest.mark.parametrize("load_factor", [1e6, -1e6, 1e300, math.inf, math.nan])
def test_every_kernel_survives_extreme_commands(kernel, load_factor):
    """The paper kernel and the opt-in one (harness/dynamics/pointmass_ext.py: lagged twin, wind, turbulence)
    share the guard: five steps of absurd commands raise nothing, every code is a Divergence, the state stays
    finite, and a non-finite command is NON_FINITE."""
    from harness.disturbance import as_disturbance

    opts = dict(KERNELS[kernel])
    if "disturbance" in opts:
        opts["disturbance"] = as_disturbance(opts["disturbance"])
    b = _backend(n=2, **opts)
    b.reset(np.arange(2), _init(n=2))
    for _ in range(5):
        code = b.step(np.array([3e4, 1e12]), np.array([0.0, 1e9]), np.full(2, load_factor))
        assert {int(c) for c in code} <= {int(d) for d in Divergence}, code
        for k in ("north_m", "east_m", "altitude_m", "airspeed_mps", "heading_rad", "flight_path_rad", "fuel_kg"):
            assert np.all(np.isfinite(b.get(k))), f"{kernel}, n={load_factor}: {k} = {b.get(k)} must stay finite"
    if not math.isfinite(load_factor):
        assert np.all(code == Divergence.NON_FINITE), code


def test_ground_is_flagged_before_the_envelope():
    b = _backend()
    b.reset([0], _init(h=50.0, gam=-0.3))
    code = b.step(np.array([3e4]), np.zeros(1), np.ones(1))
    assert code[0] == Divergence.GROUND, (
        f"a 250 m/s dive from 50 m must hit the ground, got {Divergence(int(code[0]))!r}"
    )
    assert b.get("altitude_m")[0] < 0.0


def test_fuel_burn_and_thrust_limits():
    b = _backend()
    b.reset([0], _init(h=10_000.0, fuel=5.0))
    b.step(np.array([1e9]), np.zeros(1), np.ones(1))
    atm = isa(10_000.0)
    rho, mach = atm["density_kgpm3"][0], 250.0 / atm["speed_of_sound_mps"][0]
    pm = AC.pointmass
    # T_max = T_sl (rho/rho0)^lapse (1 + k_M M), at the start-of-step speed (thrust of the first RK stage)
    t_avail = (
        pm.thrust_max_sl_n * (rho / 1.225) ** pm.thrust_lapse_exponent * (1 + pm.thrust_speed_coeff_per_mach * mach)
    )
    check("thrust clipped to available (N)", t_avail, b.get("thrust_n")[0], rel=0.02)
    burned = 5.0 - b.get("fuel_kg")[0]
    check("fuel burned in 1 s (kg)", pm.fuel_flow_idle_kgps + pm.tsfc_kg_per_n_s * t_avail, burned, rel=0.02)
    for _ in range(10):
        b.step(np.array([1e9]), np.zeros(1), np.ones(1))
    assert b.get("fuel_kg")[0] == 0.0
    assert b.get("thrust_n")[0] == 0.0, "no fuel, no thrust"


def test_batched_equals_single():
    n = 5
    rng = np.random.default_rng(0)
    t = rng.uniform(10_000, 70_000, size=(30, n))
    phi = rng.uniform(-1, 1, size=(30, n))
    nz = rng.uniform(0.5, 3, size=(30, n))
    big = make_backend("pointmass", AC, n=n)
    big.reset(np.arange(n), _init(n=n))
    for k in range(30):
        big.step(t[k], phi[k], nz[k])
    for i in range(n):
        one = make_backend("pointmass", AC, n=1)
        one.reset([0], _init())
        for k in range(30):
            one.step(t[k, i : i + 1], phi[k, i : i + 1], nz[k, i : i + 1])
        for f in ("north_m", "east_m", "altitude_m", "airspeed_mps", "heading_rad", "fuel_kg"):
            assert one.get(f)[0] == big.get(f)[i], f"{f} of aircraft {i} differs between n=1 and n={n}"


def test_parallel_kernel_matches_serial():
    n = 600  # above the parallel threshold
    rng = np.random.default_rng(1)
    t, phi, nz = rng.uniform(1e4, 7e4, n), rng.uniform(-1, 1, n), rng.uniform(0.5, 3, n)
    par = make_backend("pointmass", AC, n=n)
    assert par._kernel.__name__ == "_step_parallel"
    par.reset(np.arange(n), _init(n=n))
    from harness.dynamics import pointmass as pmmod

    ser = make_backend("pointmass", AC, n=n)
    ser._kernel = pmmod._step_serial
    ser.reset(np.arange(n), _init(n=n))
    for _ in range(10):
        par.step(t, phi, nz)
        ser.step(t, phi, nz)
    np.testing.assert_array_equal(par.get("north_m"), ser.get("north_m"))
