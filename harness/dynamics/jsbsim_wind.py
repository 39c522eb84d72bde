"""Wind and turbulence on the JSBSim backend, with JSBSim's own models.

One :class:`JSBSimWind` per aircraft (FGFDMExec) applies a :class:`harness.disturbance.Disturbance`:

* **Steady wind**: ``atmosphere/wind-north-fps`` / ``wind-east-fps`` (the air mass velocity,
  so ground velocity = air velocity + wind). The initial condition is set so that the
  aircraft starts with the requested *air-relative* speed, heading and flight path and no
  sideslip: the IC's wind is cleared first (``ic/vw-mag-fps = 0``: the IC object outlives
  resets) and the body turned onto the air velocity (``ic/beta-rad = 0``), the calm IC is set
  as usual, then ``ic/vw-mag-fps`` and ``ic/vw-dir-deg`` (the direction the wind blows towards;
  these keep the ground velocity), then the ground velocity
  ``ic/vn-fps, ic/ve-fps, ic/vd-fps`` = air velocity + wind (these keep the wind);
  ``reset_to_initial_conditions`` copies the IC's wind into ``atmosphere/wind-*``
  (``FGFDMExec::Initialize``), so JSBSim's trim is flown in the wind. With shear, the wind
  is re-set from the current altitude before every JSBSim frame.
* **Turbulence**: ``atmosphere/turb-type = 3`` (Milspec Dryden, MIL-F-8785C intensities and
  scale lengths), ``atmosphere/turbulence/milspec/severity`` (probability-of-exceedance
  curve: light 3, moderate 4, severe 6) and ``.../windspeed_at_20ft_AGL-fps`` (15/30/45 kt),
  switched on after the trim; JSBSim re-initialises its filters at every reset. Its random
  stream is ``atmosphere/randomseed`` (a generator of its own, independent of the
  FGFDMExec's), seeded from the disturbance seed and the aircraft's index at construction
  and again by :meth:`seed` (the evaluation's per-trial seeds).

Read-back (``wind_north_mps`` ... ``gust_down_mps``, :data:`harness.disturbance.WIND_FIELDS`):
``atmosphere/total-wind-*-fps`` (steady + turbulence) and ``atmosphere/turb-*-fps``.
"""

from __future__ import annotations

import math

import numpy as np

from harness.disturbance import Disturbance
from harness.dynamics.pointmass_ext import stream_state
from harness.units import FT_TO_M, M_TO_FT, MPS_TO_FPS

#: Properties read back after every step, in the order of WIND_FIELDS.
READ_PROPS = (
    "atmosphere/total-wind-north-fps",
    "atmosphere/total-wind-east-fps",
    "atmosphere/total-wind-down-fps",
    "atmosphere/turb-north-fps",
    "atmosphere/turb-east-fps",
    "atmosphere/turb-down-fps",
)


def jsbsim_seed(seed: int, index: int) -> int:
    """A non-negative 31-bit seed for JSBSim's ``atmosphere/randomseed`` (an int there)."""
    return stream_state(seed, index) % (2**31 - 1)


class JSBSimWind:
    """The disturbance of one JSBSim aircraft (see the module docstring)."""

    def __init__(self, fdm, disturbance: Disturbance, index: int) -> None:
        self.d = disturbance
        self.un, self.ue = disturbance.unit_vector()
        self.shear = disturbance.shear_mps_per_km != 0.0
        self.turb = disturbance.jsbsim_turbulence()
        self.seed_value = jsbsim_seed(disturbance.seed, index)
        self._pending_seed = True
        self.bind(fdm)

    def bind(self, fdm) -> None:
        """Look up the property nodes of ``fdm`` (again after a rebuilt FGFDMExec)."""
        pm = fdm.get_property_manager()
        self._read_nodes = [pm.get_node(k) for k in READ_PROPS]
        self._h_node = pm.get_node("position/h-sl-ft")
        self._wn_node = pm.get_node("atmosphere/wind-north-fps")
        self._we_node = pm.get_node("atmosphere/wind-east-fps")
        self._pending_seed = True

    def seed(self, seed: int) -> None:
        """Use ``seed`` for the turbulence stream from the next reset on."""
        self.seed_value = jsbsim_seed(int(seed), 0)
        self._pending_seed = True

    def wind_fps(self, altitude_m: float) -> tuple[float, float]:
        s = float(self.d.wind_speed_mps(altitude_m)) * MPS_TO_FPS
        return s * self.un, s * self.ue

    def before_ic(self, fdm) -> None:
        """Calm IC with the air velocity on the body axis, turbulence off, before the usual ic/ properties.

        The IC object keeps the last episode's state: clearing its wind turns its ground velocity
        into an air velocity off the body axis (a sideslip), and the calm sequence's
        ``ic/beta-rad = 0`` would then turn the heading onto it. ``ic/beta-rad = 0`` here first
        puts the body back on the air velocity, the state the calm sequence expects.
        """
        fdm["atmosphere/turb-type"] = 0
        fdm["ic/vw-mag-fps"] = 0.0
        fdm["ic/beta-rad"] = 0.0

    def set_ic(self, fdm, init) -> None:
        """Wind into the IC, then ground velocity = requested air velocity + wind (no sideslip)."""
        wn, we = self.wind_fps(float(init["altitude_m"]))
        if wn == 0.0 and we == 0.0:
            return
        fdm["ic/vw-mag-fps"] = math.hypot(wn, we)
        fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn))
        v = float(init["airspeed_mps"]) * MPS_TO_FPS
        psi, gam = float(init["heading_rad"]), float(init["flight_path_rad"])
        fdm["ic/vn-fps"] = v * math.cos(gam) * math.cos(psi) + wn
        fdm["ic/ve-fps"] = v * math.cos(gam) * math.sin(psi) + we
        fdm["ic/vd-fps"] = -v * math.sin(gam)

    def after_trim(self, fdm) -> None:
        """Switch the turbulence on (with its seed) once the aircraft is trimmed."""
        turb_type, severity, w20_fps = self.turb
        if turb_type:
            if self._pending_seed:
                fdm["atmosphere/randomseed"] = self.seed_value
                self._pending_seed = False
            fdm["atmosphere/turbulence/milspec/severity"] = severity
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20_fps
            fdm["atmosphere/turb-type"] = turb_type

    def update_shear(self) -> None:
        """Steady wind at the current altitude (called before every frame when there is shear)."""
        wn, we = self.wind_fps(self._h_node.get_double_value() * FT_TO_M)
        self._wn_node.set_double_value(wn)
        self._we_node.set_double_value(we)

    def read(self) -> np.ndarray:
        """(6,) total wind and turbulence, m/s, in the order of WIND_FIELDS."""
        return np.array([n.get_double_value() for n in self._read_nodes]) / M_TO_FT
