"""Opt-in extensions of the point-mass backend: wind, Dryden turbulence and the lagged twin.

The paper's model (:mod:`harness.dynamics.pointmass`) flies calm air with instantaneous bank
and load factor. This module adds, only when asked for (``PointMassBackend(...,
disturbance=..., twin="lagged")``; otherwise the backend never calls it):

* **Steady wind** ``W(z)`` (speed, direction, linear shear; :class:`harness.disturbance.Disturbance`)
  added to the ground-track kinematics: ``xdot = V cos(gamma) cos(psi) + W_N``, ``ydot = ... + W_E``.
  With shear, the wind seen by a climbing aircraft changes, and since the inertial velocity is
  continuous the air-relative velocity changes by ``-dW/dt = -(dW/dz) zdot``, projected on the
  wind axes: ``Vdot -= Wdot . e_V``, ``psidot -= Wdot . e_r / (V cos(gamma))``,
  ``gammadot += Wdot . e_w / V`` (``e_V`` along the air velocity, ``e_r`` horizontal to the
  right, ``e_w = d e_V / d(-gamma)``).
* **Dryden turbulence** (MIL-F-8785C, JSBSim's Milspec form, see :mod:`harness.disturbance`): at the
  start of every integrator substep each gust component is advanced exactly,
  ``x[k+1] = a x[k] + sigma sqrt(1 - a^2) xi``, ``a = exp(-h / tau)``, with a standard normal
  ``xi`` from the aircraft's own counter-based random stream (splitmix64 + Box-Muller), so a
  run is bitwise reproducible from its seed, whatever the batch size or thread count. The gust
  vector G (NED) is held over the substep and added to the ground velocity like the wind; at
  each update the air-relative velocity jumps by ``-(G_new - G_old)`` (the inertial velocity is
  continuous): gusts change airspeed, flight-path angle and heading.
* **The lagged twin** (``[pointmass.twin]`` of the aircraft file, fitted by ``uav-harness
  calibrate``): first-order bank and load-factor responses to the held commands, integrated
  exactly within each substep (``phi(t) = phi_c + (phi_0 - phi_c) exp(-t / tau_bank)``, the same
  for n with ``tau_n``); a lift limit ``|n| <= q S CL_max / W``; the drag rise with Mach
  ``dCD = k (min(M, M_max) - M_0)`` above ``M_0``.
* **Per-aircraft parameters** (domain randomisation, ``PointMassBackend(...,
  episode_parameters=True)`` and :mod:`harness.randomize`): every aircraft has its own rows of
  model constants, twin, wind and turbulence level; they start equal to the fixed options and
  :meth:`PointMassExtension.set_episode_parameters` changes them per aircraft at its reset.

With only a constant wind and the paper twin the air-relative equations are evaluated by the
paper model's own ``_derivs``, so the trajectory relative to the air is the calm one bit for bit
and the ground track drifts by exactly ``W t``.

Reported fields (``PointMassBackend.get``): ``heading_rad`` and ``flight_path_rad`` become the
ground-relative track and flight-path angles (as JSBSim reports), ``bank_rad`` and
``load_factor`` the lagged/limited values; extra fields :data:`harness.disturbance.WIND_FIELDS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numba
import numpy as np

from harness.atmosphere import G0_MPS2, isa_density_sound
from harness.config import ConfigError, from_mapping, require
from harness.disturbance import TURBULENCE_LEVELS, Disturbance, dryden_sigma_scale, turbulence_table
from harness.dynamics.pointmass import (
    _LOAD_FACTOR_ABS_MAX,
    _NON_FINITE,
    _OK,
    _PARALLEL_MIN_N,
    _derivs,
    divergence_code,
    rk4_stage_state,
    rk4_update,
)
from harness.randomize import EpisodeParameters, wind_unit_vectors

# Rows of the extension state (13, n).
_BANK, _NLAG, _NEFF, _XU, _XV, _XW, _GN, _GE, _GD, _HDG, _GAMG, _WN, _WE = range(13)
_N_EXT = 13
#: Reported fields the extension owns -> row: ground-relative track/flight path, lagged bank/n, winds.
_EXT_FIELDS = {
    "heading_rad": _HDG,
    "flight_path_rad": _GAMG,
    "bank_rad": _BANK,
    "load_factor": _NEFF,
    "wind_north_mps": _WN,
    "wind_east_mps": _WE,
    "wind_down_mps": _GD,
    "gust_north_mps": _GN,
    "gust_east_mps": _GE,
    "gust_down_mps": _GD,
}

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_M64 = (1 << 64) - 1


@dataclass(frozen=True)
class TwinParams:
    """The ``[pointmass.twin]`` table: the truer twin's response lags and limits (0 disables each)."""

    bank_time_constant_s: float = 0.0  #: first-order bank response to the held bank command
    load_factor_time_constant_s: float = 0.0  #: first-order load-factor response to the held n command
    cl_max: float = 0.0  #: lift limit |n| <= q S cl_max / W (0: no limit)
    drag_rise_mach: float = 0.0  #: Mach number where the wave drag starts (0: no drag rise)
    drag_rise_cd_per_mach: float = 0.0  #: slope of the drag-coefficient rise above drag_rise_mach
    drag_rise_mach_max: float = 1.1  #: the rise stops growing here (held above)

    def validate(self) -> None:
        for k in (
            "bank_time_constant_s",
            "load_factor_time_constant_s",
            "cl_max",
            "drag_rise_mach",
            "drag_rise_cd_per_mach",
        ):
            require(getattr(self, k) >= 0, f"pointmass.twin.{k}={getattr(self, k)} must be >= 0")
        require(
            self.drag_rise_mach_max >= self.drag_rise_mach,
            f"pointmass.twin.drag_rise_mach_max={self.drag_rise_mach_max} must be >= drag_rise_mach",
        )

    def as_array(self) -> np.ndarray:
        return np.array(
            [
                self.bank_time_constant_s,
                self.load_factor_time_constant_s,
                self.cl_max,
                self.drag_rise_mach,
                self.drag_rise_cd_per_mach,
                self.drag_rise_mach_max,
            ],
            dtype=np.float64,
        )


PAPER_TWIN = TwinParams()
#: Values of the backends' ``twin`` option.
TWIN_MODES = ("paper", "lagged")


def twin_params(aircraft, twin: str) -> TwinParams:
    """The twin of ``aircraft`` for option ``twin``: ``paper`` (instant, no limits) or ``lagged``."""
    if twin not in TWIN_MODES:
        raise ConfigError(f"twin={twin!r} is not known; use one of {list(TWIN_MODES)}")
    if twin == "paper":
        return PAPER_TWIN
    section: Mapping[str, Any] = getattr(aircraft.pointmass, "twin", {}) or {}
    if not section:
        raise ConfigError(
            f"twin='lagged' needs a [pointmass.twin] table in aircraft {aircraft.name!r}; "
            f"run `uav-harness calibrate --aircraft {aircraft.name} --twin --write-twin` or use twin='paper'"
        )
    return from_mapping(TwinParams, dict(section), where="pointmass.twin")


# --------------------------------------------------------------------------------------
# Random streams
# --------------------------------------------------------------------------------------


def _mix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _M64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _M64
    return x ^ (x >> 31)


def stream_state(seed: int, index: int) -> int:
    """Initial 64-bit state of stream ``index`` of ``seed`` (splitmix64 of both)."""
    return _mix64(_mix64(int(seed) & _M64) ^ (int(index) & _M64))


@numba.njit(cache=True, inline="always")
def _next_u64(state, i):
    z = state[i] + _GOLDEN
    state[i] = z
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@numba.njit(cache=True, inline="always")
def _uniform(state, i):
    """Uniform in (0, 1): the top 53 bits of the next output, offset by half a unit."""
    return (float(_next_u64(state, i) >> _S11) + 0.5) * 1.1102230246251565e-16


@numba.njit(cache=True, inline="always")
def _normal_pair(state, i):
    r = math.sqrt(-2.0 * math.log(_uniform(state, i)))
    t = 2.0 * math.pi * _uniform(state, i)
    return r * math.cos(t), r * math.sin(t)


# --------------------------------------------------------------------------------------
# Kernel
# --------------------------------------------------------------------------------------


@numba.njit(cache=True, inline="always")
def _derivs_ext(z, v, psi, gam, fuel, t_cmd, phi, n_lag, p, tw, wind, gn, ge, gd):
    """Derivatives of the 7 point-mass states with the twin's limits, wind and held gusts; + (thrust, n)."""
    cl_max, m0, kcd, mmax = tw[2], tw[3], tw[4], tw[5]
    n_eff = n_lag
    qs = 0.0
    mass = p[0] + max(fuel, 0.0)
    a_snd = 1.0
    if cl_max > 0.0 or kcd > 0.0:
        rho, a_snd = isa_density_sound(z)
        qs = 0.5 * rho * v * v * p[1]
        if cl_max > 0.0:
            n_st = qs * cl_max / (mass * G0_MPS2)
            n_eff = min(max(n_lag, -n_st), n_st)
    dx, dy, dz, dv, dpsi, dgam, dfuel, thrust = _derivs(
        z, v, psi, gam, fuel, t_cmd, n_eff * math.sin(phi), n_eff * math.cos(phi), n_eff, p
    )
    if kcd > 0.0:
        mach = v / a_snd
        if mach > m0:
            dv -= qs * kcd * (min(mach, mmax) - m0) / mass
    un, ue, w0, shear, zref = wind[0], wind[1], wind[2], wind[3], wind[4]
    spd = w0 + shear * (z - zref)
    dx += spd * un + gn
    dy += spd * ue + ge
    dz -= gd
    if shear != 0.0:
        wdn, wde = shear * un * dz, shear * ue * dz  # dW/dt = (dW/dz) zdot
        cg, sg, cp, sp = math.cos(gam), math.sin(gam), math.cos(psi), math.sin(psi)
        dv -= wdn * cg * cp + wde * cg * sp
        dpsi -= (-wdn * sp + wde * cp) / (v * cg)
        dgam += (wdn * sg * cp + wde * sg * sp) / v
    return dx, dy, dz, dv, dpsi, dgam, dfuel, thrust, n_eff


@numba.njit(cache=True, inline="always")
def _lag_factors(tau, h):
    if tau <= 0.0:
        return 0.0, 0.0
    e = math.exp(-0.5 * h / tau)
    return e, e * e


@numba.njit(cache=True, error_model="numpy")
def _ext_step_one(i, s, e, rng, out_thrust, code, t_cmd, phi_cmd, n_cmd, h, n_sub, pa, twa, winda, turb, tab, lim):
    """One agent step of aircraft ``i`` with its own parameter rows ``pa[i]``, ``twa[i]``, ``winda[i]``.

    ``turb`` = (level index per aircraft (n,) int64, W20 per level (4,), (L_high_ft, low_max_ft,
    high_min_ft)); ``tab`` = (Figure-7 altitudes in ft (m,), sigma rows per level (4, m)).
    """
    if code[i] != _OK:
        return
    p = (pa[i, 0], pa[i, 1], pa[i, 2], pa[i, 3], pa[i, 4], pa[i, 5], pa[i, 6], pa[i, 7], pa[i, 8])
    tw, wind = twa[i], winda[i]
    level, w20, tscale = turb
    lv = level[i]
    tab_alt, tab_sig = tab
    t_i, phi_c, n_c = t_cmd[i], phi_cmd[i], n_cmd[i]
    if not (math.isfinite(t_i) and math.isfinite(phi_c) and math.isfinite(n_c)):
        code[i] = _NON_FINITE
        return
    n_c = min(max(n_c, -_LOAD_FACTOR_ABS_MAX), _LOAD_FACTOR_ABS_MAX)
    x, y, z, v, psi, gam, fuel = s[0, i], s[1, i], s[2, i], s[3, i], s[4, i], s[5, i], s[6, i]
    bank, nlag = e[_BANK, i], e[_NLAG, i]
    xu, xv, xw, gn, ge, gd = e[_XU, i], e[_XV, i], e[_XW, i], e[_GN, i], e[_GE, i], e[_GD, i]
    tau_b, tau_n = tw[0], tw[1]
    if tau_b <= 0.0:
        bank = phi_c
    if tau_n <= 0.0:
        nlag = n_c
    ebh, ebf = _lag_factors(tau_b, h)
    enh, enf = _lag_factors(tau_n, h)
    un, ue, w0, shear, zref = wind[0], wind[1], wind[2], wind[3], wind[4]
    thrust, n_eff = 0.0, nlag
    for _ in range(n_sub):
        if lv > 0:  # advance the gusts; the air-relative velocity takes the jump
            su, sw, lu, lw = dryden_sigma_scale(z, tab_alt, tab_sig[lv], w20[lv], tscale[0], tscale[1], tscale[2])
            vv = max(v, 1.0)
            au, av, aw = math.exp(-h * vv / lu), math.exp(-2.0 * h * vv / lu), math.exp(-2.0 * h * vv / lw)
            n1, n2 = _normal_pair(rng, i)
            n3, _n4 = _normal_pair(rng, i)
            xu = au * xu + su * math.sqrt(1.0 - au * au) * n1
            xv = av * xv + su * math.sqrt(1.0 - av * av) * n2
            xw = aw * xw + sw * math.sqrt(1.0 - aw * aw) * n3
            spd = w0 + shear * (z - zref)
            wsn, wse = spd * un, spd * ue
            psiw = math.atan2(wse, wsn) if (wsn != 0.0 or wse != 0.0) else 0.0
            cw, sw_ = math.cos(psiw), math.sin(psiw)
            gn2, ge2, gd2 = cw * xu + sw_ * xv, -sw_ * xu + cw * xv, xw
            cg, sg = math.cos(gam), math.sin(gam)
            van = v * cg * math.cos(psi) - (gn2 - gn)
            vae = v * cg * math.sin(psi) - (ge2 - ge)
            vad = -v * sg - (gd2 - gd)
            vh = math.sqrt(van * van + vae * vae)
            v = math.sqrt(vh * vh + vad * vad)
            psi = math.atan2(vae, van)
            gam = math.atan2(-vad, vh)
            gn, ge, gd = gn2, ge2, gd2
        phi_h, phi_f = phi_c + (bank - phi_c) * ebh, phi_c + (bank - phi_c) * ebf
        n_h, n_f = n_c + (nlag - n_c) * enh, n_c + (nlag - n_c) * enf
        k1 = _derivs_ext(z, v, psi, gam, fuel, t_i, bank, nlag, p, tw, wind, gn, ge, gd)
        thrust = k1[7]
        hh = 0.5 * h
        z2, v2, psi2, gam2, fuel2 = rk4_stage_state(z, v, psi, gam, fuel, k1, hh)
        k2 = _derivs_ext(z2, v2, psi2, gam2, fuel2, t_i, phi_h, n_h, p, tw, wind, gn, ge, gd)
        z3, v3, psi3, gam3, fuel3 = rk4_stage_state(z, v, psi, gam, fuel, k2, hh)
        k3 = _derivs_ext(z3, v3, psi3, gam3, fuel3, t_i, phi_h, n_h, p, tw, wind, gn, ge, gd)
        z4, v4, psi4, gam4, fuel4 = rk4_stage_state(z, v, psi, gam, fuel, k3, h)
        k4 = _derivs_ext(z4, v4, psi4, gam4, fuel4, t_i, phi_f, n_f, p, tw, wind, gn, ge, gd)
        # the paper kernel's RK4 update (an empty tank stops the fuel flow inside the substep)
        x, y, z, v, psi, gam, fuel = rk4_update(x, y, z, v, psi, gam, fuel, k1, k2, k3, k4, h)
        bank, nlag = phi_f, n_f
        n_eff = k4[8]
    psi = (psi + math.pi) % (2.0 * math.pi) - math.pi
    fuel = max(fuel, 0.0)
    r = (x, y, z, v, psi, gam, fuel, thrust, bank, nlag, n_eff)
    for k in range(11):
        if not math.isfinite(r[k]):
            code[i] = _NON_FINITE  # keep the last finite state
            return
    s[0, i], s[1, i], s[2, i], s[3, i], s[4, i], s[5, i], s[6, i] = x, y, z, v, psi, gam, fuel
    out_thrust[i] = thrust
    e[_BANK, i], e[_NLAG, i], e[_NEFF, i] = bank, nlag, n_eff
    e[_XU, i], e[_XV, i], e[_XW, i], e[_GN, i], e[_GE, i], e[_GD, i] = xu, xv, xw, gn, ge, gd
    _ground_angles(i, s, e, winda)
    code[i] = divergence_code(z, v, gam, lim[0], lim[1], lim[2])  # as the paper kernel


@numba.njit(cache=True, inline="always")
def _ground_angles(i, s, e, winda):
    """Ground-relative track and flight-path angles and the total wind of aircraft i into ``e``."""
    z, v, psi, gam = s[2, i], s[3, i], s[4, i], s[5, i]
    spd = winda[i, 2] + winda[i, 3] * (z - winda[i, 4])
    wn, we, wd = spd * winda[i, 0] + e[_GN, i], spd * winda[i, 1] + e[_GE, i], e[_GD, i]
    e[_WN, i], e[_WE, i] = wn, we
    if wn == 0.0 and we == 0.0 and wd == 0.0:
        e[_HDG, i], e[_GAMG, i] = psi, gam
        return
    cg = math.cos(gam)
    vn, ve, vd = v * cg * math.cos(psi) + wn, v * cg * math.sin(psi) + we, -v * math.sin(gam) + wd
    hdg = math.atan2(ve, vn)
    e[_HDG, i] = (hdg + math.pi) % (2.0 * math.pi) - math.pi
    e[_GAMG, i] = math.atan2(-vd, math.sqrt(vn * vn + ve * ve))


@numba.njit(cache=True, error_model="numpy")
def _ext_serial(s, e, rng, out_thrust, code, t_cmd, phi_cmd, n_cmd, h, n_sub, pa, twa, winda, turb, tab, lim):
    for i in range(s.shape[1]):
        _ext_step_one(i, s, e, rng, out_thrust, code, t_cmd, phi_cmd, n_cmd, h, n_sub, pa, twa, winda, turb, tab, lim)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _ext_parallel(s, e, rng, out_thrust, code, t_cmd, phi_cmd, n_cmd, h, n_sub, pa, twa, winda, turb, tab, lim):
    for i in numba.prange(s.shape[1]):
        _ext_step_one(i, s, e, rng, out_thrust, code, t_cmd, phi_cmd, n_cmd, h, n_sub, pa, twa, winda, turb, tab, lim)


@numba.njit(cache=True)
def _reset_ext(idx, s, e, wind):
    for j in range(idx.shape[0]):
        i = idx[j]
        e[_BANK, i], e[_NLAG, i], e[_NEFF, i] = 0.0, 1.0, 1.0
        for k in range(_XU, _GD + 1):
            e[k, i] = 0.0
        _ground_angles(i, s, e, wind)


# --------------------------------------------------------------------------------------
# The extension object the backend delegates to
# --------------------------------------------------------------------------------------


class PointMassExtension:
    """Wind, turbulence and lagged-twin state of a :class:`PointMassBackend`'s n aircraft.

    Every aircraft has its own parameter rows: model constants ``_pa`` (n, 9) (the paper model's
    tuple, :attr:`PointMassBackend._p`), twin ``_tw`` (n, 6) (:meth:`TwinParams.as_array`), wind
    ``_wind`` (n, 5) (:meth:`Disturbance.kernel_params`) and turbulence level ``_level`` (n,),
    all equal to the fixed options until :meth:`set_episode_parameters` changes some rows
    (domain randomisation, :mod:`harness.randomize`).
    """

    def __init__(self, backend, disturbance: Disturbance, twin: TwinParams) -> None:
        self.backend = backend
        self.disturbance = disturbance
        self.twin = twin
        n = backend.n
        self.e = np.zeros((_N_EXT, n))
        self.e[_NLAG] = self.e[_NEFF] = 1.0
        self._wind = np.tile(np.array(disturbance.kernel_params(), dtype=np.float64), (n, 1))
        t = turbulence_table()
        self._level = np.full(n, TURBULENCE_LEVELS.index(disturbance.turbulence), dtype=np.int64)
        self._w20 = np.array([t.wind_at_20ft_fps(lv) for lv in TURBULENCE_LEVELS])
        self._turb_scales = np.array([t.scale_length_ft, t.low_altitude_max_ft, t.high_altitude_min_ft])
        self._tab_alt = np.ascontiguousarray(t.altitudes_ft)
        self._tab_sig = np.ascontiguousarray(np.stack([t.sigma_row_fps(lv) for lv in TURBULENCE_LEVELS]))
        self._tw = np.tile(twin.as_array(), (n, 1))
        self._pa = np.tile(np.array(backend._p, dtype=np.float64), (n, 1))
        self.rng = np.array([stream_state(disturbance.seed, i) for i in range(n)], dtype=np.uint64)
        self._kernel = _ext_parallel if n >= _PARALLEL_MIN_N else _ext_serial

    def seed(self, index: np.ndarray, seeds) -> None:
        """Restart the turbulence streams of aircraft ``index`` from ``seeds`` (one each)."""
        for i, sd in zip(np.atleast_1d(index).tolist(), np.broadcast_to(np.asarray(seeds), np.shape(index)).tolist()):
            self.rng[i] = np.uint64(stream_state(int(sd), 0))

    def set_episode_parameters(self, idx: np.ndarray, params: EpisodeParameters) -> None:
        """Give aircraft ``idx`` their drawn wind, turbulence level and twin factors (before their reset).

        Wind speed and direction replace the disturbance's (its shear and reference altitude stay);
        the factors multiply the aircraft file's cd0, induced_drag_k, thrust_max_sl_n and the
        twin's bank/load-factor time constants. A factor of exactly 1 leaves a value bit-identical.
        """
        idx = np.asarray(idx, dtype=np.int64)
        un, ue = wind_unit_vectors(params.wind_from_deg)
        self._wind[idx, 0], self._wind[idx, 1] = un, ue
        self._wind[idx, 2] = params.wind_mps
        self._level[idx] = params.turbulence
        tw = self.twin
        self._tw[idx, 0] = tw.bank_time_constant_s * params.bank_time_constant_scale
        self._tw[idx, 1] = tw.load_factor_time_constant_s * params.load_factor_time_constant_scale
        p = self.backend._p
        self._pa[idx, 2] = p[2] * params.cd0_scale
        self._pa[idx, 3] = p[3] * params.induced_drag_scale
        self._pa[idx, 4] = p[4] * params.thrust_scale

    def drag_coefficients(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cd0, induced_drag_k) of aircraft ``idx`` (their level-flight trim at reset uses them)."""
        return self._pa[idx, 2], self._pa[idx, 3]

    def reset(self, idx: np.ndarray) -> None:
        _reset_ext(np.asarray(idx, dtype=np.int64), self.backend._s, self.e, self._wind)

    def step(self, t: np.ndarray, phi: np.ndarray, nz: np.ndarray) -> None:
        b = self.backend
        pm = b.params
        lim = np.array([pm.airspeed_min_mps, pm.airspeed_max_mps, pm.flight_path_max_rad])
        self._kernel(
            b._s,
            self.e,
            self.rng,
            b._thrust,
            b._code,
            t,
            phi,
            nz,
            b.substep_s,
            b.n_substeps,
            self._pa,
            self._tw,
            self._wind,
            (self._level, self._w20, self._turb_scales),
            (self._tab_alt, self._tab_sig),
            lim,
        )

    def get(self, name: str) -> np.ndarray | None:
        """Fields the extension owns (None: the backend's own value applies)."""
        row = _EXT_FIELDS.get(name)
        if row is not None:
            return self.e[row]
        if name in ("air_heading_rad", "air_flight_path_rad"):
            return self.backend._s[4 if name == "air_heading_rad" else 5]
        return None


def make_extension(backend, disturbance, twin: str, episode_parameters: bool = False) -> PointMassExtension | None:
    """The extension for ``backend``, or None when the options ask for calm air and the paper twin.

    ``episode_parameters=True`` builds it even then: per-aircraft values will be set at each
    reset (:meth:`PointMassExtension.set_episode_parameters`, domain randomisation).
    """
    from harness.disturbance import as_disturbance

    dist = as_disturbance(disturbance)
    tw = twin_params(backend.aircraft, twin)
    if not dist.active and tw == PAPER_TWIN and not episode_parameters:
        return None
    if backend.integrator != "rk4":
        raise ConfigError(f"integrator={backend.integrator!r}: wind, turbulence and the lagged twin need 'rk4'")
    return PointMassExtension(backend, dist, tw)
