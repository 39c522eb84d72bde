"""The batched goal-conditioned simulation shared by the single env and the VecEnv.

:class:`GoalCore` owns n aircraft (through any :class:`~harness.dynamics.DynamicsBackend`),
their held commands, missions and episode bookkeeping. One :meth:`GoalCore.step` applies
n actions, steps the backend once and runs one numba kernel for goals, rewards,
terminations and observations of all n aircraft. The single env is ``GoalCore(n=1)``;
the VecEnv is ``GoalCore(n=N)``; both therefore run the same code.

Episode rules (paper 3.5 and 6.2; see the env docstring for the full statement):

* the active goal is reached when the straight segment flown during the step passes
  within ``goal_radius_m`` of it: reward ``+20``, the next goal becomes active; reaching
  the final goal terminates the episode (``success``);
* a subgoal flown past (closest approach within ``miss_radius_m``, then the distance grows
  by ``miss_margin_m``) is given up and the next goal activated, with no reward; the
  mission can then no longer succeed but the agent continues (paper Figure 16); with
  ``end_on_missed_subgoal`` (a training option) the episode ends there instead
  (``missed_subgoal``, terminated, no extra reward);
* hitting the ground (the backend flags ``Divergence.GROUND``): ``-10``, terminated
  (``ground``); leaving the world box elsewhere: ``-10``, terminated (``out_of_bounds``);
  fuel exhausted during the step: ``-5``, terminated (``fuel``); any other envelope
  divergence reported by the backend, an airspeed below the aircraft's minimum plus
  ``EnvConfig.airspeed_margin_mps`` or a |flight-path angle| above the aircraft's limit less
  ``EnvConfig.flight_path_margin_deg`` (training options, 0 by default): ``-10``, terminated
  (``diverged``, the limit in ``termination_detail``); every step ``-0.01``;
* ``max_episode_steps`` reached: truncated (``time_limit``), never terminated.

Reason labels and codes are :class:`harness.reasons.Reason`; the success rule is
:func:`harness.reasons.mission_success`.
"""

from __future__ import annotations

import dataclasses
import math
import types
from typing import Any, NamedTuple, Sequence

import numba
import numpy as np

from harness.config import ConfigError, load_aircraft, require
from harness.dynamics import Divergence, make_backend
from harness.envs.actions import HOLD
from harness.envs.config import EnvConfig
from harness.envs.missions import Mission, parse_goals
from harness.envs.observation import MODE_CODE, OBS_DIM, encode_one
from harness.randomize import EpisodeParameters
from harness.reasons import (
    DIVERGED,
    FUEL,
    GROUND,
    LABELS,
    MISSED_SUBGOAL,
    OUT_OF_BOUNDS,
    RUNNING,
    SUCCESS,
    TIME_LIMIT,
    mission_success,
)

#: Termination-reason code -> label (``harness.reasons``; kept here for the env's importers).
REASONS: dict[int, str] = dict(LABELS)
#: Backend divergence code -> ``termination_detail`` label (``""`` for none).
DETAILS: dict[int, str] = {int(d): d.detail for d in Divergence}


class StateArrays(NamedTuple):
    """The backend's state fields the kernel reads, (n,) float64 each, SI units."""

    north_m: np.ndarray
    east_m: np.ndarray
    altitude_m: np.ndarray
    airspeed_mps: np.ndarray
    heading_rad: np.ndarray
    flight_path_rad: np.ndarray
    bank_rad: np.ndarray
    fuel_kg: np.ndarray


class EpisodeArrays(NamedTuple):
    """Per-aircraft episode bookkeeping the kernel reads and updates in place (views of GoalCore's arrays)."""

    prev_m: np.ndarray  #: (n, 3) position at the start of the step (north, east, altitude)
    goals_m: np.ndarray  #: (n, k, 3) goals of each mission, padded
    n_goals: np.ndarray  #: (n,) int64 goals in each mission (final included)
    active: np.ndarray  #: (n,) int64 index of the active goal
    reached: np.ndarray  #: (n, k) bool per-goal reached flags
    min_dist_m: np.ndarray  #: (n,) closest approach to the active goal so far
    steps: np.ndarray  #: (n,) int64 agent steps of the episode
    ep_return: np.ndarray  #: (n,) extrinsic return so far
    path_m: np.ndarray  #: (n,) path length flown
    fuel0_kg: np.ndarray  #: (n,) a full tank, the observation's fuel scale: the start fuel over its drawn fraction
    cmd_thrust_n: np.ndarray  #: (n,) held thrust command
    cmd_load_factor: np.ndarray  #: (n,) held load-factor command


class StepOutputs(NamedTuple):
    """Arrays the kernel writes every step (views of GoalCore's arrays)."""

    obs: np.ndarray  #: (n, obs_dim) float32 observations
    reward: np.ndarray  #: (n,) reward of the step
    terminated: np.ndarray  #: (n,) bool
    truncated: np.ndarray  #: (n,) bool
    reason: np.ndarray  #: (n,) int8 :class:`harness.reasons.Reason` code (0 while running)
    detail: np.ndarray  #: (n,) int8 backend :class:`Divergence` code of a ``ground``/``diverged`` end, else 0


class KernelParams(NamedTuple):
    """Constants of the env kernel: episode rules, rewards, world box, observation normalisers."""

    goal_radius_m: float
    miss_radius_m: float
    miss_margin_m: float
    max_episode_steps: int
    skip_missed_subgoals: bool
    end_on_missed_subgoal: bool
    obs_mode: int  #: :data:`harness.envs.observation.MODE_CODE` of the observation mode
    box_m: np.ndarray  #: (6,) world box: north min/max, east min/max, altitude min/max
    reward_goal: float
    reward_out_of_bounds: float
    reward_ground: float
    reward_fuel_empty: float
    reward_step: float
    reward_diverged: float
    thrust_max_n: float
    load_factor_min: float
    load_factor_max: float
    airspeed_min_mps: float
    airspeed_max_mps: float
    #: airspeed below which the env ends the episode as a stall (``diverged``): the aircraft's
    #: ``airspeed_min_mps`` plus ``EnvConfig.airspeed_margin_mps`` (0 outside training)
    airspeed_floor_mps: float
    #: |flight-path angle| above which the env ends the episode as a flight-path divergence (``diverged``): the
    #: aircraft's ``flight_path_max_rad`` less ``EnvConfig.flight_path_margin_deg`` (0 outside training)
    flight_path_ceiling_rad: float


@numba.njit(cache=True)
def _apply_actions(act3, cmd_t, cmd_b, cmd_n, inc, lim):
    """Move held commands one increment up/hold/down and clip to the aircraft limits."""
    for i in range(cmd_t.shape[0]):
        cmd_t[i] = min(max(cmd_t[i] + (act3[i, 0] - HOLD) * inc[0], lim[0]), lim[1])
        cmd_b[i] = min(max(cmd_b[i] + (act3[i, 1] - HOLD) * inc[1], -lim[2]), lim[2])
        cmd_n[i] = min(max(cmd_n[i] + (act3[i, 2] - HOLD) * inc[2], lim[3]), lim[4])


_DIV_OK = int(Divergence.OK)
_DIV_GROUND = int(Divergence.GROUND)
_DIV_AIRSPEED = int(Divergence.AIRSPEED)
_DIV_FLIGHT_PATH = int(Divergence.FLIGHT_PATH)


@numba.njit(cache=True, inline="always")
def _post_one(i, s, code, ep, prm, out):
    """The post-step update of aircraft ``i`` (the loop body of :func:`_post_range`)."""

    box = prm.box_m
    radius = prm.goal_radius_m
    prev, goals, reached, active, min_dist = ep.prev_m, ep.goals_m, ep.reached, ep.active, ep.min_dist_m
    path_m, steps, ep_return, n_goals = ep.path_m, ep.steps, ep.ep_return, ep.n_goals
    o_reward, o_term, o_trunc, o_reason, o_detail, o_obs = (
        out.reward,
        out.terminated,
        out.truncated,
        out.reason,
        out.detail,
        out.obs,
    )
    n0, e0, h0 = prev[i, 0], prev[i, 1], prev[i, 2]
    n1, e1, h1 = s.north_m[i], s.east_m[i], s.altitude_m[i]
    sn, se, sh = n1 - n0, e1 - e0, h1 - h0
    seg2 = sn * sn + se * se + sh * sh
    path_m[i] += math.sqrt(seg2)
    steps[i] += 1
    r = prm.reward_step
    term = False
    reason = RUNNING
    detail = _DIV_OK
    c = code[i]
    if c == _DIV_OK:  # the training envelope margins (EnvConfig), ending as the backend's own limits do
        if s.airspeed_mps[i] < prm.airspeed_floor_mps:
            c = _DIV_AIRSPEED  # airspeed_margin_mps: a stall
        elif abs(s.flight_path_rad[i]) > prm.flight_path_ceiling_rad:
            c = _DIV_FLIGHT_PATH  # flight_path_margin_deg: its pitch counterpart
    if c != _DIV_OK:
        term = True
        detail = c
        if c == _DIV_GROUND:
            reason = GROUND
            r += prm.reward_ground
        else:
            reason = DIVERGED
            r += prm.reward_diverged
    else:
        k = active[i]
        gn, ge, gh = goals[i, k, 0], goals[i, k, 1], goals[i, k, 2]
        # closest approach of the step's straight segment to the goal
        t = 0.0
        if seg2 > 0.0:
            t = min(max(((gn - n0) * sn + (ge - e0) * se + (gh - h0) * sh) / seg2, 0.0), 1.0)
        cn, ce, ch = n0 + t * sn - gn, e0 + t * se - ge, h0 + t * sh - gh
        if cn * cn + ce * ce + ch * ch <= radius * radius:
            reached[i, k] = True
            r += prm.reward_goal
            active[i] = k + 1
            min_dist[i] = np.inf
            if k + 1 >= n_goals[i]:
                term = True
                reason = SUCCESS
        else:
            dn, de, dh = n1 - gn, e1 - ge, h1 - gh
            d = math.sqrt(dn * dn + de * de + dh * dh)
            if d < min_dist[i]:
                min_dist[i] = d
            elif (
                prm.skip_missed_subgoals
                and k < n_goals[i] - 1
                and min_dist[i] <= prm.miss_radius_m
                and d > min_dist[i] + prm.miss_margin_m
            ):
                if prm.end_on_missed_subgoal:
                    term = True
                    reason = MISSED_SUBGOAL
                else:
                    active[i] = k + 1
                    min_dist[i] = np.inf
        if not term:
            if not (box[0] <= n1 <= box[1] and box[2] <= e1 <= box[3] and box[4] <= h1 <= box[5]):
                term = True
                reason = OUT_OF_BOUNDS
                r += prm.reward_out_of_bounds
            elif s.fuel_kg[i] <= 0.0:
                term = True
                reason = FUEL
                r += prm.reward_fuel_empty
    trunc = False
    if not term and steps[i] >= prm.max_episode_steps:
        trunc = True
        reason = TIME_LIMIT
    ep_return[i] += r
    o_reward[i] = r
    o_term[i] = term
    o_trunc[i] = trunc
    o_reason[i] = reason
    o_detail[i] = detail
    prev[i, 0], prev[i, 1], prev[i, 2] = n1, e1, h1
    _encode(i, s, ep, prm, o_obs)


def _post_loop(s, code, ep, prm, out):
    """Goals, rewards, terminations and observations of every aircraft after a backend step.

    ``s``: :class:`StateArrays`, ``code``: the backend's (n,) Divergence codes, ``ep``:
    :class:`EpisodeArrays` (updated), ``prm``: :class:`KernelParams`, ``out``:
    :class:`StepOutputs` (written).
    """
    n = s.north_m.shape[0]
    n_chunks = min(n, _POST_CHUNKS)
    for c in numba.prange(n_chunks):
        _post_range(c * n // n_chunks, (c + 1) * n // n_chunks, s, code, ep, prm, out)


#: Aircraft blocks of the post-step kernel: threads take whole blocks (load balance), each block is one call.
_POST_CHUNKS = 64


@numba.njit(cache=True)
def _post_range(lo, hi, s, code, ep, prm, out):
    """:func:`_post_one` for aircraft ``lo .. hi - 1``.

    The parallel build's prange loop only calls this function: numba's prange transformation
    lost writes made through tuple attributes inside the loop body
    (``tests/test_env.py::test_parallel_kernel_equals_serial_kernel``), and calling a function
    per aircraft copies every tuple argument per call (~0.4 us per aircraft), so it is called
    once per block.
    """
    for i in range(lo, hi):
        _post_one(i, s, code, ep, prm, out)


def _compiled_variant(fn, name: str, **options):
    """Compile ``fn`` under its own name (numba caches by qualified name, so variants never collide)."""
    clone = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = name
    return numba.njit(cache=True, **options)(clone)


# One source, two builds: prange is a plain range in the serial build (n = 1 stays fast).
_post_serial = _compiled_variant(_post_loop, "_post_serial")
_post_parallel = _compiled_variant(_post_loop, "_post_parallel", parallel=True)


@numba.njit(cache=True, inline="always")
def _encode(i, s, ep, prm, obs):
    """Observation of aircraft ``i`` (its active goal; the final one once all are done) into ``obs[i]``."""
    k = min(ep.active[i], ep.n_goals[i] - 1)
    g = ep.goals_m
    n_lo, v_lo = prm.load_factor_min, prm.airspeed_min_mps
    encode_one(
        obs[i],
        s.bank_rad[i],
        s.heading_rad[i],
        s.flight_path_rad[i],
        g[i, k, 0] - s.north_m[i],
        g[i, k, 1] - s.east_m[i],
        g[i, k, 2] - s.altitude_m[i],
        prm.obs_mode,
        ep.cmd_thrust_n[i] / prm.thrust_max_n,
        (ep.cmd_load_factor[i] - n_lo) / (prm.load_factor_max - n_lo),
        (s.airspeed_mps[i] - v_lo) / (prm.airspeed_max_mps - v_lo),
        s.fuel_kg[i] / ep.fuel0_kg[i],
        s.altitude_m[i],
        s.north_m[i],
        s.east_m[i],
        prm.box_m,
    )


@numba.njit(cache=True)
def _encode_indices(idx, s, ep, prm, obs):
    for j in range(idx.shape[0]):
        _encode(idx[j], s, ep, prm, obs)


def _flight_path_ceiling_rad(flight_path_max_rad: float, margin_deg: float) -> float:
    """The training ceiling on |flight-path angle|: the aircraft's limit less ``margin_deg``, which must leave
    some room above level flight (a one-line error naming both values otherwise)."""
    ceiling_rad = float(flight_path_max_rad) - math.radians(margin_deg)
    require(
        ceiling_rad > 0,
        f"flight_path_margin_deg={margin_deg} leaves no flight-path range: the aircraft allows "
        f"{math.degrees(flight_path_max_rad):.1f} deg; use a margin below that",
    )
    return ceiling_rad


class GoalCore:
    """n aircraft flying missions; the engine under :class:`UAVGoalEnv` and :class:`UAVGoalVecEnv`."""

    def __init__(self, config: EnvConfig, n: int = 1, backend=None) -> None:
        config.validate()
        self.config = config
        self.n = int(n)
        self.aircraft = load_aircraft(config.aircraft)
        capacity_kg = self.aircraft.pointmass.fuel_capacity_kg
        require(  # before a backend starts: the point mass would clamp it, and the observation's fuel scale is it
            config.initial_fuel_kg <= capacity_kg,
            f"initial_fuel_kg={config.initial_fuel_kg:g} is more than aircraft {self.aircraft.name!r} holds "
            f"({capacity_kg:g} kg, fuel_capacity_kg of its [pointmass] table); set at most {capacity_kg:g}",
        )
        self.backend = (
            backend
            if backend is not None
            else make_backend(
                config.dynamics, self.aircraft, n=self.n, agent_dt_s=config.agent_dt_s, **config.backend_kwargs()
            )
        )
        if self.backend.n != self.n:
            raise ValueError(f"backend has n={self.backend.n} aircraft but the core was asked for n={self.n}")
        c = self.aircraft.commands
        pm = self.aircraft.pointmass
        self.obs_dim = OBS_DIM[config.obs_mode]
        self.increments = np.array([c.thrust_step_n, math.radians(c.bank_step_deg), c.load_factor_step])
        self.limits = np.array(
            [c.thrust_min_n, c.thrust_max_n, math.radians(c.bank_max_deg), c.load_factor_min, c.load_factor_max]
        )
        r = config.rewards
        self._box = config.world.as_array()
        self._prm = KernelParams(
            goal_radius_m=float(config.goal_radius_m),
            miss_radius_m=float(config.miss_radius_m),
            miss_margin_m=float(config.miss_margin_m),
            max_episode_steps=int(config.max_episode_steps),
            skip_missed_subgoals=bool(config.skip_missed_subgoals),
            end_on_missed_subgoal=bool(config.end_on_missed_subgoal),
            obs_mode=MODE_CODE[config.obs_mode],
            box_m=self._box,
            reward_goal=float(r.goal),
            reward_out_of_bounds=float(r.out_of_bounds),
            reward_ground=float(r.ground),
            reward_fuel_empty=float(r.fuel_empty),
            reward_step=float(r.step),
            reward_diverged=float(r.diverged),
            thrust_max_n=float(c.thrust_max_n),
            load_factor_min=float(c.load_factor_min),
            load_factor_max=float(c.load_factor_max),
            airspeed_min_mps=float(pm.airspeed_min_mps),
            airspeed_max_mps=float(pm.airspeed_max_mps),
            airspeed_floor_mps=float(pm.airspeed_min_mps + config.airspeed_margin_mps),
            flight_path_ceiling_rad=_flight_path_ceiling_rad(pm.flight_path_max_rad, config.flight_path_margin_deg),
        )
        n = self.n
        self.goals = np.zeros((n, 1, 3))
        self.n_goals = np.ones(n, np.int64)
        self.active = np.zeros(n, np.int64)
        self.reached = np.zeros((n, 1), np.bool_)
        self.min_dist = np.full(n, np.inf)
        self.steps = np.zeros(n, np.int64)
        self.ep_return = np.zeros(n)
        self.path_m = np.zeros(n)
        self.fuel0 = np.full(n, config.initial_fuel_kg)  # the observation's fuel scale (EpisodeArrays.fuel0_kg)
        self.fuel_start = np.full(n, config.initial_fuel_kg)  #: fuel at each episode's start (fuel used counts from it)
        self.prev = np.zeros((n, 3))
        self.cmd_t = np.zeros(n)
        self.cmd_b = np.zeros(n)
        self.cmd_n = np.ones(n)
        self.obs = np.zeros((n, self.obs_dim), np.float32)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, np.bool_)
        self.truncated = np.zeros(n, np.bool_)
        self.reason = np.zeros(n, np.int8)
        self.detail = np.zeros(n, np.int8)
        self.missions: list[Mission | None] = [None] * n
        self._out = StepOutputs(self.obs, self.reward, self.terminated, self.truncated, self.reason, self.detail)
        self._ep = self._episode_arrays()
        self._post = _post_parallel if n >= 512 else _post_serial  # threads pay off only for large n
        #: (``_ep``, ``_prm``, ``_out``, compiled entry point) of the post-step kernel: see :meth:`_post_step`
        self._post_bound: tuple | None = None
        self._fuel_price = config.rewards.fuel_per_kg  #: RewardConfig.fuel_per_kg, read every step (0: no price)
        #: domain randomisation (``[env.randomize]``); None when off (then nothing below is used)
        self.randomize = config.randomize if config.randomize.enabled else None
        #: the values each aircraft's current episode drew (calm/nominal before its first reset)
        self.episode_parameters: EpisodeParameters | None = None
        if self.randomize is not None:
            if not hasattr(self.backend, "set_episode_parameters"):
                raise ConfigError(
                    f"[env.randomize] enabled = true needs a backend with per-aircraft parameters (the point "
                    f"mass); {type(self.backend).__name__} has none: set randomize.enabled = false"
                )
            self.episode_parameters = EpisodeParameters.nominal(n)
        #: per-reset draws (randomisation, short tanks) for callers that pass no generators (the envs pass their
        #: mission generators); nothing is drawn from it while both are off
        self._own_rng = np.random.default_rng(config.disturbance.seed)

    # -- resets ---------------------------------------------------------------------------
    def _ensure_capacity(self, k: int) -> None:
        if k > self.goals.shape[1]:
            goals = np.zeros((self.n, k, 3))
            goals[:, : self.goals.shape[1]] = self.goals
            reached = np.zeros((self.n, k), np.bool_)
            reached[:, : self.reached.shape[1]] = self.reached
            self.goals, self.reached = goals, reached
            self._ep = self._episode_arrays()

    def _episode_arrays(self) -> EpisodeArrays:
        """The kernel's view of the bookkeeping arrays (rebuilt whenever one is reallocated)."""
        return EpisodeArrays(
            self.prev,
            self.goals,
            self.n_goals,
            self.active,
            self.reached,
            self.min_dist,
            self.steps,
            self.ep_return,
            self.path_m,
            self.fuel0,
            self.cmd_t,
            self.cmd_n,
        )

    def reset_indices(
        self,
        idx: Sequence[int] | np.ndarray,
        missions: Sequence[Mission],
        rngs: Sequence[np.random.Generator] | None = None,
    ) -> None:
        """Start new episodes for aircraft ``idx`` flying ``missions`` (one per index).

        With randomisation on, aircraft ``idx[j]`` draws its episode's wind, turbulence and twin
        factors from ``rngs[j]`` (the env's mission generators; default: the core's own generator,
        seeded by ``disturbance.seed``); with it off ``rngs`` is not touched.
        """
        idx = np.asarray(idx, dtype=np.int64)
        if len(idx) == 0:
            return
        cfg = self.config
        counts = np.fromiter((m.n_goals for m in missions), np.int64, len(missions))
        self._ensure_capacity(int(counts.max()))
        if (counts == counts[0]).all():  # the usual case: one array for the whole batch
            goals = np.array([m.goals_m for m in missions], dtype=np.float64).reshape(len(missions), -1, 3)
            self.goals[idx, : counts[0]] = goals
            flat = goals.reshape(-1, 3)
        else:
            arrays = [m.as_array() for m in missions]
            for i, a in zip(idx, arrays):
                self.goals[i, : len(a)] = a
            flat = np.concatenate(arrays)
        box = self._box
        if not (
            (flat[:, 0] >= box[0])
            & (flat[:, 0] <= box[1])
            & (flat[:, 1] >= box[2])
            & (flat[:, 1] <= box[3])
            & (flat[:, 2] >= box[4])
            & (flat[:, 2] <= box[5])
        ).all():
            for m in missions:
                m.check_inside(cfg.world)  # raises with the offending mission, goal and the fix
        self.n_goals[idx] = counts
        for i, m in zip(idx.tolist(), missions):
            self.missions[i] = m
        if all(m.start is None for m in missions):
            st = cfg.start
            k = len(idx)
            init = {
                "north_m": np.full(k, st.north_m),
                "east_m": np.full(k, st.east_m),
                "altitude_m": np.full(k, st.altitude_m),
                "airspeed_mps": np.full(k, st.airspeed_mps),
                "heading_rad": np.full(k, math.radians(st.heading_deg)),
                "flight_path_rad": np.full(k, math.radians(st.flight_path_deg)),
            }
        else:
            starts = [m.start or cfg.start for m in missions]
            for s in starts:
                if not cfg.world.contains((s.north_m, s.east_m, s.altitude_m)):
                    raise ConfigError(
                        f"start point {(s.north_m, s.east_m, s.altitude_m)} lies outside the world box; move it inside"
                    )
            init = {
                "north_m": np.array([s.north_m for s in starts]),
                "east_m": np.array([s.east_m for s in starts]),
                "altitude_m": np.array([s.altitude_m for s in starts]),
                "airspeed_mps": np.array([s.airspeed_mps for s in starts]),
                "heading_rad": np.radians([s.heading_deg for s in starts]),
                "flight_path_rad": np.radians([s.flight_path_deg for s in starts]),
            }
        b = self.backend
        if self.randomize is not None:
            self._draw_episode_parameters(idx, rngs)
        fraction = self._draw_start_fuel_fraction(idx, rngs)
        init["fuel_kg"] = cfg.initial_fuel_kg * fraction
        b.reset(idx, init)
        self.active[idx] = 0
        self.reached[idx] = False
        self.min_dist[idx] = np.inf
        self.steps[idx] = 0
        self.ep_return[idx] = 0.0
        self.path_m[idx] = 0.0
        self.fuel_start[idx] = b.get("fuel_kg")[idx]
        self.fuel0[idx] = self.fuel_start[idx] / fraction  # a full tank: exactly the start fuel by default
        self.prev[idx, 0] = b.get("north_m")[idx]
        self.prev[idx, 1] = b.get("east_m")[idx]
        self.prev[idx, 2] = b.get("altitude_m")[idx]
        self.cmd_t[idx] = np.clip(b.get("thrust_n")[idx], self.limits[0], self.limits[1])
        self.cmd_b[idx] = 0.0
        self.cmd_n[idx] = 1.0
        self._encode_obs(idx)

    def _draw_start_fuel_fraction(self, idx: np.ndarray, rngs: Sequence[np.random.Generator] | None) -> np.ndarray:
        """Start fuel of aircraft ``idx`` over a full tank: ones by default (nothing drawn), else one uniform
        in ``start_fuel_fraction`` per aircraft from ``rngs[j]`` (default: the core's own generator)."""
        lo, hi = self.config.start_fuel_fraction
        if lo == hi == 1.0:
            return np.ones(len(idx))
        return np.array([g.uniform(lo, hi) for g in self._reset_generators(idx, rngs)])

    def _reset_generators(
        self, idx: np.ndarray, rngs: Sequence[np.random.Generator] | None
    ) -> Sequence[np.random.Generator]:
        """One generator per reset aircraft: ``rngs`` checked against ``idx``, or the core's own for all."""
        if rngs is None:
            return [self._own_rng] * len(idx)
        if len(rngs) != len(idx):
            raise ValueError(f"{len(rngs)} generators for {len(idx)} aircraft; pass one per reset index")
        return rngs

    def _draw_episode_parameters(self, idx: np.ndarray, rngs: Sequence[np.random.Generator] | None) -> None:
        """Draw (vectorised) and apply the randomised values of aircraft ``idx`` before their reset."""
        assert self.randomize is not None and self.episode_parameters is not None
        drawn, seeds = self.randomize.draw_from(self._reset_generators(idx, rngs))
        for have, new in zip(self.episode_parameters, drawn):
            have[idx] = new
        backend: Any = self.backend  # the point mass: its per-aircraft methods were checked in __init__
        backend.set_episode_parameters(idx, drawn)
        if self.randomize.reseed_turbulence:
            backend.seed_disturbance(idx, seeds)

    def episode_parameter_rows(self, idx: np.ndarray) -> list[dict]:
        """The drawn values of aircraft ``idx`` as dicts (:data:`harness.randomize.EPISODE_PARAMETER_COLUMNS`);
        empty dicts when randomisation is off."""
        if self.episode_parameters is None:
            return [{} for _ in range(len(idx))]
        return EpisodeParameters(*(a[idx] for a in self.episode_parameters)).rows()

    def _encode_obs(self, idx: np.ndarray) -> None:
        """Re-encode the observations of aircraft ``idx`` from their current state and active goal."""
        _encode_indices(idx, self._state_arrays(), self._ep, self._prm, self.obs)

    def _state_arrays(self) -> StateArrays:
        g = self.backend.get
        return StateArrays(
            g("north_m"),
            g("east_m"),
            g("altitude_m"),
            g("airspeed_mps"),
            g("heading_rad"),
            g("flight_path_rad"),
            g("bank_rad"),
            g("fuel_kg"),
        )

    def set_max_episode_steps(self, steps: int) -> None:
        """Change the time limit of every aircraft (running episodes included)."""
        if int(steps) < 1:
            raise ValueError(f"max_episode_steps={steps!r} must be >= 1")
        self._prm = self._prm._replace(max_episode_steps=int(steps))

    # -- goals changed in flight ------------------------------------------------------------
    def set_goals(self, i: int, goals: Sequence[Sequence[float]], keep_reached: bool = True) -> None:
        """Give aircraft ``i`` new goals in the middle of its episode (the operator's real-time retasking).

        ``keep_reached=True``: the goals before the active one (reached or given up) stay in the
        mission with their flags, and ``goals`` replace the active goal and all later ones.
        ``keep_reached=False``: ``goals`` become the whole mission, every reached flag is cleared
        and the first of them is active. The episode goes on (step count, fuel, return kept);
        the last goal is the new final goal. ``obs[i]`` is re-encoded at once.

        Raises :class:`ConfigError` (nothing changed) when a value is not a finite number or a
        goal lies outside the world box (below the ground limit included).
        """
        i = self._check_aircraft(i)
        k = int(min(self.active[i], self.n_goals[i])) if keep_reached else 0
        self._write_goals(i, self._checked_goals(i, goals, keep=k), active=k)

    def append_goal(self, i: int, goal: Sequence[float]) -> None:
        """Add ``goal`` after the final goal of aircraft ``i``; it becomes the new final goal.

        The active goal is unchanged (unless every goal was already done, then ``goal`` is
        active). Validated like :meth:`set_goals`.
        """
        i = self._check_aircraft(i)
        n = int(self.n_goals[i])
        new = self._checked_goals(i, [goal], keep=n)
        self._write_goals(i, new, active=int(self.active[i]))

    def replace_next(self, i: int, goal: Sequence[float]) -> None:
        """Replace the active goal of aircraft ``i`` (the one it is flying to) by ``goal``.

        Later goals are kept. Raises :class:`ConfigError` when aircraft ``i`` has no goal left
        to replace (use :meth:`append_goal`). Validated like :meth:`set_goals`.
        """
        i = self._check_aircraft(i)
        k, n = int(self.active[i]), int(self.n_goals[i])
        if k >= n:
            raise ConfigError(
                f"replace_next({i}, {goal!r}): aircraft {i} has reached all {n} goals, so there is "
                f"no next goal to replace; use append_goal to add one"
            )
        new = self._checked_goals(i, [goal], keep=k)
        self._write_goals(i, new + [(g[0], g[1], g[2]) for g in self.goals[i, k + 1 : n].tolist()], active=k)

    def _check_aircraft(self, i: int) -> int:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= int(i) < self.n:
            raise ConfigError(f"aircraft index {i!r} is not an integer in 0..{self.n - 1}")
        if self.missions[int(i)] is None:
            raise ConfigError(f"aircraft {int(i)} has no mission yet; reset it before changing its goals")
        return int(i)

    def _checked_goals(self, i: int, goals: Sequence[Sequence[float]], keep: int) -> list[tuple[float, float, float]]:
        """The first ``keep`` goals of aircraft ``i`` followed by ``goals``, validated (ConfigError)."""
        new = parse_goals(goals, f"new goals of aircraft {i}")
        out = [(g[0], g[1], g[2]) for g in self.goals[i, :keep].tolist()] + list(new)
        mission = self.missions[i]
        Mission(tuple(out), name=mission.name if mission else "mission").check_inside(self.config.world)
        return out

    def _write_goals(self, i: int, goals: list[tuple[float, float, float]], active: int) -> None:
        """Store a validated goal list for aircraft ``i`` with goal ``active`` active."""
        n = len(goals)
        old_active = int(self.active[i])
        old_goal = self.goals[i, min(old_active, int(self.n_goals[i]) - 1)].copy()
        self._ensure_capacity(n)
        self.goals[i, :n] = goals
        self.goals[i, n:] = 0.0
        self.reached[i, active:] = False
        self.n_goals[i] = n
        self.active[i] = active
        if active != old_active or not np.array_equal(self.goals[i, min(active, n - 1)], old_goal):
            self.min_dist[i] = np.inf  # a new active goal: its closest approach starts afresh
        mission = self.missions[i]
        assert mission is not None  # callers check the aircraft first (_check_aircraft)
        self.missions[i] = dataclasses.replace(mission, goals_m=tuple(goals))
        self._encode_obs(np.array([i], np.int64))

    # -- stepping -------------------------------------------------------------------------
    def step(self, act3: np.ndarray) -> None:
        """Apply (n, 3) action choices, step the backend, update goals/rewards/obs in place."""
        _apply_actions(act3, self.cmd_t, self.cmd_b, self.cmd_n, self.increments, self.limits)
        price = self._fuel_price
        before = self.backend.get("fuel_kg").copy() if price else None
        code = self.backend.step(self.cmd_t, self.cmd_b, self.cmd_n)
        self._post_step(self._state_arrays(), code)
        if before is not None:  # RewardConfig.fuel_per_kg: the price of this step's fuel (default 0: nothing here)
            cost = price * (before - self.backend.get("fuel_kg"))
            self.reward += cost
            self.ep_return += cost

    def _post_step(self, s: StateArrays, code: np.ndarray) -> None:
        """Run the post-step kernel through the compiled overload of its argument types, resolved once.

        numba's dispatcher types every argument on every call: for these tuples of some 50 arrays and
        scalars that is ~10 us, most of a single-aircraft step. The types depend only on the tuples'
        identity (``_ep``, ``_prm``, ``_out``: rebuilt objects rebind) and on the backend's state and
        code arrays (the same dtype and layout every step of one backend), so the overload the
        dispatcher chose on the first call serves every later call with the same tuples.
        """
        ep, prm, out, bound = self._ep, self._prm, self._out, self._post_bound
        if bound is not None and bound[0] is ep and bound[1] is prm and bound[2] is out:
            bound[3](s, code, ep, prm, out)
            return
        args = (s, code, ep, prm, out)
        self._post(*args)  # compiles on first use; afterwards its overload for these types exists
        if not hasattr(self._post, "overloads"):  # NUMBA_DISABLE_JIT=1: a plain Python function, nothing to resolve
            self._post_bound = (ep, prm, out, self._post)
            return
        sig = tuple(self._post.typeof_pyval(a) for a in args)
        self._post_bound = (ep, prm, out, self._post.overloads[sig].entry_point)

    # -- reporting ------------------------------------------------------------------------
    def distance_to_active_m(self, i: int) -> float:
        k = min(int(self.active[i]), int(self.n_goals[i]) - 1)
        g, p = self.goals[i, k], self.prev[i]
        return math.sqrt((g[0] - p[0]) ** 2 + (g[1] - p[1]) ** 2 + (g[2] - p[2]) ** 2)

    def episode_info(self, i: int) -> dict:
        """Diagnostics of aircraft i (the env's ``info``; scalar path, the single env calls it every step).

        :meth:`episode_infos` builds the same dicts for a batch; ``tests/test_env.py`` checks they agree.
        """
        ng = int(self.n_goals[i])
        reached = self.reached[i, :ng]
        info = {
            "termination_reason": REASONS[int(self.reason[i])],
            "termination_detail": DETAILS[int(self.detail[i])],
            "subgoals_reached": reached[:-1].copy(),
            "final_reached": bool(reached[-1]),
            "is_success": mission_success(reached),
            "active_goal": int(self.active[i]),
            "distance_to_goal_m": self.distance_to_active_m(i),
            "episode_return": float(self.ep_return[i]),
            "episode_length": int(self.steps[i]),
            "path_length_m": float(self.path_m[i]),
            "fuel_used_kg": float(self.fuel_start[i] - self.backend.get("fuel_kg")[i]),
        }
        if self.episode_parameters is not None:  # randomisation on: the values this episode drew
            info.update(self.episode_parameter_rows(np.array([i]))[0])
        return info

    def episode_infos(self, idx: np.ndarray) -> list[dict]:
        """:meth:`episode_info` for several aircraft at once (vectorised; the VecEnv's episode ends)."""
        ng = self.n_goals[idx]
        k = np.minimum(self.active[idx], ng - 1)
        dist = np.linalg.norm(self.goals[idx, k] - self.prev[idx], axis=1).tolist()
        reached = self.reached[idx]
        fuel_used = (self.fuel_start[idx] - self.backend.get("fuel_kg")[idx]).tolist()
        cols = zip(
            ng.tolist(),
            self.reason[idx].tolist(),
            self.detail[idx].tolist(),
            self.active[idx].tolist(),
            self.ep_return[idx].tolist(),
            self.steps[idx].tolist(),
            self.path_m[idx].tolist(),
            dist,
            fuel_used,
        )
        out = []
        drawn = self.episode_parameter_rows(idx) if self.episode_parameters is not None else None
        for j, (n, reason, detail, active, ret, length, path, d, fuel) in enumerate(cols):
            r = reached[j, :n]
            out.append(
                {
                    "termination_reason": REASONS[reason],
                    "termination_detail": DETAILS[detail],
                    "subgoals_reached": r[:-1].copy(),
                    "final_reached": bool(r[-1]),
                    "is_success": mission_success(r),
                    "active_goal": active,
                    "distance_to_goal_m": d,
                    "episode_return": ret,
                    "episode_length": length,
                    "path_length_m": path,
                    "fuel_used_kg": fuel,
                }
            )
            if drawn is not None:
                out[-1].update(drawn[j])
        return out
