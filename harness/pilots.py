"""A scripted guidance pilot: a non-learning policy over the same 27 actions.

It proves the missions are flyable, is the reports' non-learning baseline, and flies the
JSBSim backend in tests. Each step it computes desired commands from the active goal and
moves each held command one increment towards them (up / hold / down):

* bank: ``phi_des = clip(k_bank * azimuth_error, +-bank_max)``, turning towards the goal;
* load factor: the level-turn value ``cos(gamma)/cos(phi)`` plus a flight-path correction
  ``V/g * k_gamma * (gamma_des - gamma)`` with ``gamma_des = clip(k_alt * elevation, +-15 deg)``;
* thrust: ``T + k_speed * m * (V_des - V)``, holding ``airspeed_target_mps``.

Works on a batch: :meth:`ScriptedPilot.act` reads arrays from a :class:`GoalCore`
(n aircraft) and returns n Discrete(27) actions, so the single env, the VecEnv and every
backend share it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harness.atmosphere import G0_MPS2
from harness.config import AircraftConfig, from_mapping, load_aircraft
from harness.envs.actions import DOWN, HOLD, UP, encode_action
from harness.envs.core import GoalCore


@dataclass(frozen=True)
class ScriptedPilot:
    """Proportional guidance to the active goal (gains chosen by hand, see module docstring)."""

    k_bank: float = 2.0  #: rad of bank per rad of azimuth error
    k_gamma: float = 0.3  #: 1/s, flight-path-angle error to normal acceleration
    k_alt: float = 1.5  #: desired flight-path angle per rad of goal elevation
    gamma_max_rad: float = math.radians(15.0)
    airspeed_target_mps: float = 250.0
    k_speed_per_s: float = 0.5  #: thrust change per (kg * m/s) of speed error

    name = "scripted"

    @classmethod
    def for_aircraft(cls, aircraft: AircraftConfig | str) -> "ScriptedPilot":
        """The pilot with the aircraft file's ``[pilot]`` settings (none for the f16: the defaults above)."""
        ac = load_aircraft(aircraft) if isinstance(aircraft, str) else aircraft
        return from_mapping(cls, dict(ac.pilot), where=f"{ac.name}.pilot")

    def desired(self, core: GoalCore) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired (thrust_n, bank_rad, load_factor) for every aircraft of ``core``."""
        b = core.backend
        north, east, alt = b.get("north_m"), b.get("east_m"), b.get("altitude_m")
        v, psi, gam = b.get("airspeed_mps"), b.get("heading_rad"), b.get("flight_path_rad")
        k = np.minimum(core.active, core.n_goals - 1)
        g = core.goals[np.arange(core.n), k]
        dn, de, dh = g[:, 0] - north, g[:, 1] - east, g[:, 2] - alt
        az_err = np.angle(np.exp(1j * (np.arctan2(de, dn) - psi)))
        bank_max = core.limits[2]
        phi_des = np.clip(self.k_bank * az_err, -bank_max, bank_max)
        elev = np.arctan2(dh, np.hypot(dn, de))
        gam_des = np.clip(self.k_alt * elev, -self.gamma_max_rad, self.gamma_max_rad)
        phi_cmd = core.cmd_b
        n_des = np.cos(gam) / np.maximum(np.cos(phi_cmd), 0.2) + v / G0_MPS2 * self.k_gamma * (gam_des - gam)
        mass = b.get("mass_kg")
        t_des = b.get("thrust_n") + self.k_speed_per_s * mass * (self.airspeed_target_mps - v)
        return t_des, phi_des, n_des

    def act(self, core: GoalCore) -> np.ndarray:
        """One Discrete(27) action per aircraft moving each held command towards its target."""
        t_des, phi_des, n_des = self.desired(core)
        inc = core.increments
        choice_t = _towards(core.cmd_t, t_des, inc[0])
        choice_b = _towards(core.cmd_b, phi_des, inc[1])
        choice_n = _towards(core.cmd_n, n_des, inc[2])
        return encode_action(choice_t, choice_b, choice_n)


def _towards(current: np.ndarray, target: np.ndarray, step: float) -> np.ndarray:
    """DOWN, HOLD or UP: the choice that brings ``current`` nearest ``target``."""
    err = target - current
    return np.where(err > 0.5 * step, UP, np.where(err < -0.5 * step, DOWN, HOLD)).astype(np.int64)
