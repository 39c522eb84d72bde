"""The env's typed config: world, start state, rewards (paper 3.5), episode rules."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from harness.config import require
from harness.disturbance import Disturbance
from harness.dynamics import check_backend_options, check_substep
from harness.envs.missions import StartState, WorldBox
from harness.envs.observation import OBS_MODES
from harness.randomize import Randomization


@dataclass(frozen=True)
class RewardConfig:
    """Paper 3.5 rewards; ``diverged`` is this project's addition (paper has no such event)."""

    goal: float = 20.0  #: reaching the active goal, subgoal or final
    out_of_bounds: float = -10.0  #: leaving the world box anywhere but through the ground
    ground: float = -10.0  #: hitting the ground (the paper's "leaving the environment" at the floor of the box)
    fuel_empty: float = -5.0  #: running out of fuel before the final goal
    step: float = -0.01  #: every agent step
    diverged: float = -10.0  #: leaving the flight envelope (treated like leaving the environment)
    #: per kg of fuel burnt in a step, added to that step's reward (this project's option, <= 0; the paper has
    #: none: 0). A price on fuel, so that economy pays before the tank is dry (curriculum/polish_economy.toml)
    fuel_per_kg: float = 0.0


@dataclass(frozen=True)
class EnvConfig:
    """Everything the goal-conditioned env needs besides the mission.

    Defaults are the project's paper-faithful choices (``docs/assumptions.md``).
    """

    dynamics: str = "pointmass"  #: backend name (``harness.dynamics.BACKENDS``)
    aircraft: str = "f16"  #: aircraft file name in ``aircraft/``
    obs_mode: Literal["paper", "full", "ecv_circle", "extended", "extended_fence"] = "full"  #: see observation.py
    action_mode: Literal["discrete", "multidiscrete"] = "discrete"  #: Discrete(27) or MultiDiscrete([3,3,3])
    agent_dt_s: float = 1.0  #: agent step (s): commands change once per step
    goal_radius_m: float = 2000.0  #: a goal is reached within this distance (paper 6.2)
    skip_missed_subgoals: bool = True  #: a subgoal flown past is given up and the next one activated
    #: ... or, with this set (and skip_missed_subgoals), the episode ends there (``missed_subgoal``): the mission
    #: has failed, so training stops paying for the goals after it (curriculum/full.toml; evaluation: False)
    end_on_missed_subgoal: bool = False
    #: training envelope margin: end the episode as a stall (``diverged``, -10) once the airspeed falls below the
    #: aircraft's ``airspeed_min_mps`` plus this, so the policy learns to keep that much speed in hand where
    #: evaluation (0, the aircraft's own envelope) would still let it fly (curriculum/full_margin.toml)
    airspeed_margin_mps: float = 0.0
    #: training envelope margin in pitch: end the episode as a flight-path divergence (``diverged``, -10) once
    #: |flight-path angle| exceeds the aircraft's ``flight_path_max_rad`` less this many degrees, so the policy
    #: learns not to pull up into a half loop that ends in a stall (curriculum/full_margin_fpa.toml; evaluation: 0)
    flight_path_margin_deg: float = 0.0
    miss_radius_m: float = 6000.0  #: ... once the aircraft came this close to it
    miss_margin_m: float = 2000.0  #: ... and then moved this much farther than its closest approach
    max_episode_steps: int = 1000  #: time limit (truncation, never termination)
    initial_fuel_kg: float = 1000.0  #: a full tank: the fuel at an episode's start, and the observation's fuel scale
    #: fuel at an episode's start as a fraction of ``initial_fuel_kg``, uniform in ``[lo, hi]`` per aircraft and
    #: episode, drawn from the env's mission generator after the mission; the observation still reads fuel over
    #: the full tank, so a short tank is seen as one. Training only (curriculum/polish_fuel.toml): missions that
    #: run short of fuel teach economy. Default ``(1, 1)``: a full tank, nothing drawn
    start_fuel_fraction: tuple[float, float] = (1.0, 1.0)
    world: WorldBox = field(default_factory=WorldBox)
    start: StartState = field(default_factory=StartState)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    backend_options: dict = field(default_factory=dict)  #: extra keyword arguments for the backend
    #: wind and turbulence for either backend (``[env.disturbance]``; default calm air, the paper's setting)
    disturbance: Disturbance = field(default_factory=Disturbance)
    #: point-mass twin: ``paper`` (instant bank/n, no stall limit or drag rise: the paper's model) or ``lagged``
    #: (the fitted ``[pointmass.twin]`` of the aircraft file); JSBSim ignores it
    twin: Literal["paper", "lagged"] = "paper"
    #: per-episode, per-aircraft domain randomisation (``[env.randomize]``; default off: nothing drawn)
    randomize: Randomization = field(default_factory=Randomization)

    def validate(self) -> None:
        require(self.obs_mode in OBS_MODES, f"obs_mode={self.obs_mode!r} unknown; use one of {list(OBS_MODES)}")
        require(self.agent_dt_s > 0, f"agent_dt_s={self.agent_dt_s} must be > 0")
        require(self.goal_radius_m > 0, f"goal_radius_m={self.goal_radius_m} must be > 0")
        require(
            self.skip_missed_subgoals or not self.end_on_missed_subgoal,
            "end_on_missed_subgoal = true needs skip_missed_subgoals = true (the give-up rule decides the miss); "
            "set one of them false",
        )
        require(
            self.airspeed_margin_mps >= 0,
            f"airspeed_margin_mps={self.airspeed_margin_mps} must be >= 0 (0: the aircraft's own envelope)",
        )
        require(  # the upper bound depends on the aircraft: checked where the env reads it (envs/core.py)
            self.flight_path_margin_deg >= 0,
            f"flight_path_margin_deg={self.flight_path_margin_deg} must be >= 0 (0: the aircraft's own envelope)",
        )
        require(self.max_episode_steps >= 1, f"max_episode_steps={self.max_episode_steps} must be >= 1")
        require(self.initial_fuel_kg > 0, f"initial_fuel_kg={self.initial_fuel_kg} must be > 0")
        require(
            self.rewards.fuel_per_kg <= 0,
            f"rewards.fuel_per_kg={self.rewards.fuel_per_kg} must be <= 0 (a price per kg burnt, e.g. -0.02; 0: none)",
        )
        lo_hi = self.start_fuel_fraction
        require(
            isinstance(lo_hi, (tuple, list))
            and len(lo_hi) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in lo_hi)
            and 0 < lo_hi[0] <= lo_hi[1] <= 1,
            f"start_fuel_fraction={list(lo_hi) if isinstance(lo_hi, (tuple, list)) else lo_hi!r} must be [lo, hi] "
            f"with 0 < lo <= hi <= 1 (fractions of initial_fuel_kg), e.g. [0.2, 1.0]; [1.0, 1.0]: a full tank",
        )
        require(
            self.miss_radius_m >= self.goal_radius_m,
            f"miss_radius_m={self.miss_radius_m} must be >= goal_radius_m={self.goal_radius_m}",
        )
        self._validate_backend_options()
        self.world.validate()
        self.disturbance.validate()
        self._validate_randomize()
        start = (self.start.north_m, self.start.east_m, self.start.altitude_m)
        require(self.world.contains(start), f"start point {start} lies outside the world box; move it inside")

    def _validate_backend_options(self) -> None:
        check_backend_options(self.dynamics, self.backend_options)
        if self.dynamics == "pointmass" and "substep_s" in self.backend_options:  # the aircraft's: at the backend
            check_substep(self.backend_options["substep_s"], self.agent_dt_s, "[env] backend_options")

    def _validate_randomize(self) -> None:
        r, d = self.randomize, self.disturbance
        r.validate()
        if not r.enabled:
            return
        require(
            self.dynamics == "pointmass",
            f"randomize.enabled=true with dynamics={self.dynamics!r}: domain randomisation runs on the point mass "
            f"only; set dynamics='pointmass' or randomize.enabled=false",
        )
        require(
            d.wind_mps == 0.0 and d.turbulence == "none",
            f"disturbance.wind_mps={d.wind_mps}, turbulence={d.turbulence!r} and randomize.enabled=true both set the "
            f"wind: the draws replace them, so set disturbance.wind_mps=0 and turbulence='none' (its shear and seed "
            f"still apply) or give the fixed values as randomize ranges, e.g. wind_mps=[{d.wind_mps}, {d.wind_mps}]",
        )
        require(
            not r.spreads_twin_lags or self.twin == "lagged",
            f"randomize.bank_time_constant_scale={list(r.bank_time_constant_scale)} / load_factor_time_constant_scale="
            f"{list(r.load_factor_time_constant_scale)} spread response lags the paper twin does not have; set "
            f"twin='lagged' or keep both at [1.0, 1.0]",
        )

    def backend_kwargs(self) -> dict:
        """Keyword arguments for :func:`harness.dynamics.make_backend`: ``backend_options`` plus the
        disturbance and twin, each only when not the default (so a default config builds exactly the
        backend it always built)."""
        kwargs = dict(self.backend_options)
        if self.disturbance.active:
            kwargs["disturbance"] = self.disturbance
        if self.twin != "paper":
            kwargs["twin"] = self.twin
        if self.randomize.enabled:  # the per-aircraft kernel, its disturbance supplying shear and seed
            kwargs["disturbance"] = self.disturbance
            kwargs["episode_parameters"] = True
        return kwargs
