"""The paper's 3-DoF point-mass model (Kim et al. 2025, section 3.1), vectorised over n aircraft.

Equations of motion (state: north x, east y, altitude z, airspeed V, heading psi,
flight-path angle gamma, fuel mass)::

    Vdot     = (T - D) / m - g sin(gamma)
    psidot   = g n sin(phi) / (V cos(gamma))
    gammadot = (g / V) (n cos(phi) - cos(gamma))
    xdot = V cos(gamma) cos(psi),  ydot = V cos(gamma) sin(psi),  zdot = V sin(gamma)
    fueldot  = -(fuel_flow_idle + tsfc * T)

Closures the paper leaves open (numbers in ``aircraft/<name>.toml``, reasons in
``docs/assumptions.md``):

* density and speed of sound from the ISA (:mod:`harness.atmosphere`) at the current
  altitude, re-evaluated at every integrator stage;
* drag polar ``D = q S (CD0 + k CL^2)`` with ``CL = n m g / (q S)``, so pulling g costs
  energy (induced drag grows with n^2);
* available thrust ``T_max(h, M) = T_max_sl (rho/rho_sl)^lapse (1 + k_M M)``; the commanded
  thrust is clipped to ``[0, T_max]``; with no fuel left the thrust is zero;
* mass = empty mass + fuel.

Integrator: classical RK4 with the commands (T, phi, n) held constant over the 1 s agent
step, split into ``ceil(agent_dt_s / substep_s)`` equal substeps (default one). Numba
compiles one kernel that loops over aircraft (parallel over cores for large n), so n = 1
and n = 4096 run the same code.
"""

from __future__ import annotations

import math
from typing import ClassVar, Mapping

import numba
import numpy as np

from harness.atmosphere import G0_MPS2, RHO0_KGPM3, isa_density_sound
from harness.config import AircraftConfig, ConfigError, PointMassParams
from harness.disturbance import WIND_FIELDS
from harness.dynamics import check_substep
from harness.dynamics.base import INITIAL_FIELDS, STATE_FIELDS, Divergence, DynamicsBackend

# Row indices of the packed state array (7, n).
_X, _Y, _Z, _V, _PSI, _GAM, _FUEL = range(7)
_N_STATE = 7
_ROWS = {
    "north_m": _X,
    "east_m": _Y,
    "altitude_m": _Z,
    "airspeed_mps": _V,
    "heading_rad": _PSI,
    "flight_path_rad": _GAM,
    "fuel_kg": _FUEL,
}
#: Parallel kernel pays off only above this many aircraft (thread start-up ~10 us).
_PARALLEL_MIN_N = 512
#: Ground level (m above sea level); below it the backend flags ``Divergence.GROUND``.
_GROUND_M = 0.0
#: Commanded load factors are clipped to +-this before integrating (no airframe comes near).
_LOAD_FACTOR_ABS_MAX = 100.0
# Divergence codes as plain ints for the kernel.
_OK, _NON_FINITE, _AIRSPEED, _FLIGHT_PATH, _GROUND = (
    int(Divergence.OK),
    int(Divergence.NON_FINITE),
    int(Divergence.AIRSPEED),
    int(Divergence.FLIGHT_PATH),
    int(Divergence.GROUND),
)


@numba.njit(cache=True, inline="always")
def _available_thrust_n(z, v, fuel, t_max_sl, lapse, k_mach):
    rho, a = isa_density_sound(z)
    if fuel <= 0.0:
        return 0.0, rho
    return t_max_sl * (rho / RHO0_KGPM3) ** lapse * (1.0 + k_mach * v / a), rho


@numba.njit(cache=True, inline="always")
def _derivs(z, v, psi, gam, fuel, t_cmd, n_sin_phi, n_cos_phi, n_cmd, p):
    """Time derivatives of (x, y, z, V, psi, gamma, fuel) for one aircraft."""
    (m_empty, s_ref, cd0, k_ind, t_max_sl, lapse, k_mach, tsfc, ff_idle) = p
    t_avail, rho = _available_thrust_n(z, v, fuel, t_max_sl, lapse, k_mach)
    thrust = min(max(t_cmd, 0.0), t_avail)
    mass = m_empty + max(fuel, 0.0)
    qs = 0.5 * rho * v * v * s_ref
    lift = n_cmd * mass * G0_MPS2
    drag = qs * cd0 + k_ind * lift * lift / qs
    cg, sg = math.cos(gam), math.sin(gam)
    dv = (thrust - drag) / mass - G0_MPS2 * sg
    dpsi = G0_MPS2 * n_sin_phi / (v * cg)
    dgam = G0_MPS2 / v * (n_cos_phi - cg)
    ff = (ff_idle + tsfc * thrust) if fuel > 0.0 else 0.0
    return v * cg * math.cos(psi), v * cg * math.sin(psi), v * sg, dv, dpsi, dgam, -ff, thrust


@numba.njit(cache=True, inline="always")
def rk4_stage_state(z, v, psi, gam, fuel, k, c):
    """(z, V, psi, gamma, fuel) + ``c`` times the derivatives ``k``: where an RK4 stage evaluates the next ones.

    North and east do not enter the derivatives, so they are left out.
    """
    return z + c * k[2], v + c * k[3], psi + c * k[4], gam + c * k[5], fuel + c * k[6]


@numba.njit(cache=True, inline="always")
def rk4_update(x, y, z, v, psi, gam, fuel, k1, k2, k3, k4, h):
    """The state after one RK4 substep of ``h`` seconds from the four stages' derivatives ``k1..k4``.

    The fuel flow stops at an empty tank; RK4 averages across that kink and would leave a few
    hundred grams in a tank that ran dry during the substep (the episode then ends one step
    late). The full-step stage's fuel (fuel + h k3) tells: dry means empty now.
    """
    w = h / 6.0
    x += w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    y += w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    z += w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
    v += w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
    psi += w * (k1[4] + 2 * k2[4] + 2 * k3[4] + k4[4])
    gam += w * (k1[5] + 2 * k2[5] + 2 * k3[5] + k4[5])
    fuel = 0.0 if fuel + h * k3[6] <= 0.0 else fuel + w * (k1[6] + 2 * k2[6] + 2 * k3[6] + k4[6])
    return x, y, z, v, psi, gam, fuel


@numba.njit(cache=True, inline="always")
def _rk4_one(s, i, t_cmd, phi, n_cmd, h, n_sub, p, euler):
    x, y, z, v, psi, gam, fuel = s[0, i], s[1, i], s[2, i], s[3, i], s[4, i], s[5, i], s[6, i]
    nsp, ncp = n_cmd * math.sin(phi), n_cmd * math.cos(phi)
    thrust = 0.0
    for _ in range(n_sub):
        k1 = _derivs(z, v, psi, gam, fuel, t_cmd, nsp, ncp, n_cmd, p)
        thrust = k1[7]
        if euler:
            x += h * k1[0]
            y += h * k1[1]
            z += h * k1[2]
            v += h * k1[3]
            psi += h * k1[4]
            gam += h * k1[5]
            fuel = max(fuel + h * k1[6], 0.0)
            continue
        hh = 0.5 * h
        z2, v2, psi2, gam2, fuel2 = rk4_stage_state(z, v, psi, gam, fuel, k1, hh)
        k2 = _derivs(z2, v2, psi2, gam2, fuel2, t_cmd, nsp, ncp, n_cmd, p)
        z3, v3, psi3, gam3, fuel3 = rk4_stage_state(z, v, psi, gam, fuel, k2, hh)
        k3 = _derivs(z3, v3, psi3, gam3, fuel3, t_cmd, nsp, ncp, n_cmd, p)
        z4, v4, psi4, gam4, fuel4 = rk4_stage_state(z, v, psi, gam, fuel, k3, h)
        k4 = _derivs(z4, v4, psi4, gam4, fuel4, t_cmd, nsp, ncp, n_cmd, p)
        x, y, z, v, psi, gam, fuel = rk4_update(x, y, z, v, psi, gam, fuel, k1, k2, k3, k4, h)
    # wrap heading into [-pi, pi)
    psi = (psi + math.pi) % (2.0 * math.pi) - math.pi
    return x, y, z, v, psi, gam, max(fuel, 0.0), thrust


@numba.njit(cache=True, inline="always")
def divergence_code(z, v, gam, v_min, v_max, gam_max):
    """The :class:`Divergence` code of a finite state after a step: ground first (as the JSBSim monitor:
    a crash is a crash whatever the speed), then airspeed outside ``[v_min, v_max]``, then
    ``|gamma| > gam_max``; ``OK`` otherwise."""
    if z < _GROUND_M:
        return _GROUND
    if v < v_min or v > v_max:
        return _AIRSPEED
    if abs(gam) > gam_max:
        return _FLIGHT_PATH
    return _OK


@numba.njit(cache=True, inline="always", error_model="numpy")
def _step_one(s, out_thrust, code, i, t_cmd, phi, n_cmd, h, n_sub, p, euler, v_min, v_max, gam_max):
    if code[i] != _OK:
        return
    t_i, phi_i, n_i = t_cmd[i], phi[i], n_cmd[i]
    if not (math.isfinite(t_i) and math.isfinite(phi_i) and math.isfinite(n_i)):
        code[i] = _NON_FINITE  # a command the model cannot fly: keep the state, end the episode
        return
    # Extreme commands (|n| = 1e6 g) would drive V through 0 inside a step; clip them to a
    # range far beyond any airframe, so the step ends AIRSPEED/NON_FINITE, never with an error.
    n_i = min(max(n_i, -_LOAD_FACTOR_ABS_MAX), _LOAD_FACTOR_ABS_MAX)
    r = _rk4_one(s, i, t_i, phi_i, n_i, h, n_sub, p, euler)
    finite = True
    for k in range(8):
        if not math.isfinite(r[k]):
            finite = False
    if not finite:
        code[i] = _NON_FINITE  # keep the last finite state
        return
    for k in range(_N_STATE):
        s[k, i] = r[k]
    out_thrust[i] = r[7]
    code[i] = divergence_code(r[2], r[3], r[5], v_min, v_max, gam_max)


@numba.njit(cache=True, error_model="numpy")
def _step_serial(s, out_thrust, code, t_cmd, phi, n_cmd, h, n_sub, p, euler, v_min, v_max, gam_max):
    for i in range(s.shape[1]):
        _step_one(s, out_thrust, code, i, t_cmd, phi, n_cmd, h, n_sub, p, euler, v_min, v_max, gam_max)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _step_parallel(s, out_thrust, code, t_cmd, phi, n_cmd, h, n_sub, p, euler, v_min, v_max, gam_max):
    for i in numba.prange(s.shape[1]):
        _step_one(s, out_thrust, code, i, t_cmd, phi, n_cmd, h, n_sub, p, euler, v_min, v_max, gam_max)


def level_flight_thrust_n(
    params: PointMassParams, altitude_m, airspeed_mps, fuel_kg, cd0=None, induced_drag_k=None
) -> np.ndarray:
    """Thrust that balances drag in steady level 1-g flight (T = D, closed form).

    ``cd0`` / ``induced_drag_k`` (scalars or arrays) replace the aircraft file's values when given.
    """
    rho = np.array([isa_density_sound(float(h))[0] for h in np.atleast_1d(altitude_m)])
    v = np.asarray(airspeed_mps, dtype=np.float64)
    mass = params.mass_empty_kg + np.asarray(fuel_kg, dtype=np.float64)
    qs = 0.5 * rho * v * v * params.wing_area_m2
    lift = mass * G0_MPS2
    cd0 = params.cd0 if cd0 is None else cd0
    k_ind = params.induced_drag_k if induced_drag_k is None else induced_drag_k
    return qs * cd0 + k_ind * lift * lift / qs


class PointMassBackend(DynamicsBackend):
    """Paper 3-DoF point-mass dynamics for n aircraft, stepped by one numba kernel call.

    Bank and load factor act instantly (the paper's model has no roll or pitch
    dynamics; the env's per-step increments are the rate limits). Thrust is clipped to
    what the engine can deliver at the current altitude and Mach number.
    """

    name: ClassVar[str] = "pointmass"

    def __init__(
        self,
        aircraft: AircraftConfig,
        n: int = 1,
        agent_dt_s: float = 1.0,
        substep_s: float | None = None,
        integrator: str | None = None,
        disturbance=None,
        twin: str = "paper",
        episode_parameters: bool = False,
    ) -> None:
        """``disturbance`` (a :class:`harness.disturbance.Disturbance` or its table) and ``twin="lagged"``
        switch on the opt-in wind/turbulence/lagged-twin kernel of :mod:`harness.dynamics.pointmass_ext`;
        left at calm air and ``"paper"`` the paper model runs unchanged. ``episode_parameters=True``
        uses that kernel in any case, so that :meth:`set_episode_parameters` can give each aircraft its
        own wind, turbulence and twin factors at its reset (domain randomisation, ``[env.randomize]``)."""
        super().__init__(n, agent_dt_s)
        self.aircraft = aircraft
        pm = aircraft.pointmass
        self.params = pm
        where = f"aircraft {aircraft.name!r} [pointmass]" if substep_s is None else "backend option"
        sub = check_substep(pm.substep_s if substep_s is None else substep_s, self.agent_dt_s, where)
        self.n_substeps = max(1, int(math.ceil(self.agent_dt_s / sub - 1e-9)))
        self.substep_s = self.agent_dt_s / self.n_substeps
        self.integrator = pm.integrator if integrator is None else integrator
        if self.integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator={self.integrator!r} is not known; use 'rk4' or 'euler'")
        self._p = (
            pm.mass_empty_kg,
            pm.wing_area_m2,
            pm.cd0,
            pm.induced_drag_k,
            pm.thrust_max_sl_n,
            pm.thrust_lapse_exponent,
            pm.thrust_speed_coeff_per_mach,
            pm.tsfc_kg_per_n_s,
            pm.fuel_flow_idle_kgps,
        )
        self._s = np.zeros((_N_STATE, self.n), dtype=np.float64)
        self._s[_V] = pm.airspeed_min_mps * 2
        self._s[_Z] = 1000.0
        self._bank = np.zeros(self.n)
        self._nz = np.ones(self.n)
        self._thrust = np.zeros(self.n)
        self._code = np.zeros(self.n, dtype=np.int8)
        self._kernel = _step_parallel if self.n >= _PARALLEL_MIN_N else _step_serial
        self._ext = None  #: the opt-in extension (None: calm air and the paper twin)
        if disturbance is not None or twin != "paper" or episode_parameters:
            from harness.dynamics.pointmass_ext import make_extension

            self._ext = make_extension(self, disturbance, twin, episode_parameters=episode_parameters)

    def reset(self, index: np.ndarray, initial: Mapping[str, np.ndarray]) -> None:
        idx = np.asarray(index, dtype=np.int64)
        missing = [k for k in INITIAL_FIELDS if k not in initial]
        if missing:
            raise KeyError(f"reset() needs initial fields {missing}; required: {list(INITIAL_FIELDS)}")
        s = self._s
        s[_X, idx] = initial["north_m"]
        s[_Y, idx] = initial["east_m"]
        s[_Z, idx] = initial["altitude_m"]
        s[_V, idx] = initial["airspeed_mps"]
        s[_PSI, idx] = initial["heading_rad"]
        s[_GAM, idx] = initial["flight_path_rad"]
        s[_FUEL, idx] = np.minimum(initial["fuel_kg"], self.params.fuel_capacity_kg)
        self._bank[idx] = 0.0
        self._nz[idx] = 1.0
        if self._ext is None:
            self._thrust[idx] = level_flight_thrust_n(self.params, s[_Z, idx], s[_V, idx], s[_FUEL, idx])
        else:  # the trim of each aircraft's own (possibly randomised) drag
            cd0, k_ind = self._ext.drag_coefficients(idx)
            self._thrust[idx] = level_flight_thrust_n(self.params, s[_Z, idx], s[_V, idx], s[_FUEL, idx], cd0, k_ind)
        self._code[idx] = 0
        if self._ext is not None:
            self._ext.reset(idx)

    def set_episode_parameters(self, index: np.ndarray, params) -> None:
        """Per-aircraft wind, turbulence level and twin factors (:class:`harness.randomize.EpisodeParameters`)
        for the next episodes of aircraft ``index``; call it before :meth:`reset` of those aircraft.

        Needs a backend built with ``episode_parameters=True`` (or with a disturbance or the lagged twin).
        """
        if self._ext is None:
            raise ConfigError(
                "set_episode_parameters needs PointMassBackend(..., episode_parameters=True); "
                "build the env with [env.randomize] enabled = true"
            )
        self._ext.set_episode_parameters(index, params)

    def seed_disturbance(self, index: np.ndarray, seeds) -> None:
        """Restart the turbulence streams of aircraft ``index`` from ``seeds`` (no-op in calm air)."""
        if self._ext is not None:
            self._ext.seed(index, seeds)

    def step(self, thrust_n: np.ndarray, bank_rad: np.ndarray, load_factor: np.ndarray) -> np.ndarray:
        t = np.ascontiguousarray(thrust_n, dtype=np.float64)
        phi = np.ascontiguousarray(bank_rad, dtype=np.float64)
        nz = np.ascontiguousarray(load_factor, dtype=np.float64)
        if self._ext is not None:
            self._ext.step(t, phi, nz)
            return self._code
        pm = self.params
        self._kernel(
            self._s,
            self._thrust,
            self._code,
            t,
            phi,
            nz,
            self.substep_s,
            self.n_substeps,
            self._p,
            self.integrator == "euler",
            pm.airspeed_min_mps,
            pm.airspeed_max_mps,
            pm.flight_path_max_rad,
        )
        live = self._code == 0
        self._bank[live] = phi[live]
        self._nz[live] = nz[live]
        return self._code

    def get(self, name: str) -> np.ndarray:
        if self._ext is not None:
            value = self._ext.get(name)
            if value is not None:
                return value
        row = _ROWS.get(name)
        if row is not None:
            return self._s[row]
        if name == "bank_rad":
            return self._bank
        if name == "load_factor":
            return self._nz
        if name == "thrust_n":
            return self._thrust
        if name == "mass_kg":
            return self.params.mass_empty_kg + self._s[_FUEL]
        if name in ("air_heading_rad", "air_flight_path_rad"):
            return self._s[_PSI if name == "air_heading_rad" else _GAM]
        if name in WIND_FIELDS:
            return np.zeros(self.n)
        raise KeyError(f"unknown state field {name!r}; known fields: {', '.join(STATE_FIELDS)}")
