"""Inner-loop autopilot that flies JSBSim's ``f16`` on the paper's commands (T, phi, n).

The autopilot is generated as a JSBSim ``<system>`` (XML) and runs inside JSBSim at the
simulation rate (120 Hz), ahead of the f16's own flight-control system (FCS) in every
frame. Python only writes three command properties per agent step, so the per-step
cost is independent of the loop rate. Design (reasons in ``docs/jsbsim.md``):

What the f16 FCS already does (``aircraft/f16/f16.xml``, channels Roll/Pitch/Yaw). Its
PID integrators are frozen in flight (their ``<trigger>`` is 1 above 20 kt), so:

* ``fcs/aileron-cmd-norm`` is a **roll-rate command**: surface = 4 cmd - 0.95 p/pi,
  i.e. cmd 1 ~ p = pi rad/s; measured p = 0.30 rad/s for cmd 0.1.
* ``fcs/elevator-cmd-norm`` is a **stick with alpha and pitch-rate feedback**
  (surface = 1.3 stick + 1.05 alpha + 1.86 q): steady stick maps to an angle of attack,
  *not* to a g command (the 0.02/g term is negligible); its g gain grows with dynamic
  pressure (measured 4.6 g per unit at 12.5 kPa, 10 g at 23 kPa).
* ``fcs/rudder-cmd-norm`` is summed with a yaw damper without washout (0.1055 * 100 r):
  in a steady turn it would fight the turn rate. (Its rudder kinematic restarts every
  frame from the yaw PID's output, so the command moves the rudder by at most 5/s x dt.)

What this autopilot adds:

* **Bank**: PI on the bank error (integrating only within ``bank_integrate_within_rad``)
  -> roll-rate command clipped to ``roll_rate_max_radps`` and rate-limited to
  ``roll_accel_max_radps2`` -> ``fcs/aileron-cmd-norm`` = p_cmd / pi.
* **Load factor**: PI on the load-factor error, scaled by 1 / (G * qbar) (gain
  scheduling on dynamic pressure, G = ``nz_gain_g_per_pa``), conditional anti-windup at
  the FCS stick limits -> ``fcs/elevator-cmd-norm`` (negative = pull). The measured
  load factor is the specific force normal to the velocity in the symmetry plane,
  ``n = Nz cos(alpha) + Nx sin(alpha)`` (body Nz, Nx at the CG, in g0 units), the
  quantity the point-mass ``n`` stands for. ``flap_lift_ff_gain`` feeds the f16's
  roll-induced flaperon lift forward (zero when the adapter's ``flaperon_lift_fix`` is on).
* **Earth compensation** (``earth_compensation``): JSBSim flies a round, rotating WGS84
  earth where level flight needs n = (g(h) - centrifugal - V^2/r - Coriolis)/g0, 0.3-1.3 %
  below 1. The target becomes ``n_cmd * n_level`` so n_cmd = 1 holds altitude as in the
  flat-earth point-mass twin.
* **Thrust**: exact inverse of the F100's steady-state law in JSBSim's FGTurbine,
  ``T = T_idle + (T_mil0 - T_idle) * MilTable * pos^2`` with the engine's own tables
  (``propulsion/engine/IdleThrust``, ``MilThrust``) at the current Mach and density
  altitude -> ``fcs/throttle-cmd-norm = pos / 2`` (the f16 throttle channel doubles it;
  pos > 1 is afterburner, excluded here). Below idle thrust the engine gives idle.
* **Turn coordination**: the wanted rudder position is a washed-out yaw damper minus a PI
  on sideslip; the FCS yaw path (damper + kinematic quirk) is inverted to the
  ``fcs/rudder-cmd-norm`` that puts the rudder there.

Divergence monitor (also XML, evaluated every frame): ``ap/divergence-code`` holds the
:class:`~harness.dynamics.base.Divergence` code of the first limit crossed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, Mapping

from harness.atmosphere import G0_MPS2
from harness.config import from_mapping, require
from harness.units import FT_TO_M, LBF_TO_N

#: Earth rotation rate used by JSBSim's WGS84 planet (rad/s).
EARTH_RATE_RADPS = 7.292115e-5
#: Standard gravity in ft/s^2 (JSBSim normalises accelerations/N* by it).
G0_FTPS2 = G0_MPS2 / FT_TO_M
#: Pa per lbf/ft^2 (JSBSim's aero/qbar-psf).
PA_PER_PSF = LBF_TO_N / FT_TO_M**2
#: The f16 FCS: aileron-cmd-norm 1 commands this roll rate (1 / 0.31821, fcs/roll-rate-norm).
F16_ROLL_RATE_PER_CMD_RADPS = 1.0 / 0.31821
#: The f16 FCS yaw channel: proportional gain of fcs/yaw-load-pid (its integrator is frozen).
F16_YAW_PID_KP = 0.1055
#: The f16 rudder kinematic (fcs/rudder-position): full travel -1 -> 1 in 0.4 s.
F16_RUDDER_RATE_PER_S = 2.0 / 0.4

#: Where flight controls can take their roll, pitch and yaw rates from (``[jsbsim] rate_gyros``):
#: ``"air"``, JSBSim's rates against the air (``velocities/[pqr]-aero-rad_sec``: the body's rates less
#: the rotation of its turbulence), as the wheel's f16 FCS reads them; ``"body"``, rate gyros that
#: sense the airframe's own rotation (the air rates plus that turbulence rotation, :func:`rate_gyro_xml`).
#: In air without turbulence the two are the same property values.
RATE_GYROS = ("body", "air")
#: JSBSim's rates against the air, p, q, r (rad/s).
AIR_RATE_PROPS = ("velocities/p-aero-rad_sec", "velocities/q-aero-rad_sec", "velocities/r-aero-rad_sec")
#: JSBSim's turbulence rotation in body axes, p, q, r (rad/s; FGAuxiliary: air rate = body rate - this).
TURB_RATE_PROPS = ("atmosphere/p-turb-rad_sec", "atmosphere/q-turb-rad_sec", "atmosphere/r-turb-rad_sec")
#: The body-rate gyros of :func:`rate_gyro_xml`, p, q, r (rad/s).
GYRO_RATE_PROPS = ("ap/p-gyro-rad_sec", "ap/q-gyro-rad_sec", "ap/r-gyro-rad_sec")
#: Last frame's TURB_RATE_PROPS, kept by :func:`rate_gyro_xml` for the next frame (rad/s).
_TURB_LAST_PROPS = ("ap/p-turb-last-rad_sec", "ap/q-turb-last-rad_sec", "ap/r-turb-last-rad_sec")


@dataclass(frozen=True)
class AutopilotParams:
    """Gains and limits of the JSBSim inner-loop autopilot (``[autopilot]`` in the aircraft file)."""

    bank_kp_per_s: float = 3.0  #: roll-rate command per bank error (rad/s per rad)
    bank_ki_per_s2: float = 1.5  #: integral gain on bank error (rad/s per rad s)
    bank_integrate_within_rad: float = 0.05  #: integrate the bank error only below this (no staircase overshoot)
    roll_rate_max_radps: float = 0.5  #: roll-rate command limit (29 deg/s; the env's bank steps are 10 deg/s)
    roll_accel_max_radps2: float = 1.0  #: rate limit of the roll-rate command (softens aileron kicks)
    nz_kp: float = 1.0  #: proportional gain on load-factor error (normalised by G qbar)
    nz_ki_per_s: float = 4.0  #: integral gain on load-factor error (normalised by G qbar)
    nz_gain_g_per_pa: float = 4.0e-4  #: measured stick effectiveness G: g per unit stick per Pa of qbar
    qbar_min_pa: float = 3_000.0  #: floor of qbar in the gain schedule (keeps gains finite at low speed)
    beta_kp: float = 5.0  #: rudder position (norm) per rad of sideslip
    beta_ki_per_s: float = 5.0  #: integral rudder position (norm) per rad s of sideslip
    yaw_damper_gain_per_radps: float = 10.55  #: washed-out yaw damper, rudder norm per rad/s (the f16's 0.1055 * 100)
    yaw_damper_washout_s: float = 1.0  #: washout time constant of the yaw damper
    flap_lift_ff_gain: float = 1.0  #: feedforward of the f16's roll-induced flaperon lift into the stick (0 = off)
    earth_compensation: bool = True  #: scale the n target by the level-flight n of the round rotating earth
    control_execrate: int = 2  #: bank, load-factor and yaw loops run every this many JSBSim frames (60 Hz)
    thrust_execrate: int = 4  #: throttle mapping runs every this many frames (30 Hz; the engine spools in ~0.3 s)
    slow_execrate: int = 12  #: earth-compensation term runs every this many frames (10 Hz; it drifts slowly)
    #: which flight-control system the loops drive: ``"f16"`` (the f16 FCS: roll-rate aileron command,
    #: alpha/q stick, turbine throttle inverted exactly) or ``"direct"`` (surface commands of a plain
    #: mechanical FCS such as the c172p's and a piston engine: roll-rate loop on the ailerons, pitch-rate
    #: damping on the elevator, PI thrust loop on the throttle, mixture leaned with air density)
    fcs: Literal["f16", "direct"] = "f16"
    roll_rate_kp_per_radps: float = 0.0  #: direct: aileron (norm) per rad/s of roll-rate error
    pitch_rate_damping_per_radps: float = 0.0  #: direct: elevator (norm) per rad/s of pitch rate (nose-down for q > 0)
    thrust_kp_per_lbf: float = 0.0  #: direct: throttle (norm) per lbf of thrust error
    thrust_ki_per_lbf_s: float = 0.0  #: direct: integral throttle per lbf s of thrust error
    throttle_min_norm: float = 0.0  #: direct: lowest throttle command (idle)
    mixture_per_density_ratio: float = 0.0  #: direct: mixture = min(1, this x rho/rho_sl); 0 leaves the mixture alone

    def validate(self) -> None:
        for name in ("control_execrate", "thrust_execrate", "slow_execrate"):
            require(getattr(self, name) >= 1, f"autopilot.{name}={getattr(self, name)!r} must be an integer >= 1")
        for name in (
            "bank_kp_per_s",
            "roll_rate_max_radps",
            "roll_accel_max_radps2",
            "nz_gain_g_per_pa",
            "qbar_min_pa",
            "yaw_damper_washout_s",
            "yaw_damper_gain_per_radps",
        ):
            require(getattr(self, name) > 0, f"autopilot.{name}={getattr(self, name)!r} must be > 0")
        for name in (
            "bank_ki_per_s2",
            "bank_integrate_within_rad",
            "flap_lift_ff_gain",
            "nz_kp",
            "nz_ki_per_s",
            "beta_kp",
            "beta_ki_per_s",
        ):
            require(getattr(self, name) >= 0, f"autopilot.{name}={getattr(self, name)!r} must be >= 0")
        if self.fcs == "direct":
            for name in ("roll_rate_kp_per_radps", "thrust_kp_per_lbf"):
                require(
                    getattr(self, name) > 0, f'autopilot.{name}={getattr(self, name)!r} must be > 0 with fcs = "direct"'
                )
            for name in ("pitch_rate_damping_per_radps", "thrust_ki_per_lbf_s", "mixture_per_density_ratio"):
                require(getattr(self, name) >= 0, f"autopilot.{name}={getattr(self, name)!r} must be >= 0")
            require(
                0 <= self.throttle_min_norm < 1,
                f"autopilot.throttle_min_norm={self.throttle_min_norm!r} must lie in [0, 1)",
            )


def autopilot_params(section: Mapping[str, Any]) -> AutopilotParams:
    """Validate the aircraft file's ``[autopilot]`` table into :class:`AutopilotParams`."""
    return from_mapping(AutopilotParams, dict(section), where="autopilot")


@dataclass(frozen=True)
class MonitorLimits:
    """Limits the in-JSBSim divergence monitor checks every frame (SI units)."""

    airspeed_min_mps: float
    airspeed_max_mps: float
    flight_path_max_rad: float
    load_factor_min: float
    load_factor_max: float


def _p(name: str) -> str:
    return f"<property>{name}</property>"


def _v(x: float) -> str:
    return f"<value>{x!r}</value>"


def rate_props(body_gyros: bool) -> tuple[str, str, str]:
    """The p, q, r properties that flight controls read: the gyros of :func:`rate_gyro_xml` or the air rates."""
    return GYRO_RATE_PROPS if body_gyros else AIR_RATE_PROPS


def rate_gyro_xml() -> str:
    """Components (for a channel that runs every frame, ahead of the FCS) that sense the airframe's rotation.

    JSBSim's frame runs the systems before FGAuxiliary, so an FCS reading an air rate gets last
    frame's ``body rate - turbulence rotation``. Each gyro adds back last frame's turbulence rotation
    (stored at the end of these components, after this frame's FGWinds), so it reads last frame's
    body rate with the same timing, and exactly the air rate wherever the turbulence rotation is 0.
    """
    out = []
    for gyro, air, turb, last in zip(GYRO_RATE_PROPS, AIR_RATE_PROPS, TURB_RATE_PROPS, _TURB_LAST_PROPS):
        out.append(
            f"""  <fcs_function name="{gyro}">
   <function><sum>{_p(air)}{_p(last)}</sum></function>
  </fcs_function>
  <pure_gain name="{last.replace("-last-rad_sec", "-keep")}">
   <input>{turb}</input> <gain>1</gain> <output>{last}</output>
  </pure_gain>
"""
        )
    return "".join(out)


def gyro_declarations_xml() -> str:
    """``<property>`` declarations of the turbulence rotation that :func:`rate_gyro_xml` stores between frames."""
    return "".join(f' <property value="0">{last}</property>\n' for last in _TURB_LAST_PROPS)


def _pi_hold(name: str, error: str, kp: float, ki: float, holds: tuple[tuple[str, str, str, str], ...]) -> str:
    """A JSBSim PI (``<name>-pid``) on ``error`` whose integrator holds (``<name>-windup``) while any of
    ``holds`` = (output property, "le"/"ge", limit, "gt"/"lt") says the output sits at a limit and the
    error pushes further (conditional anti-windup)."""
    tests = "".join(
        f"""   <test logic="AND" value="1">
    {prop} {cmp} {lim}
    {error} {ecmp} 0
   </test>
"""
        for prop, cmp, lim, ecmp in holds
    )
    return f"""  <switch name="{name}-windup">
   <default value="0"/>
{tests}  </switch>
  <pid name="{name}-pid">
   <input>{error}</input>
   <kp>{kp!r}</kp> <ki>{ki!r}</ki> <kd>0</kd>
   <trigger>{name}-windup</trigger>
  </pid>
"""


def system_xml(
    ap: AutopilotParams, limits: MonitorLimits, thrust_mil_lbf: float | None, dt_s: float, body_gyros: bool = False
) -> str:
    """The autopilot and divergence monitor as a JSBSim ``<system>`` document.

    ``thrust_mil_lbf`` is the engine's ``<milthrust>`` (the scale of its thrust tables; None for a
    piston engine, which needs ``ap.fcs = "direct"``); ``dt_s`` the JSBSim step (the f16 rudder
    kinematic moves 5/s, i.e. ``5 dt_s`` a frame). Interface properties (written by the adapter):
    ``ap/engaged`` (0 during trim), ``ap/bank-cmd-rad``, ``ap/nz-cmd``, ``ap/thrust-cmd-lbs``, and for
    ``fcs = "direct"`` ``ap/throttle-trim-norm`` (the trimmed throttle, the thrust loop's starting
    point). Outputs read back: ``ap/n-measured``, ``ap/divergence-code``. With ``body_gyros`` the
    sensor channel also runs :func:`rate_gyro_xml` and every rate loop reads its gyros
    (:data:`RATE_GYROS`); without, the document is the same as before that option existed.
    """
    rate_p, rate_q, rate_r = rate_props(body_gyros)
    ft = FT_TO_M
    w = EARTH_RATE_RADPS
    g0 = G0_FTPS2
    kp = F16_YAW_PID_KP
    c = F16_RUDDER_RATE_PER_S * dt_s
    cos2lat = f"<pow><cos>{_p('position/lat-geod-rad')}</cos>{_v(2.0)}</pow>"
    if ap.earth_compensation:
        n_level = (
            "<quotient><difference>"
            + _p("accelerations/gravity-ft_sec2")
            + f"<product>{_v(w * w)}{_p('position/radius-to-vehicle-ft')}{cos2lat}</product>"
            + "<quotient><sum>"
            + f"<pow>{_p('velocities/v-north-fps')}{_v(2.0)}</pow><pow>{_p('velocities/v-east-fps')}{_v(2.0)}</pow>"
            + f"</sum>{_p('position/radius-to-vehicle-ft')}</quotient>"
            + f"<product>{_v(2.0 * w)}<cos>{_p('position/lat-geod-rad')}</cos>{_p('velocities/v-east-fps')}</product>"
            + f"</difference>{_v(g0)}</quotient>"
        )
    else:
        n_level = _v(1.0)
    psf = PA_PER_PSF
    qbar_gain = (
        f"<product>{_v(ap.nz_gain_g_per_pa * psf)}<max>{_v(ap.qbar_min_pa / psf)}"
        f"{_p('aero/qbar-psf')}</max></product>"
    )  # G * qbar: g per unit stick
    head = f"""<?xml version="1.0"?>
<!-- Generated by harness/dynamics/autopilot.py: uav-harness inner-loop autopilot. Do not edit. -->
<system name="uav-harness-autopilot">
 <property value="0">ap/engaged</property>
 <property value="0">ap/bank-cmd-rad</property>
 <property value="1">ap/nz-cmd</property>
 <property value="0">ap/thrust-cmd-lbs</property>
{gyro_declarations_xml() if body_gyros else ""}
 <channel name="AP sensors">
{rate_gyro_xml() if body_gyros else ""}  <fcs_function name="ap/n-measured">
   <function><sum>
    <product>{_p("accelerations/Nz")}<cos>{_p("aero/alpha-rad")}</cos></product>
    <product>{_p("accelerations/Nx")}<sin>{_p("aero/alpha-rad")}</sin></product>
   </sum></function>
  </fcs_function>
  <switch name="ap/divergence-code">
   <default value="0"/>
   <test logic="OR" value="4">
    position/h-agl-ft lt 0.0
    forces/fbz-gear-lbs ne 0.0
   </test>
   <test logic="OR" value="5">
    ap/n-measured gt {limits.load_factor_max!r}
    ap/n-measured lt {limits.load_factor_min!r}
   </test>
   <test logic="OR" value="2">
    velocities/vt-fps lt {limits.airspeed_min_mps / ft!r}
    velocities/vt-fps gt {limits.airspeed_max_mps / ft!r}
   </test>
   <test logic="OR" value="3">
    flight-path/gamma-rad gt {limits.flight_path_max_rad!r}
    flight-path/gamma-rad lt {-limits.flight_path_max_rad!r}
   </test>
  </switch>
  <fcs_function name="ap/terminate">
   <!-- stops run() (it returns False) at the first frame a limit is crossed -->
   <function><product>{_p("ap/engaged")}{_p("ap/divergence-code")}</product></function>
   <output>simulation/terminate</output>
  </fcs_function>
 </channel>

 <channel name="AP earth compensation" execrate="{ap.slow_execrate}">
  <fcs_function name="ap/n-level">
   <function>{n_level}</function>
  </fcs_function>
 </channel>

 <channel name="AP roll smoothing" execrate="{ap.control_execrate}">
  <!-- always executed (an actuator starts at its input the first time it runs): zero until engaged -->
  <fcs_function name="ap/roll-rate-cmd-gated-radps">
   <function><product>{_p("ap/engaged")}{_p("ap/roll-rate-cmd-radps")}</product></function>
  </fcs_function>
  <actuator name="ap/roll-rate-cmd-smooth-radps">
   <input>ap/roll-rate-cmd-gated-radps</input>
   <rate_limit>{ap.roll_accel_max_radps2!r}</rate_limit>
  </actuator>
 </channel>

 <channel name="AP bank" execute="ap/engaged" execrate="{ap.control_execrate}">
  <fcs_function name="ap/bank-error-rad">
   <function><atan2>
    <sin><difference>{_p("ap/bank-cmd-rad")}{_p("attitude/phi-rad")}</difference></sin>
    <cos><difference>{_p("ap/bank-cmd-rad")}{_p("attitude/phi-rad")}</difference></cos>
   </atan2></function>
  </fcs_function>
  <switch name="ap/bank-windup">
   <default value="0"/>
   <test logic="OR" value="1">
    ap/bank-error-rad gt {ap.bank_integrate_within_rad!r}
    ap/bank-error-rad lt {-ap.bank_integrate_within_rad!r}
   </test>
   <test logic="AND" value="1">
    ap/roll-rate-cmd-radps ge {ap.roll_rate_max_radps!r}
    ap/bank-error-rad gt 0
   </test>
   <test logic="AND" value="1">
    ap/roll-rate-cmd-radps le {-ap.roll_rate_max_radps!r}
    ap/bank-error-rad lt 0
   </test>
  </switch>
  <pid name="ap/bank-pid">
   <input>ap/bank-error-rad</input>
   <kp>{ap.bank_kp_per_s!r}</kp> <ki>{ap.bank_ki_per_s2!r}</ki> <kd>0</kd>
   <trigger>ap/bank-windup</trigger>
  </pid>
  <pure_gain name="ap/roll-rate-cmd-radps">
   <input>ap/bank-pid</input> <gain>1</gain>
   <clipto><min>{-ap.roll_rate_max_radps!r}</min><max>{ap.roll_rate_max_radps!r}</max></clipto>
  </pure_gain>
"""
    nz_error = f""" <channel name="AP load factor" execute="ap/engaged" execrate="{ap.control_execrate}">
  <fcs_function name="ap/nz-target">
   <function><product>{_p("ap/nz-cmd")}{_p("ap/n-level")}</product></function>
  </fcs_function>
  <fcs_function name="ap/nz-error-scaled">
   <function><quotient>
    <difference>{_p("ap/nz-target")}{_p("ap/n-measured")}</difference>
    {qbar_gain}
   </quotient></function>
  </fcs_function>
"""
    yaw_target = f""" <channel name="AP yaw" execute="ap/engaged" execrate="{ap.control_execrate}">
  <lag_filter name="ap/yaw-rate-lowpass">
   <input>{rate_r}</input> <c1>{1.0 / ap.yaw_damper_washout_s!r}</c1>
  </lag_filter>
  <pid name="ap/beta-pid">
   <input>aero/beta-rad</input>
   <kp>{ap.beta_kp!r}</kp> <ki>{ap.beta_ki_per_s!r}</ki> <kd>0</kd>
  </pid>
  <fcs_function name="ap/rudder-pos-target">
   <function><difference>
    <product>{_v(ap.yaw_damper_gain_per_radps)}<difference>{_p(rate_r)}{_p("ap/yaw-rate-lowpass")}</difference></product>
    {_p("ap/beta-pid")}
   </difference></function>
   <clipto><min>-1</min><max>1</max></clipto>
  </fcs_function>
"""
    if ap.fcs == "direct":
        return head + _direct_tail_xml(ap, nz_error, yaw_target, rate_p, rate_q)
    if thrust_mil_lbf is None:
        raise ValueError(
            'autopilot.fcs = "f16" needs the engine\'s <milthrust> (a turbine); use fcs = "direct" for a piston engine'
        )
    t_idle = f"<product>{_v(thrust_mil_lbf)}{_p('propulsion/engine/IdleThrust')}</product>"
    limiter = "fcs/elevator-cmd-limiter"
    nz_hold = _pi_hold(
        "ap/nz",
        "ap/nz-error-scaled",
        ap.nz_kp,
        ap.nz_ki_per_s,
        ((limiter, "le", "-0.999", "gt"), (limiter, "ge", "0.439", "lt")),
    )
    rudder_clip = f"<max>{_v(-c * (1 + kp))}<min>{_v(c * (1 + kp))}{_p('ap/rudder-x')}</min></max>"
    return (
        head
        + f"""  <pure_gain name="ap/aileron-cmd">
   <input>ap/roll-rate-cmd-smooth-radps</input> <gain>{1.0 / F16_ROLL_RATE_PER_CMD_RADPS!r}</gain>
   <output>fcs/aileron-cmd-norm</output>
  </pure_gain>
 </channel>

{nz_error}{nz_hold}  <fcs_function name="ap/flap-lift-ff">
   <function><product>{_v(ap.flap_lift_ff_gain)}<quotient>
    <quotient>{_p("aero/coefficient/CLDflaps")}{_p("inertia/weight-lbs")}</quotient>
    {qbar_gain}
   </quotient></product></function>
  </fcs_function>
  <summer name="ap/elevator-cmd">
   <input>-ap/nz-pid</input> <input>ap/flap-lift-ff</input>
   <clipto><min>-1</min><max>1</max></clipto>
   <output>fcs/elevator-cmd-norm</output>
  </summer>
 </channel>

{yaw_target}  <!-- f16 yaw channel: rudder = kp (cmd + yaw-rate-norm + yaw-load-norm) + clip(cmd, +-c) with kp = 0.1055
       and c = the kinematic's travel per frame (it restarts from the PID's output every frame).
       Invert it so the rudder goes where ap/rudder-pos-target says. -->
  <fcs_function name="ap/rudder-x">
   <function><difference>{_p("ap/rudder-pos-target")}<product>{_v(kp)}<sum>{_p("fcs/yaw-rate-norm")}{_p("fcs/yaw-load-norm")}</sum></product></difference></function>
  </fcs_function>
  <fcs_function name="ap/rudder-cmd">
   <function><sum>
    <quotient>{rudder_clip}{_v(1 + kp)}</quotient>
    <quotient><difference>{_p("ap/rudder-x")}{rudder_clip}</difference>{_v(kp)}</quotient>
   </sum></function>
   <output>fcs/rudder-cmd-norm</output>
  </fcs_function>
 </channel>

 <channel name="AP thrust" execute="ap/engaged" execrate="{ap.thrust_execrate}">
  <fcs_function name="ap/throttle-pos-norm">
   <function><pow><max>{_v(0.0)}<min>{_v(1.0)}<quotient>
    <difference>{_p("ap/thrust-cmd-lbs")}{t_idle}</difference>
    <max>{_v(1.0)}<product><difference>{_v(thrust_mil_lbf)}{t_idle}</difference>{_p("propulsion/engine/MilThrust")}</product></max>
   </quotient></min></max>{_v(0.5)}</pow></function>
  </fcs_function>
  <pure_gain name="ap/throttle-cmd">
   <input>ap/throttle-pos-norm</input> <gain>0.5</gain>
   <output>fcs/throttle-cmd-norm</output>
  </pure_gain>
 </channel>
</system>
"""
    )


def _direct_tail_xml(ap: AutopilotParams, nz_error: str, yaw_target: str, rate_p: str, rate_q: str) -> str:
    """Channels of ``fcs = "direct"``: surface commands of a plain FCS (c172p) and a piston throttle.

    * ailerons: ``roll_rate_kp (p_cmd - p)``, the smoothed roll-rate command of the bank loop;
    * elevator: ``-(PI on the scaled load-factor error) + pitch_rate_damping q``, anti-windup at +-1;
    * rudder: the washed-out yaw damper minus the sideslip PI (``ap/rudder-pos-target``) directly;
    * throttle: ``ap/throttle-trim-norm`` + PI on (commanded - measured) engine thrust, clipped to
      ``[throttle_min_norm, 1]`` with anti-windup at both ends (no closed-form inverse exists for a
      propeller: thrust depends on rpm, airspeed and density);
    * mixture (always, trim included): ``min(1, mixture_per_density_ratio rho/rho_sl)``, a constant
      air-fuel ratio with altitude (a pilot leaning for best power).
    """
    mixture = ""
    if ap.mixture_per_density_ratio > 0:
        mixture = f"""
 <channel name="AP mixture" execrate="{ap.slow_execrate}">
  <fcs_function name="ap/mixture-cmd">
   <function><min>{_v(1.0)}<product>{_v(ap.mixture_per_density_ratio)}<quotient>{_p("atmosphere/rho-slugs_ft3")}{_p("atmosphere/rho-sl-slugs_ft3")}</quotient></product></min></function>
   <output>fcs/mixture-cmd-norm</output>
  </fcs_function>
 </channel>
"""
    nz_hold = _pi_hold(
        "ap/nz",
        "ap/nz-error-scaled",
        ap.nz_kp,
        ap.nz_ki_per_s,
        (("ap/elevator-cmd", "le", "-0.999", "gt"), ("ap/elevator-cmd", "ge", "0.999", "lt")),
    )
    throttle_floor = repr(ap.throttle_min_norm + 1e-6)
    throttle_holds = (("ap/throttle-cmd", "ge", "0.999999", "gt"), ("ap/throttle-cmd", "le", throttle_floor, "lt"))
    thrust_hold = _pi_hold(
        "ap/thrust", "ap/thrust-error-lbs", ap.thrust_kp_per_lbf, ap.thrust_ki_per_lbf_s, throttle_holds
    )
    return f"""  <fcs_function name="ap/roll-rate-error-radps">
   <function><difference>{_p("ap/roll-rate-cmd-smooth-radps")}{_p(rate_p)}</difference></function>
  </fcs_function>
  <pure_gain name="ap/aileron-cmd">
   <input>ap/roll-rate-error-radps</input> <gain>{ap.roll_rate_kp_per_radps!r}</gain>
   <clipto><min>-1</min><max>1</max></clipto>
   <output>fcs/aileron-cmd-norm</output>
  </pure_gain>
 </channel>

{nz_error}{nz_hold}  <fcs_function name="ap/elevator-cmd">
   <function><difference><product>{_v(ap.pitch_rate_damping_per_radps)}{_p(rate_q)}</product>{_p("ap/nz-pid")}</difference></function>
   <clipto><min>-1</min><max>1</max></clipto>
   <output>fcs/elevator-cmd-norm</output>
  </fcs_function>
 </channel>

{yaw_target}  <pure_gain name="ap/rudder-cmd">
   <input>ap/rudder-pos-target</input> <gain>1</gain>
   <output>fcs/rudder-cmd-norm</output>
  </pure_gain>
 </channel>

 <channel name="AP thrust" execute="ap/engaged" execrate="{ap.thrust_execrate}">
  <fcs_function name="ap/thrust-error-lbs">
   <function><difference>{_p("ap/thrust-cmd-lbs")}{_p("propulsion/engine/thrust-lbs")}</difference></function>
  </fcs_function>
{thrust_hold}  <summer name="ap/throttle-cmd">
   <input>ap/throttle-trim-norm</input> <input>ap/thrust-pid</input>
   <clipto><min>{ap.throttle_min_norm!r}</min><max>1</max></clipto>
   <output>fcs/throttle-cmd-norm</output>
  </summer>
 </channel>
 <property value="0">ap/throttle-trim-norm</property>
{mixture}</system>
"""


assert math.isclose(F16_ROLL_RATE_PER_CMD_RADPS, 3.1426, rel_tol=1e-3)
