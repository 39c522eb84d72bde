"""JSBSim backend: n aircraft of JSBSim's bundled ``f16`` behind :class:`DynamicsBackend`.

Each aircraft is one ``jsbsim.FGFDMExec`` running at JSBSim's default 120 Hz; one agent
step of ``agent_dt_s`` is ``agent_dt_s * 120`` ``run()`` calls under held commands
(T, phi, n). The commands go to an inner-loop autopilot that runs inside JSBSim
(:mod:`harness.dynamics.autopilot`, an XML ``<system>`` added to a private copy of the
model), so Python touches only three command properties and a dozen state properties per
agent step.

Frame and units (the point-mass backend's): the aircraft flies JSBSim's WGS84 earth near
the reference point ``(reference_lat_deg, reference_lon_deg)`` of the ``[jsbsim]`` section
(default 0 N, 0 E: on the equator the meridians are parallel, so grid north is true north
everywhere in the world box). Positions are the equirectangular map of geodetic
latitude/longitude with the meridian and normal radii of curvature at the reference point::

    north_m = M0 (lat - lat0),   east_m = N0 cos(lat0) (lon - lon0)

(scale error < 1e-4 within 100 km of the reference point; distances are measured at
sea level, so an aircraft at altitude h covers h / 6371 km less map distance than its
path length: 0.16 % at 10 km). ``altitude_m`` is ``position/h-sl-ft``, ``heading_rad``
the ground-track angle ``flight-path/psi-gt-rad`` wrapped to [-pi, pi) (no wind: equal to
the air-relative course), ``flight_path_rad`` is ``flight-path/gamma-rad``, airspeed the
true airspeed, bank the roll angle phi, ``load_factor`` the measured specific force
normal to the velocity (``ap/n-measured``, in g0), thrust the engine's
``propulsion/engine/thrust-lbs``, fuel all tanks, mass the total mass.

Divergence: JSBSim's ``run()`` returning False or raising -> ``SIM_ERROR``; NaN/inf in
the state -> ``NON_FINITE``; the in-JSBSim monitor flags, every frame, altitude below
0 m or any ground-reaction force (``GROUND``), measured load factor outside
``[load_factor_min, load_factor_max]`` of ``[jsbsim]`` (``OVERLOAD``, F-16 structural
+9/-3 g), airspeed outside the twin's envelope (``AIRSPEED``) and |gamma| above the twin's
``flight_path_max_rad`` (``FLIGHT_PATH``, kept for parity with the point mass). The step of
a flagged aircraft stops at that frame; it reports its last finite state and stays frozen
until reset.

Batching: ``n_workers > 1`` spreads the aircraft over worker processes
(:class:`_WorkerPool`, one pipe each, one round trip per agent step); results are
bit-identical to the in-process backend.
"""

from __future__ import annotations

import math
import os
import pickle
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import traceback
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np

from harness.config import AircraftConfig, ConfigError, from_mapping, require
from harness.disturbance import WIND_FIELDS, as_disturbance
from harness.dynamics.autopilot import (
    AIR_RATE_PROPS,
    GYRO_RATE_PROPS,
    RATE_GYROS,
    AutopilotParams,
    MonitorLimits,
    autopilot_params,
    system_xml,
)
from harness.dynamics.base import INITIAL_FIELDS, STATE_FIELDS, Divergence, DynamicsBackend
from harness.units import DEG_TO_RAD, FT_TO_M, KG_TO_LB, LB_TO_KG, LBF_TO_N, M_TO_FT, MPS_TO_FPS, N_TO_LBF

os.environ.setdefault("JSBSIM_DEBUG", "0")  # JSBSim prints its banner at construction unless this is 0
import jsbsim  # noqa: E402

#: WGS84 ellipsoid (JSBSim's default planet): semi-major axis and first eccentricity squared.
WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class JSBSimParams:
    """The ``[jsbsim]`` section of an aircraft file."""

    model: str = "f16"  #: JSBSim aircraft folder in the jsbsim wheel
    dt_s: float = 1.0 / 120.0  #: JSBSim integration step (its default)
    reference_lat_deg: float = 0.0  #: geodetic latitude of the local frame's origin
    reference_lon_deg: float = 0.0  #: longitude of the local frame's origin
    load_factor_max: float = 9.0  #: structural limit (F-16: +9 g)
    load_factor_min: float = -3.0  #: structural limit (F-16: -3 g)
    flaperon_lift_fix: bool = True  #: zero the f16's spurious roll-induced flaperon lift (docs/jsbsim.md)
    #: what the model's FCS and the autopilot take their rates from in turbulence: "body" (rate gyros on
    #: the airframe) or "air" (the wheel's f16: rates against the turbulent air); the same in calm air
    rate_gyros: str = "body"
    #: tanks that get the fuel (split evenly, each up to its capacity); the model's other tanks stay empty
    #: (f16: the two internal wing tanks 0, 1; the external tanks 2, 3 stay empty)
    fuel_tanks: tuple[int, ...] = (0, 1)
    #: the envelope in the trim-failure message (what the model can trim for in level flight)
    trim_envelope: str = "level flight: ~100-280 m/s at sea level, ~220-260 m/s at 12 km"

    def validate(self) -> None:
        require(0 < self.dt_s <= 0.1, f"jsbsim.dt_s={self.dt_s!r} must lie in (0, 0.1] seconds")
        require(
            self.rate_gyros in RATE_GYROS,
            f"jsbsim.rate_gyros={self.rate_gyros!r} is not known; use one of {list(RATE_GYROS)}",
        )
        require(
            abs(self.reference_lat_deg) <= 80,
            f"jsbsim.reference_lat_deg={self.reference_lat_deg!r} must lie in [-80, 80]",
        )
        require(
            self.load_factor_max > 1 > self.load_factor_min,
            f"jsbsim: need load_factor_min < 1 < load_factor_max, got {self.load_factor_min}, {self.load_factor_max}",
        )
        require(
            len(self.fuel_tanks) >= 1
            and len(set(self.fuel_tanks)) == len(self.fuel_tanks)
            and all(t >= 0 for t in self.fuel_tanks),
            f"jsbsim.fuel_tanks={list(self.fuel_tanks)!r} must list distinct tank numbers >= 0 (e.g. [0, 1])",
        )


def jsbsim_params(section: Mapping[str, Any]) -> JSBSimParams:
    """Validate the aircraft file's ``[jsbsim]`` table into :class:`JSBSimParams`."""
    return from_mapping(JSBSimParams, dict(section), where="jsbsim")


class _QuietLogger(jsbsim.FGLogger):
    """Swallows JSBSim's console output; keeps the last warnings/errors for error messages."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[str] = []
        self._level = 0
        self._buf: list[str] = []

    def set_level(self, level) -> None:  # noqa: D102 - FGLogger callback
        self._level = int(level)
        self._buf = []

    def message(self, message: str) -> None:  # noqa: D102
        self._buf.append(message)

    def flush(self) -> None:  # noqa: D102
        if self._level >= int(jsbsim.LogLevel.WARN) and self._buf:
            self.records = (self.records + ["".join(self._buf).strip()])[-20:]
        self._buf = []

    def file_location(self, filename: str, line: int) -> None:  # noqa: D102
        pass

    def format(self, format) -> None:  # noqa: D102, A002
        pass


_LOGGER: _QuietLogger | None = None


def _silence_jsbsim(verbose: bool) -> None:
    global _LOGGER
    if verbose:
        jsbsim.set_logger(jsbsim.DefaultLogger())
    elif _LOGGER is None or jsbsim.get_logger() is not _LOGGER:
        _LOGGER = _QuietLogger()
        jsbsim.set_logger(_LOGGER)


def _recent_jsbsim_messages() -> str:
    return " | ".join(_LOGGER.records[-3:]) if _LOGGER and _LOGGER.records else ""


# --------------------------------------------------------------------------------------
# A private copy of the model with the autopilot system added
# --------------------------------------------------------------------------------------


class _ModelDir:
    """Temporary JSBSim aircraft folder: the wheel's model plus the generated autopilot.

    The model XML is copied with ``<system file="uav_autopilot"/>`` inserted before its
    ``<flight_control>`` (so the autopilot runs first in every frame) and its ``<output>``
    elements removed (no data-log files). With ``body_gyros`` the autopilot senses body rates and
    every air rate its ``<flight_control>`` reads becomes one of those gyros (its aerodynamics keep
    the air rates: damping is the air's); :data:`harness.dynamics.autopilot.RATE_GYROS`.
    Deleted on :meth:`cleanup` / interpreter exit.
    """

    def __init__(
        self,
        model: str,
        ap: AutopilotParams,
        limits: MonitorLimits,
        dt_s: float,
        flaperon_lift_fix: bool = False,
        body_gyros: bool = False,
    ) -> None:
        self.root = Path(jsbsim.get_default_root_dir())
        src = self.root / "aircraft" / model
        if not (src / f"{model}.xml").is_file():
            raise ConfigError(
                f"jsbsim.model={model!r}: no {src / (model + '.xml')}; use a model folder of the jsbsim wheel"
            )
        text = (src / f"{model}.xml").read_text()
        engine = ET.fromstring(text).find("propulsion/engine")
        if engine is None:
            raise ConfigError(f"jsbsim.model={model!r} has no <engine>; the autopilot needs one engine")
        eng_xml = ET.parse(self.root / "engine" / f"{engine.get('file')}.xml").getroot()
        self.engine_file = engine.get("file")
        mil = eng_xml.findtext("milthrust")  # turbines only; None for a piston engine (autopilot fcs = "direct")
        self.thrust_mil_lbf = float(mil) if mil is not None else None
        self.tank_capacity_lb: list[float] = []
        for tank in ET.fromstring(text).findall("propulsion/tank"):
            capacity = tank.findtext("capacity")
            if capacity is None:
                raise ConfigError(f"jsbsim.model={model!r} has a <tank> without <capacity>; the fuel model needs one")
            self.tank_capacity_lb.append(float(capacity))
        if "<flight_control" not in text:
            raise ConfigError(
                f"jsbsim.model={model!r} has no <flight_control>; the autopilot builds on the model's FCS"
            )
        text = text.replace("<flight_control", '<system file="uav_autopilot"/>\n <flight_control', 1)
        if flaperon_lift_fix:
            text, n_sub = re.subn(
                r'(<pure_gain name="fcs/flaperon-mix-rad">.*?<gain>)[^<]*(</gain>)',
                r"\g<1>0.0\g<2>",
                text,
                count=1,
                flags=re.S,
            )
            if n_sub != 1:
                raise ConfigError(
                    f"jsbsim.flaperon_lift_fix=true but model {model!r} has no fcs/flaperon-mix-rad gain; "
                    f"set flaperon_lift_fix = false for this model"
                )
        if body_gyros:
            start = text.index("<flight_control")  # checked above
            end = max(text.find("</flight_control>", start), start)  # an empty <flight_control/>: nothing to read
            fcs = text[start:end]
            for air, gyro in zip(AIR_RATE_PROPS, GYRO_RATE_PROPS):
                fcs = fcs.replace(air, gyro)
            text = text[:start] + fcs + text[end:]
        # data-log outputs carry attributes (name, type); component <output>s never do
        text = re.sub(r"<output\s[^>]*/>|<output\s[^>]*>.*?</output>", "", text, flags=re.S)
        self.path = Path(tempfile.mkdtemp(prefix="uav-harness-jsbsim-"))
        dst = self.path / "aircraft" / model
        shutil.copytree(src, dst)
        (dst / f"{model}.xml").write_text(text)
        (dst / "Systems").mkdir(exist_ok=True)
        (dst / "Systems" / "uav_autopilot.xml").write_text(
            system_xml(ap, limits, self.thrust_mil_lbf, dt_s, body_gyros)
        )
        self.model = model
        self.direct_fcs = ap.fcs == "direct"
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.path), True)

    def cleanup(self) -> None:
        self._finalizer()


# --------------------------------------------------------------------------------------
# One aircraft
# --------------------------------------------------------------------------------------

_STATE_PROPS = (
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-ft",
    "velocities/vt-fps",
    "flight-path/psi-gt-rad",
    "flight-path/gamma-rad",
    "attitude/phi-rad",
    "ap/n-measured",
    "propulsion/engine/thrust-lbs",
    "propulsion/total-fuel-lbs",
    "inertia/weight-lbs",
)
_N_STATE = len(STATE_FIELDS)


def _node(pm: jsbsim.FGPropertyManager, name: str) -> jsbsim.FGPropertyNode:
    """Property node ``name`` of a loaded model; RuntimeError when the model lacks it."""
    node = pm.get_node(name)
    if node is None:
        raise RuntimeError(f"JSBSim model lacks the property {name!r}; is the autopilot system loaded?")
    return node


class _Aircraft:
    """One FGFDMExec with the autopilot; converts between SI fields and JSBSim properties."""

    def __init__(self, md: _ModelDir, p: JSBSimParams, verbose: bool, disturbance=None, index: int = 0) -> None:
        self.md, self.p, self.verbose = md, p, verbose
        self._build()
        self.wind = None  #: harness.dynamics.jsbsim_wind.JSBSimWind when a disturbance is set (None: calm air)
        if disturbance is not None and disturbance.active:
            from harness.dynamics.jsbsim_wind import JSBSimWind

            self.wind = JSBSimWind(self.fdm, disturbance, index)
        lat0 = p.reference_lat_deg * DEG_TO_RAD
        s2 = WGS84_E2 * math.sin(lat0) ** 2
        self.lat0, self.lon0 = lat0, p.reference_lon_deg * DEG_TO_RAD
        self.m0 = WGS84_A_M * (1 - WGS84_E2) / (1 - s2) ** 1.5  # meridian radius of curvature
        self.n0c = WGS84_A_M / math.sqrt(1 - s2) * math.cos(lat0)  # normal radius * cos(lat0)
        self.state = np.zeros(_N_STATE)

    def _build(self) -> None:
        fdm = jsbsim.FGFDMExec(str(self.md.root))
        fdm.set_debug_level(1 if self.verbose else 0)
        ok = fdm.load_model_with_paths(
            self.md.model, str(self.md.path / "aircraft"), str(self.md.root / "engine"), str(self.md.root / "systems")
        )
        if not ok:
            raise RuntimeError(f"JSBSim could not load model {self.md.model!r}: {_recent_jsbsim_messages()}")
        fdm.set_dt(self.p.dt_s)
        fdm.disable_output()
        self.fdm = fdm
        pm = fdm.get_property_manager()
        self._nodes = [_node(pm, k) for k in _STATE_PROPS]
        self._code_node = _node(pm, "ap/divergence-code")
        self._cmd_nodes = [_node(pm, k) for k in ("ap/thrust-cmd-lbs", "ap/bank-cmd-rad", "ap/nz-cmd")]
        # autopilot component outputs survive reset_to_initial_conditions: zeroed on every reset
        self._ap_outputs = [
            _node(pm, name)
            for name in (line.split(" ")[0] for line in fdm.get_property_catalog() if line.startswith("ap/"))
            if name not in ("ap/nz-cmd",)
        ]

    def reset(self, init: Mapping[str, float], rebuild: bool = False) -> None:
        """Set the ic/ properties, re-initialise (reusing this FGFDMExec) and trim level."""
        if rebuild:
            self._build()
            if self.wind is not None:
                self.wind.bind(self.fdm)
        fdm = self.fdm
        if self.wind is not None:
            self.wind.before_ic(fdm)
        lat = self.lat0 + float(init["north_m"]) / self.m0
        lon = self.lon0 + float(init["east_m"]) / self.n0c
        for node in self._ap_outputs:
            node.set_double_value(0.0)
        fdm["ap/nz-cmd"] = 1.0
        fdm["simulation/terminate"] = 0.0
        fdm["simulation/frame"] = 0.0
        for k, v in (
            ("ic/lat-geod-rad", lat),
            ("ic/long-gc-rad", lon),
            ("ic/h-sl-ft", float(init["altitude_m"]) * M_TO_FT),
            ("ic/vt-fps", float(init["airspeed_mps"]) * MPS_TO_FPS),
            ("ic/psi-true-rad", float(init["heading_rad"])),
            ("ic/gamma-rad", float(init["flight_path_rad"])),
            ("ic/phi-rad", 0.0),
            ("ic/beta-rad", 0.0),
            ("ic/p-rad_sec", 0.0),
            ("ic/q-rad_sec", 0.0),
            ("ic/r-rad_sec", 0.0),
        ):
            fdm[k] = v
        if self.wind is not None:
            self.wind.set_ic(fdm, init)
        fdm.reset_to_initial_conditions(0)  # also refills the tanks to the model's defaults: set them after
        fuel_lb = max(float(init["fuel_kg"]), 0.0) * KG_TO_LB
        tanks = self.p.fuel_tanks
        for t in range(len(self.md.tank_capacity_lb)):
            cap = self.md.tank_capacity_lb[t] if t in tanks else 0.0
            fdm[f"propulsion/tank[{t}]/contents-lbs"] = min(fuel_lb / len(tanks), cap)
        fdm["propulsion/set-running"] = -1
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        try:
            fdm["simulation/do_simple_trim"] = 1  # full trim: steady flight at the ic flight-path angle
        except jsbsim.TrimFailureError as e:
            raise ValueError(
                f"JSBSim could not trim {self.md.model} for steady flight at altitude {init['altitude_m']} m, "
                f"airspeed {init['airspeed_mps']} m/s, flight path {init['flight_path_rad']} rad ({e}); "
                f"start inside the trimmable envelope ({self.p.trim_envelope})"
            ) from None
        fdm["ap/thrust-cmd-lbs"] = fdm["propulsion/engine/thrust-lbs"]
        if self.md.direct_fcs:  # the PI thrust loop starts from the trimmed throttle (no bump at engagement)
            fdm["ap/throttle-trim-norm"] = fdm["fcs/throttle-cmd-norm"]
        fdm["ap/bank-cmd-rad"] = 0.0
        fdm["ap/nz-cmd"] = math.cos(float(init["flight_path_rad"]))
        fdm["ap/engaged"] = 1.0
        if self.wind is not None:
            self.wind.after_trim(fdm)
        self.read_state()

    def read_state(self) -> bool:
        """Read the JSBSim state into SI fields; False (state kept) when any value is non-finite."""
        v = [n.get_double_value() for n in self._nodes]
        if not all(math.isfinite(x) for x in v):
            return False
        lat, lon, h_ft, vt, psi, gam, phi, nz, t_lbf, fuel_lb, w_lb = v
        s = self.state
        s[0] = self.m0 * (lat - self.lat0)
        s[1] = self.n0c * (lon - self.lon0)
        s[2] = h_ft * FT_TO_M
        s[3] = vt * FT_TO_M
        s[4] = (psi + math.pi) % (2.0 * math.pi) - math.pi
        s[5] = gam
        s[6] = phi
        s[7] = nz
        s[8] = t_lbf * LBF_TO_N
        s[9] = fuel_lb * LB_TO_KG
        s[10] = w_lb * LB_TO_KG
        return True

    def step(self, thrust_n: float, bank_rad: float, load_factor: float, n_frames: int) -> int:
        """Fly ``n_frames`` JSBSim frames under held commands; returns a Divergence code."""
        t, b, n = self._cmd_nodes
        t.set_double_value(float(thrust_n) * N_TO_LBF)
        b.set_double_value(float(bank_rad))
        n.set_double_value(float(load_factor))
        run = self.fdm.run
        ok = True
        shear = self.wind.update_shear if self.wind is not None and self.wind.shear else None
        try:
            for _ in range(n_frames):  # the monitor sets simulation/terminate: run() returns False
                if shear is not None:
                    shear()
                if not run():
                    ok = False
                    break
        except Exception:  # JSBSim raises on e.g. geographic errors after a blow-up
            return int(Divergence.SIM_ERROR)
        code = 0 if ok else int(self._code_node.get_double_value()) or int(Divergence.SIM_ERROR)
        if not self.read_state():
            return int(Divergence.NON_FINITE)
        return code


# --------------------------------------------------------------------------------------
# Worker processes
# --------------------------------------------------------------------------------------


def _worker_main(conn: Connection) -> None:
    """Serve one block of aircraft over ``conn``: reset/step commands in, state arrays out."""
    try:
        aircraft, n, agent_dt_s, options = conn.recv()
        be = JSBSimBackend(aircraft, n=n, agent_dt_s=agent_dt_s, n_workers=1, **options)
    except Exception:
        conn.send(("error", traceback.format_exc()))
        return
    conn.send(("ready", None))
    try:
        while True:
            msg = conn.recv_bytes()
            if msg == b"close":
                break
            try:
                if msg[:1] == b"s":  # hot path: step, raw float64 commands (3, n)
                    cmds = np.frombuffer(msg, dtype=np.float64, offset=8).reshape(3, n)
                    codes = be.step(cmds[0], cmds[1], cmds[2])
                elif msg[:1] == b"d":  # turbulence seeds: pickled (index, seeds)
                    idx, seeds = pickle.loads(msg[8:])
                    be.seed_disturbance(idx, seeds)
                    codes = be._code
                else:  # reset: pickled (index, initial)
                    idx, initial = pickle.loads(msg[8:])
                    be.reset(idx, initial)
                    codes = be._code
            except Exception as e:  # reported to the parent, which re-raises; the worker keeps serving
                kind = b"V" if isinstance(e, ValueError) else b"R"
                conn.send_bytes(b"E" + kind + traceback.format_exc().encode())
                continue
            conn.send_bytes(codes.astype(np.float64).tobytes() + be._state.tobytes())
    except (EOFError, KeyboardInterrupt, BrokenPipeError, ConnectionResetError):
        pass
    finally:
        be.close()
        conn.close()


def _worker_entry(fd: int) -> None:
    """Entry point of a worker interpreter (``python -c``), talking over socket ``fd``."""
    _worker_main(Connection(fd))


class _WorkerPool:
    """Worker processes, each owning a contiguous block of the n aircraft.

    Workers are fresh interpreters (``subprocess`` + a socket pair wrapped in a
    ``multiprocessing.connection.Connection``), not ``multiprocessing.Process``: they need
    no ``if __name__ == "__main__"`` guard in the caller's script and inherit no threads.
    One message each way per agent step: raw float64 commands in, codes and the state
    block out.
    """

    def __init__(
        self, aircraft: AircraftConfig, n: int, agent_dt_s: float, n_workers: int, options: dict, verbose: bool
    ) -> None:
        self.blocks = [b for b in np.array_split(np.arange(n), min(n_workers, n)) if len(b)]
        self.conns: list[Connection] = []
        self.procs: list[subprocess.Popen] = []
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        self._finalizer = weakref.finalize(self, _WorkerPool._shutdown, self.conns, self.procs)
        for block in self.blocks:
            parent, child = socket.socketpair()
            code = f"from harness.dynamics.jsbsim_backend import _worker_entry; _worker_entry({child.fileno()})"
            proc = subprocess.Popen(
                [sys.executable, "-c", code],
                pass_fds=(child.fileno(),),
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=None if verbose else subprocess.DEVNULL,
            )
            child.close()
            conn = Connection(parent.detach())
            conn.send((aircraft, len(block), agent_dt_s, dict(options, index_offset=int(block[0]))))
            self.conns.append(conn)
            self.procs.append(proc)
        for w, conn in enumerate(self.conns):
            try:
                kind, payload = conn.recv()
            except EOFError:
                kind, payload = "error", f"worker exited with code {self.procs[w].wait()}"
            if kind != "ready":
                self.close()
                raise RuntimeError(f"JSBSim worker {w} failed to start:\n{payload}")

    @staticmethod
    def _shutdown(conns: list, procs: list) -> None:
        for c in conns:
            try:
                c.send_bytes(b"close")
            except Exception:
                pass
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for c in conns:
            c.close()

    def _receive_all(self, workers: list[int], code: np.ndarray, state: np.ndarray) -> None:
        """Read one reply from each of ``workers`` (all of them, so the pipes stay in step), then raise any error."""
        error: Exception | None = None
        for w in workers:
            try:
                msg = self.conns[w].recv_bytes()
            except (EOFError, OSError):
                error = error or RuntimeError(f"JSBSim worker {w} died (exit code {self.procs[w].poll()})")
                continue
            if msg[:1] == b"E":
                cls = ValueError if msg[1:2] == b"V" else RuntimeError
                error = error or cls(f"JSBSim worker {w} failed:\n{msg[2:].decode()}")
                continue
            block = self.blocks[w]
            arr = np.frombuffer(msg, dtype=np.float64)
            code[block] = arr[: len(block)].astype(np.int8)
            state[:, block] = arr[len(block) :].reshape(state.shape[0], len(block))
        if error is not None:
            raise error

    def step(self, cmds: np.ndarray, code: np.ndarray, state: np.ndarray) -> None:
        for w, block in enumerate(self.blocks):
            self.conns[w].send_bytes(b"s" + b"\0" * 7 + np.ascontiguousarray(cmds[:, block]).tobytes())
        self._receive_all(list(range(len(self.blocks))), code, state)

    def reset(self, idx: np.ndarray, initial: Mapping[str, np.ndarray], code: np.ndarray, state: np.ndarray) -> None:
        busy = []
        for w, block in enumerate(self.blocks):
            sel = np.nonzero(np.isin(idx, block))[0]
            if len(sel) == 0:
                continue
            local = idx[sel] - block[0]
            sub = {k: np.broadcast_to(np.asarray(initial[k], dtype=np.float64), idx.shape)[sel] for k in INITIAL_FIELDS}
            self.conns[w].send_bytes(b"r" + b"\0" * 7 + pickle.dumps((local, sub)))
            busy.append(w)
        self._receive_all(busy, code, state)

    def seed(self, idx: np.ndarray, seeds: np.ndarray, code: np.ndarray, state: np.ndarray) -> None:
        """Forward per-aircraft turbulence seeds to the workers owning ``idx``."""
        busy = []
        for w, block in enumerate(self.blocks):
            sel = np.nonzero(np.isin(idx, block))[0]
            if len(sel):
                self.conns[w].send_bytes(b"d" + b"\0" * 7 + pickle.dumps((idx[sel] - block[0], seeds[sel])))
                busy.append(w)
        self._receive_all(busy, code, state)

    def close(self) -> None:
        self._finalizer()


# --------------------------------------------------------------------------------------
# The backend
# --------------------------------------------------------------------------------------


class JSBSimBackend(DynamicsBackend):
    """n JSBSim ``f16`` aircraft flown by the inner-loop autopilot on (T, phi, n) commands.

    Args:
        aircraft: the aircraft config; uses its ``[jsbsim]`` and ``[autopilot]`` sections
            and the twin's envelope (``pointmass.airspeed_*``, ``flight_path_max_rad``).
        n: number of aircraft.
        agent_dt_s: seconds per agent step; must be a whole number of JSBSim steps.
        n_workers: 1 runs in-process; more spreads the aircraft over worker processes.
        dt_s: JSBSim step override (default ``jsbsim.dt_s``, 1/120 s).
        verbose: let JSBSim print to the console.
        reuse_exec: re-initialise each FGFDMExec on reset (default) instead of rebuilding it.
        autopilot: overrides of ``[autopilot]`` keys (tests and tuning).
    """

    name: ClassVar[str] = "jsbsim"

    def __init__(
        self,
        aircraft: AircraftConfig,
        n: int = 1,
        agent_dt_s: float = 1.0,
        n_workers: int = 1,
        dt_s: float | None = None,
        verbose: bool = False,
        reuse_exec: bool = True,
        autopilot: Mapping[str, Any] | None = None,
        disturbance=None,
        twin: str = "paper",
        index_offset: int = 0,
    ) -> None:
        super().__init__(n, agent_dt_s)
        self.aircraft = aircraft
        from harness.dynamics.pointmass_ext import TWIN_MODES

        if twin not in TWIN_MODES:  # the twin option shapes the point mass only: JSBSim is the reference
            raise ConfigError(f"twin={twin!r} is not known; use one of {list(TWIN_MODES)}")
        self.disturbance = as_disturbance(disturbance)
        n_rows = _N_STATE + (len(WIND_FIELDS) if self.disturbance.active else 0)
        jsb = dict(aircraft.jsbsim)
        if dt_s is not None:
            jsb["dt_s"] = float(dt_s)
        self.params = jsbsim_params(jsb)
        self.autopilot = autopilot_params({**aircraft.autopilot, **(autopilot or {})})
        frames = self.agent_dt_s / self.params.dt_s
        self.frames_per_step = int(round(frames))
        if self.frames_per_step < 1 or abs(frames - self.frames_per_step) > 1e-6:
            raise ValueError(
                f"agent_dt_s={agent_dt_s!r} is not a whole number of JSBSim steps dt_s={self.params.dt_s!r}; "
                f"choose agent_dt_s as a multiple of dt_s"
            )
        self.reuse_exec = bool(reuse_exec)
        self._state = np.zeros((n_rows, self.n))  #: STATE_FIELDS, then WIND_FIELDS when disturbed
        self._code = np.zeros(self.n, dtype=np.int8)
        self._reset_once = np.zeros(self.n, dtype=bool)
        self._pool: _WorkerPool | None = None
        self._sims: list[_Aircraft] = []
        self._md: _ModelDir | None = None
        if int(n_workers) > 1 and self.n > 1:
            options = dict(
                dt_s=dt_s,
                verbose=verbose,
                reuse_exec=reuse_exec,
                autopilot=dict(autopilot or {}),
                disturbance=self.disturbance,
                twin=twin,
            )
            self._pool = _WorkerPool(aircraft, self.n, self.agent_dt_s, int(n_workers), options, verbose)
            self.n_workers = len(self._pool.blocks)
        else:
            self.n_workers = 1
            _silence_jsbsim(verbose)
            pm = aircraft.pointmass
            limits = MonitorLimits(
                pm.airspeed_min_mps,
                pm.airspeed_max_mps,
                pm.flight_path_max_rad,
                self.params.load_factor_min,
                self.params.load_factor_max,
            )
            self._md = _ModelDir(
                self.params.model,
                self.autopilot,
                limits,
                self.params.dt_s,
                self.params.flaperon_lift_fix,
                body_gyros=self.params.rate_gyros == "body" and self.disturbance.has_turbulence,
            )
            self._sims = [
                _Aircraft(self._md, self.params, verbose, self.disturbance, index_offset + i) for i in range(self.n)
            ]

    def reset(self, index: np.ndarray, initial: Mapping[str, np.ndarray]) -> None:
        idx = np.atleast_1d(np.asarray(index, dtype=np.int64))
        missing = [k for k in INITIAL_FIELDS if k not in initial]
        if missing:
            raise KeyError(f"reset() needs initial fields {missing}; required: {list(INITIAL_FIELDS)}")
        if self._pool is not None:
            self._pool.reset(idx, initial, self._code, self._state)
            return
        cols = {k: np.broadcast_to(np.asarray(initial[k], dtype=np.float64), idx.shape) for k in INITIAL_FIELDS}
        for j, i in enumerate(idx):
            sim = self._sims[i]
            sim.reset({k: cols[k][j] for k in INITIAL_FIELDS}, rebuild=not self.reuse_exec and self._reset_once[i])
            self._reset_once[i] = True
            self._store(i, sim)
            self._code[i] = 0

    def _store(self, i: int, sim: "_Aircraft") -> None:
        self._state[:_N_STATE, i] = sim.state
        if sim.wind is not None:
            self._state[_N_STATE:, i] = sim.wind.read()

    def seed_disturbance(self, index: np.ndarray, seeds) -> None:
        """Seed the turbulence of aircraft ``index`` (one seed each) for their next reset (no-op in calm air)."""
        if not self.disturbance.has_turbulence:
            return
        idx = np.atleast_1d(np.asarray(index, dtype=np.int64))
        seeds = np.broadcast_to(np.asarray(seeds, dtype=np.int64), idx.shape)
        if self._pool is not None:
            self._pool.seed(idx, seeds, self._code, self._state)
            return
        for i, sd in zip(idx.tolist(), seeds.tolist()):
            self._sims[i].wind.seed(sd)

    def step(self, thrust_n: np.ndarray, bank_rad: np.ndarray, load_factor: np.ndarray) -> np.ndarray:
        cmds = np.empty((3, self.n))
        cmds[0], cmds[1], cmds[2] = thrust_n, bank_rad, load_factor
        if self._pool is not None:
            self._pool.step(cmds, self._code, self._state)
            return self._code
        for i, sim in enumerate(self._sims):
            if self._code[i] != 0:
                continue
            code = sim.step(cmds[0, i], cmds[1, i], cmds[2, i], self.frames_per_step)
            self._store(i, sim)
            self._code[i] = code
        return self._code

    def get(self, name: str) -> np.ndarray:
        if name in WIND_FIELDS:  # read back from JSBSim's atmosphere (zeros in calm air)
            if self._state.shape[0] > _N_STATE:
                return self._state[_N_STATE + WIND_FIELDS.index(name)]
            return np.zeros(self.n)
        try:
            return self._state[STATE_FIELDS.index(name)]
        except ValueError:
            raise KeyError(f"unknown state field {name!r}; known fields: {', '.join(STATE_FIELDS)}") from None

    def fdm(self, i: int = 0) -> "jsbsim.FGFDMExec":
        """The FGFDMExec of aircraft ``i`` (in-process backends only), for inspection and tests."""
        if self._pool is not None:
            raise RuntimeError("fdm() is only available with n_workers=1")
        return self._sims[i].fdm

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        self._sims = []
        if self._md is not None:
            self._md.cleanup()
            self._md = None
