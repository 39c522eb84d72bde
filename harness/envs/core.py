"""The batched goal-conditioned simulation shared by the single env and the VecEnv.

:class:`GoalCore` owns n aircraft (through any :class:`~harness.dynamics.DynamicsBackend`),
their held commands, missions and episode bookkeeping. One :meth:`GoalCore.step` applies
n actions, steps the backend once and runs one numba kernel for goals, rewards,
terminations and observations of all n aircraft. The single env is ``GoalCore(n=1)``;
the VecEnv is ``GoalCore(n=N)``; both therefore run the same code.

Episode rules (paper 3.5 and 6.2; see the env docstring for the full statement):

* the active goal is reached when the straight segment flown during the step passes
  within ``goal_radius_m`` of it: reward ``+20``, the next goal becomes active; reaching
  the final goal terminates the episode (``goal_reached``);
* a subgoal flown past (closest approach within ``miss_radius_m``, then the distance grows
  by ``miss_margin_m``) is given up and the next goal activated, with no reward; the
  mission can then no longer succeed but the agent continues (paper Figure 16);
* leaving the world box: ``-10``, terminated (``out_of_bounds``); fuel exhausted: ``-5``,
  terminated (``fuel_empty``); envelope divergence reported by the backend: ``-10``,
  terminated (``diverged_<reason>``); every step ``-0.01``;
* ``max_episode_steps`` reached: truncated (``time_limit``), never terminated.
"""

from __future__ import annotations

import math
import types
from typing import Sequence

import numba
import numpy as np

from harness.config import ConfigError, load_aircraft
from harness.dynamics import Divergence, make_backend
from harness.envs.config import EnvConfig
from harness.envs.missions import Mission
from harness.envs.observation import OBS_DIM, encode_one

# Termination reason codes (int8) and their strings.
NONE, GOAL_REACHED, OUT_OF_BOUNDS, FUEL_EMPTY, TIME_LIMIT = 0, 1, 2, 3, 4
_DIVERGED_BASE = 10
REASONS: dict[int, str] = {NONE: "", GOAL_REACHED: "goal_reached", OUT_OF_BOUNDS: "out_of_bounds",
                           FUEL_EMPTY: "fuel_empty", TIME_LIMIT: "time_limit"}
REASONS.update({_DIVERGED_BASE + int(d): d.reason for d in Divergence if d != Divergence.OK})

N_ACTIONS = 27


def decode_action(a: int) -> tuple[int, int, int]:
    """Discrete action index -> (thrust, bank, load-factor) choices, each 0 down / 1 hold / 2 up."""
    return a // 9, (a // 3) % 3, a % 3


def encode_action(thrust: int, bank: int, load_factor: int) -> int:
    """Inverse of :func:`decode_action`."""
    return 9 * thrust + 3 * bank + load_factor


@numba.njit(cache=True)
def _apply_actions(act3, cmd_t, cmd_b, cmd_n, inc, lim):
    """Move held commands one increment up/hold/down and clip to the aircraft limits."""
    for i in range(cmd_t.shape[0]):
        cmd_t[i] = min(max(cmd_t[i] + (act3[i, 0] - 1) * inc[0], lim[0]), lim[1])
        cmd_b[i] = min(max(cmd_b[i] + (act3[i, 1] - 1) * inc[1], -lim[2]), lim[2])
        cmd_n[i] = min(max(cmd_n[i] + (act3[i, 2] - 1) * inc[2], lim[3]), lim[4])


def _post_loop(north, east, alt, vel, psi, gam, bank, fuel, code, prev, goals, n_goals, active, reached,
               min_dist, steps, ep_ret, path, fuel0, cmd_t, cmd_n, box, prm, rew, skip, full, obs,
               out_rew, out_term, out_trunc, out_reason):
    """Goals, rewards, terminations and observations of every aircraft after a backend step."""
    radius, miss_r, miss_m, max_steps, t_max, n_lo, n_hi, v_lo, v_hi = prm
    for i in numba.prange(north.shape[0]):
        n0, e0, h0 = prev[i, 0], prev[i, 1], prev[i, 2]
        n1, e1, h1 = north[i], east[i], alt[i]
        sn, se, sh = n1 - n0, e1 - e0, h1 - h0
        seg2 = sn * sn + se * se + sh * sh
        path[i] += math.sqrt(seg2)
        steps[i] += 1
        r = rew[3]
        term = False
        reason = 0
        if code[i] != 0:
            term = True
            reason = 10 + code[i]
            r += rew[4]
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
                r += rew[0]
                active[i] = k + 1
                min_dist[i] = np.inf
                if k + 1 >= n_goals[i]:
                    term = True
                    reason = 1
            else:
                dn, de, dh = n1 - gn, e1 - ge, h1 - gh
                d = math.sqrt(dn * dn + de * de + dh * dh)
                if d < min_dist[i]:
                    min_dist[i] = d
                elif skip and k < n_goals[i] - 1 and min_dist[i] <= miss_r and d > min_dist[i] + miss_m:
                    active[i] = k + 1
                    min_dist[i] = np.inf
            if not term:
                if not (box[0] <= n1 <= box[1] and box[2] <= e1 <= box[3] and box[4] <= h1 <= box[5]):
                    term = True
                    reason = 2
                    r += rew[1]
                elif fuel[i] <= 0.0:
                    term = True
                    reason = 3
                    r += rew[2]
        trunc = False
        if not term and steps[i] >= max_steps:
            trunc = True
            reason = 4
        ep_ret[i] += r
        out_rew[i] = r
        out_term[i] = term
        out_trunc[i] = trunc
        out_reason[i] = reason
        prev[i, 0], prev[i, 1], prev[i, 2] = n1, e1, h1
        _encode(i, north, east, alt, vel, psi, gam, bank, fuel, goals, n_goals, active, fuel0, cmd_t, cmd_n,
                prm, full, obs)


def _compiled_variant(fn, name: str, **options):
    """Compile ``fn`` under its own name (numba caches by qualified name, so variants never collide)."""
    clone = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = name
    return numba.njit(cache=True, **options)(clone)


# One source, two builds: prange is a plain range in the serial build (n = 1 stays fast).
_post_serial = _compiled_variant(_post_loop, "_post_serial")
_post_parallel = _compiled_variant(_post_loop, "_post_parallel", parallel=True)


@numba.njit(cache=True, inline="always")
def _encode(i, north, east, alt, vel, psi, gam, bank, fuel, goals, n_goals, active, fuel0, cmd_t, cmd_n, prm,
            full, obs):
    radius, miss_r, miss_m, max_steps, t_max, n_lo, n_hi, v_lo, v_hi = prm
    k = min(active[i], n_goals[i] - 1)
    encode_one(obs[i], bank[i], psi[i], gam[i], goals[i, k, 0] - north[i], goals[i, k, 1] - east[i],
               goals[i, k, 2] - alt[i], full, cmd_t[i] / t_max, (cmd_n[i] - n_lo) / (n_hi - n_lo),
               (vel[i] - v_lo) / (v_hi - v_lo), fuel[i] / fuel0[i])


@numba.njit(cache=True)
def _encode_indices(idx, north, east, alt, vel, psi, gam, bank, fuel, goals, n_goals, active, fuel0, cmd_t,
                    cmd_n, prm, full, obs):
    for j in range(idx.shape[0]):
        _encode(idx[j], north, east, alt, vel, psi, gam, bank, fuel, goals, n_goals, active, fuel0, cmd_t,
                cmd_n, prm, full, obs)


class GoalCore:
    """n aircraft flying missions; the engine under :class:`UAVGoalEnv` and :class:`UAVGoalVecEnv`."""

    def __init__(self, config: EnvConfig, n: int = 1, backend=None) -> None:
        config.validate()
        self.config = config
        self.n = int(n)
        self.aircraft = load_aircraft(config.aircraft)
        self.backend = backend if backend is not None else make_backend(
            config.dynamics, self.aircraft, n=self.n, agent_dt_s=config.agent_dt_s, **config.backend_options)
        if self.backend.n != self.n:
            raise ValueError(f"backend has n={self.backend.n} aircraft but the core was asked for n={self.n}")
        c = self.aircraft.commands
        pm = self.aircraft.pointmass
        self.obs_dim = OBS_DIM[config.obs_mode]
        self._full = config.obs_mode == "full"
        self.increments = np.array([c.thrust_step_n, math.radians(c.bank_step_deg), c.load_factor_step])
        self.limits = np.array([c.thrust_min_n, c.thrust_max_n, math.radians(c.bank_max_deg), c.load_factor_min,
                              c.load_factor_max])
        self._prm = (config.goal_radius_m, config.miss_radius_m, config.miss_margin_m, config.max_episode_steps,
                     c.thrust_max_n, c.load_factor_min, c.load_factor_max, pm.airspeed_min_mps, pm.airspeed_max_mps)
        r = config.rewards
        self._rew = np.array([r.goal, r.out_of_bounds, r.fuel_empty, r.step, r.diverged])
        self._box = config.world.as_array()
        n = self.n
        self.goals = np.zeros((n, 1, 3))
        self.n_goals = np.ones(n, np.int64)
        self.active = np.zeros(n, np.int64)
        self.reached = np.zeros((n, 1), np.bool_)
        self.min_dist = np.full(n, np.inf)
        self.steps = np.zeros(n, np.int64)
        self.ep_return = np.zeros(n)
        self.path_m = np.zeros(n)
        self.fuel0 = np.full(n, config.initial_fuel_kg)
        self.prev = np.zeros((n, 3))
        self.cmd_t = np.zeros(n)
        self.cmd_b = np.zeros(n)
        self.cmd_n = np.ones(n)
        self.obs = np.zeros((n, self.obs_dim), np.float32)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, np.bool_)
        self.truncated = np.zeros(n, np.bool_)
        self.reason = np.zeros(n, np.int8)
        self.missions: list[Mission | None] = [None] * n
        self._post = _post_parallel if n >= 512 else _post_serial  # threads pay off only for large n

    # -- resets ---------------------------------------------------------------------------
    def _ensure_capacity(self, k: int) -> None:
        if k > self.goals.shape[1]:
            goals = np.zeros((self.n, k, 3))
            goals[:, : self.goals.shape[1]] = self.goals
            reached = np.zeros((self.n, k), np.bool_)
            reached[:, : self.reached.shape[1]] = self.reached
            self.goals, self.reached = goals, reached

    def reset_indices(self, idx: Sequence[int], missions: Sequence[Mission]) -> None:
        """Start new episodes for aircraft ``idx`` flying ``missions`` (one per index)."""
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
        if not ((flat[:, 0] >= box[0]) & (flat[:, 0] <= box[1]) & (flat[:, 1] >= box[2]) & (flat[:, 1] <= box[3])
                & (flat[:, 2] >= box[4]) & (flat[:, 2] <= box[5])).all():
            for m in missions:
                m.check_inside(cfg.world)  # raises with the offending mission, goal and the fix
        self.n_goals[idx] = counts
        for i, m in zip(idx.tolist(), missions):
            self.missions[i] = m
        if all(m.start is None for m in missions):
            st = cfg.start
            k = len(idx)
            init = {"north_m": np.full(k, st.north_m), "east_m": np.full(k, st.east_m),
                    "altitude_m": np.full(k, st.altitude_m), "airspeed_mps": np.full(k, st.airspeed_mps),
                    "heading_rad": np.full(k, math.radians(st.heading_deg)),
                    "flight_path_rad": np.full(k, math.radians(st.flight_path_deg))}
        else:
            starts = [m.start or cfg.start for m in missions]
            for s in starts:
                if not cfg.world.contains((s.north_m, s.east_m, s.altitude_m)):
                    raise ConfigError(f"start point {(s.north_m, s.east_m, s.altitude_m)} lies outside the world box; "
                                      f"move it inside")
            init = {
                "north_m": np.array([s.north_m for s in starts]),
                "east_m": np.array([s.east_m for s in starts]),
                "altitude_m": np.array([s.altitude_m for s in starts]),
                "airspeed_mps": np.array([s.airspeed_mps for s in starts]),
                "heading_rad": np.radians([s.heading_deg for s in starts]),
                "flight_path_rad": np.radians([s.flight_path_deg for s in starts]),
            }
        init["fuel_kg"] = np.full(len(idx), cfg.initial_fuel_kg)
        b = self.backend
        b.reset(idx, init)
        self.active[idx] = 0
        self.reached[idx] = False
        self.min_dist[idx] = np.inf
        self.steps[idx] = 0
        self.ep_return[idx] = 0.0
        self.path_m[idx] = 0.0
        self.fuel0[idx] = b.get("fuel_kg")[idx]
        self.prev[idx, 0] = b.get("north_m")[idx]
        self.prev[idx, 1] = b.get("east_m")[idx]
        self.prev[idx, 2] = b.get("altitude_m")[idx]
        self.cmd_t[idx] = np.clip(b.get("thrust_n")[idx], self.limits[0], self.limits[1])
        self.cmd_b[idx] = 0.0
        self.cmd_n[idx] = 1.0
        _encode_indices(idx, *self._state_arrays(), self.goals, self.n_goals, self.active, self.fuel0, self.cmd_t,
                        self.cmd_n, self._prm, self._full, self.obs)

    def _state_arrays(self):
        g = self.backend.get
        return (g("north_m"), g("east_m"), g("altitude_m"), g("airspeed_mps"), g("heading_rad"),
                g("flight_path_rad"), g("bank_rad"), g("fuel_kg"))

    def set_max_episode_steps(self, steps: int) -> None:
        """Change the time limit of every aircraft (running episodes included)."""
        if int(steps) < 1:
            raise ValueError(f"max_episode_steps={steps!r} must be >= 1")
        prm = list(self._prm)
        prm[3] = int(steps)
        self._prm = tuple(prm)

    # -- stepping -------------------------------------------------------------------------
    def step(self, act3: np.ndarray) -> None:
        """Apply (n, 3) action choices, step the backend, update goals/rewards/obs in place."""
        _apply_actions(act3, self.cmd_t, self.cmd_b, self.cmd_n, self.increments, self.limits)
        code = self.backend.step(self.cmd_t, self.cmd_b, self.cmd_n)
        self._post(*self._state_arrays(), code, self.prev, self.goals, self.n_goals, self.active, self.reached,
                   self.min_dist, self.steps, self.ep_return, self.path_m, self.fuel0, self.cmd_t, self.cmd_n,
                   self._box, self._prm, self._rew, self.config.skip_missed_subgoals, self._full, self.obs,
                   self.reward, self.terminated, self.truncated, self.reason)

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
        final = bool(reached[-1])
        return {
            "termination_reason": REASONS[int(self.reason[i])],
            "subgoals_reached": reached[:-1].copy(),
            "final_reached": final,
            "is_success": final and bool(reached.all()),
            "active_goal": int(self.active[i]),
            "distance_to_goal_m": self.distance_to_active_m(i),
            "episode_return": float(self.ep_return[i]),
            "episode_length": int(self.steps[i]),
            "path_length_m": float(self.path_m[i]),
            "fuel_used_kg": float(self.fuel0[i] - self.backend.get("fuel_kg")[i]),
        }

    def episode_infos(self, idx: np.ndarray) -> list[dict]:
        """:meth:`episode_info` for several aircraft at once (vectorised; the VecEnv's episode ends)."""
        ng = self.n_goals[idx]
        k = np.minimum(self.active[idx], ng - 1)
        dist = np.linalg.norm(self.goals[idx, k] - self.prev[idx], axis=1).tolist()
        reached = self.reached[idx]
        fuel_used = (self.fuel0[idx] - self.backend.get("fuel_kg")[idx]).tolist()
        cols = zip(ng.tolist(), self.reason[idx].tolist(), self.active[idx].tolist(), self.ep_return[idx].tolist(),
                   self.steps[idx].tolist(), self.path_m[idx].tolist(), dist, fuel_used)
        out = []
        for j, (n, reason, active, ret, length, path, d, fuel) in enumerate(cols):
            r = reached[j, :n]
            final = bool(r[-1])
            out.append({
                "termination_reason": REASONS[reason], "subgoals_reached": r[:-1].copy(), "final_reached": final,
                "is_success": final and bool(r.all()), "active_goal": active, "distance_to_goal_m": d,
                "episode_return": ret, "episode_length": length, "path_length_m": path, "fuel_used_kg": fuel,
            })
        return out
