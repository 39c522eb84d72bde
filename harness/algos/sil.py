"""Self-imitation learning (Oh et al., ICML 2018): episode replay, prioritised sampling, loss.

Replay
    Whole episodes as (s, a, R), R the discounted Monte-Carlo return of the **scaled**
    extrinsic reward (``reward_scale * env reward``; no intrinsic reward). An episode is
    stored only if some step earned a positive env reward. Storage is a FIFO ring of
    transitions (the oldest are overwritten, as in the reference).

Episodes spanning rollouts
    Each env's unfinished episode is kept as a *pending* segment between rollouts. The
    bookkeeping is vectorised once per rollout over the rollout-buffer arrays (no Python
    loop per env or per step): pending and new transitions are scattered into one
    env-major sequence, split at episode ends, and the returns of the kept episodes are
    computed with a log-depth segmented scan (:func:`discounted_returns`).

Time-limit truncation
    A truncated episode is *kept* and its return bootstrapped with the critic: the last
    reward is ``r_T + gamma * V(s_terminal)``, exactly the reward SB3's PPO uses for
    time-outs (the rollout buffer already holds it). Whether it earned a positive reward
    is judged on the env rewards only, never on the bootstrap. Only the last
    ``capacity`` steps of an episode can be stored, so pending segments are capped at
    ``capacity`` transitions (dropping the oldest, which changes no stored return).

Priorities
    New transitions get the largest priority seen so far (1.0 at start); after each SIL
    update the sampled transitions get ``max(clip(R - V, 0, clip), 1e-6)``. Sampling
    probability ``P(i) = p_i^alpha / sum_j p_j^alpha``; importance weight
    ``w_i = (N P(i))^-beta / max_j (N P(j))^-beta``.

Loss (:func:`sil_losses`), only where R > V (elsewhere the gradient is exactly zero)
    policy ``sum_i w_i * clip(R_i - V_i, 0, clip) * min(-log pi(a_i|s_i), max_nlogp)``
    value ``sum_i w_i * 0.5 * ((R_i - V_i)+)^2``, both divided by ``max(#valid, 64)``;
    ``total = policy + w_value * value``. The ``-log pi`` cap bounds the loss *value* but
    keeps its gradient (straight-through, as in the reference code).

Random draws use numpy's global generator (seeded by SB3), so a model seed fixes them.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt
import torch as th

#: Lower bound of the SIL loss normaliser ``max(#valid, MIN_NORMALISER)`` (reference: 64).
MIN_NORMALISER = 64
_MIN_PRIORITY = 1e-6


def discounted_returns(rewards: np.ndarray, episode_ends: np.ndarray, gamma: float) -> np.ndarray:
    """Exact ``R_t = r_t + gamma * R_{t+1} * (1 - end_t)`` over a 1-D sequence of episodes.

    Vectorised as a doubling (Hillis-Steele) scan: after k rounds each entry holds the
    discounted sum of its next 2**k rewards within its episode, so the cost is
    O(N log L) for longest episode length L, with no division and no loss of precision
    for long episodes. The sequence past the last element counts as an episode end.

    :param rewards: shape (N,), rewards in time order, episodes back to back.
    :param episode_ends: shape (N,), True on the last step of each episode.
    :return: float64 returns, shape (N,).
    """
    a = np.asarray(rewards, dtype=np.float64).copy()
    b = np.where(np.asarray(episode_ends, dtype=bool), 0.0, float(gamma))
    n = a.shape[0]
    if n == 0:
        return a
    ends = np.flatnonzero(episode_ends)
    starts = np.concatenate(([0], ends[:-1] + 1)) if ends.size else np.array([0])
    longest = int(max(np.max(np.diff(np.append(starts, n))), 1))
    span = 1
    while span < longest:
        a[:-span] += b[:-span] * a[span:]
        b[:-span] *= b[span:]
        b[-span:] = 0.0
        span *= 2
    return a


@numba.njit(cache=True, nogil=True)
def _gather_rows(idx: np.ndarray, first: np.ndarray, second: np.ndarray, out: np.ndarray) -> None:
    """``out[k] = first[idx[k]]`` where ``idx[k] < len(first)``, else ``second[idx[k] - len(first)]`` (2-D rows).

    One pass over the rows: the copy numpy's boolean-mask indexing makes of the two sources, 3-4x faster
    (the SIL bookkeeping of a late-training rollout gathers tens of thousands of pending observations).
    """
    n_first = first.shape[0]
    for k in range(idx.size):
        i = idx[k]
        if i < n_first:
            out[k, :] = first[i, :]
        else:
            out[k, :] = second[i - n_first, :]


@numba.njit(cache=True, nogil=True)
def _running_sum(x: np.ndarray, out: np.ndarray) -> None:
    """``out = np.cumsum(x)`` for float64 ``x``: the same left-to-right additions (so the same numbers), ~4x faster."""
    total = 0.0
    for i in range(x.size):
        total += x[i]
        out[i] = total


class SILBatch(NamedTuple):
    """One prioritised sample: buffer indices, observations, actions, returns, IS weights."""

    indices: np.ndarray
    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    weights: np.ndarray


class SILLosses(NamedTuple):
    """Unscaled SIL loss terms of one batch (see module docstring)."""

    total: th.Tensor  #: policy + w_value * value
    policy: th.Tensor
    value: th.Tensor
    n_valid: int  #: samples with R > V
    clipped_advantages: th.Tensor  #: clip(R - V, 0, clip), detached: the new priorities


def sil_losses(
    values: th.Tensor,
    log_prob: th.Tensor,
    returns: th.Tensor,
    weights: th.Tensor,
    clip: float,
    max_nlogp: float,
    w_value: float,
    min_normaliser: int = MIN_NORMALISER,
) -> SILLosses:
    """SIL policy and value losses of a batch; only samples with ``R > V`` carry gradient.

    :param values: V(s), shape (B,), with gradient.
    :param log_prob: log pi(a|s), shape (B,), with gradient.
    :param returns: Monte-Carlo returns R, shape (B,).
    :param weights: importance weights, shape (B,).
    """
    values = values.reshape(-1)
    advantages = returns - values.detach()
    valid = advantages > 0
    n_valid = int(valid.sum())
    normaliser = float(max(n_valid, min_normaliser))
    clipped = advantages.clamp(0.0, clip)  # exactly 0 where R <= V
    nlogp = -log_prob
    capped_nlogp = nlogp + (nlogp.clamp(max=max_nlogp) - nlogp).detach()
    policy = (weights * clipped * capped_nlogp).sum() / normaliser
    gap = th.where(valid, returns - values, th.zeros_like(values))  # (R - V)+ with gradient, 0 elsewhere
    value = (weights * 0.5 * gap.pow(2)).sum() / normaliser
    return SILLosses(policy + w_value * value, policy, value, n_valid, clipped)


class SILReplay:
    """Prioritised FIFO replay of successful episodes for self-imitation.

    :param capacity: maximum number of stored transitions.
    :param obs_shape: shape of one observation.
    :param action_dim: length of one stored action (1 for Discrete).
    :param n_envs: number of envs whose partial episodes are tracked.
    :param gamma: discount of the Monte-Carlo returns.
    :param alpha: prioritisation exponent.
    """

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        action_dim: int,
        n_envs: int,
        gamma: float,
        alpha: float,
        obs_dtype: npt.DTypeLike = np.float32,
        action_dtype: npt.DTypeLike = np.int64,
    ):
        self.capacity = int(capacity)
        self.obs_shape = tuple(obs_shape)
        self.action_dim = int(action_dim)
        self.n_envs = int(n_envs)
        self.gamma = float(gamma)
        self.alpha = float(alpha)
        self.observations = np.zeros((self.capacity, *self.obs_shape), dtype=obs_dtype)
        self.actions = np.zeros((self.capacity, self.action_dim), dtype=action_dtype)
        self.returns = np.zeros(self.capacity, dtype=np.float32)
        self.priorities = np.zeros(self.capacity, dtype=np.float64)
        #: ``priorities ** alpha``, kept up to date where priorities change (sampling then
        #: skips a power over the whole replay; the values are the same element by element)
        self.priorities_alpha = np.zeros(self.capacity, dtype=np.float64)
        self.pos = 0  #: next write index
        self.size = 0  #: stored transitions
        self.max_priority = 1.0
        self.episodes_stored = 0  #: episodes ever added
        self.clear_pending()

    # ---------------------------------------------------------------- pending episodes
    def clear_pending(self) -> None:
        """Forget every env's unfinished episode (call when the envs are reset)."""
        self.pending_observations = np.zeros((0, *self.obs_shape), dtype=self.observations.dtype)
        self.pending_actions = np.zeros((0, self.action_dim), dtype=self.actions.dtype)
        self.pending_rewards = np.zeros(0, dtype=np.float32)
        self.pending_positive = np.zeros(0, dtype=bool)
        self.pending_counts = np.zeros(self.n_envs, dtype=np.int64)

    def add_rollout(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        positive: np.ndarray,
        dones: np.ndarray,
    ) -> dict[str, int]:
        """Add one rollout, time-major (T, n_envs, ...); store the finished positive episodes.

        :param observations: s_t, shape (T, E, *obs_shape).
        :param actions: a_t, shape (T, E, action_dim).
        :param rewards: scaled reward of step t, bootstrap included at time-outs, (T, E).
        :param positive: whether the env reward of step t was > 0, (T, E).
        :param dones: whether step t ended its episode (terminated or truncated), (T, E).
        :return: counts: ``episodes_finished``, ``episodes_stored``, ``transitions_stored``.
        """
        T, E = rewards.shape
        if E != self.n_envs:
            raise ValueError(
                f"rollout has {E} envs but the SIL replay tracks {self.n_envs}; rebuild the model for this env"
            )
        counts = self.pending_counts
        n_pend = int(counts.sum())
        n_total = n_pend + T * E
        env_first = np.cumsum(counts) - counts + np.arange(E) * T  # first combined index of each env
        # Combined env-major order: env e's pending steps, then its T new steps.
        pend_env = np.repeat(np.arange(E), counts)
        pos_pend = np.arange(n_pend) + pend_env * T
        new_t = np.tile(np.arange(T), E)
        new_e = np.repeat(np.arange(E), T)
        pos_new = env_first[new_e] + counts[new_e] + new_t
        src = np.empty(n_total, dtype=np.int64)  # index into [pending ; new time-major flat]
        src[pos_pend] = np.arange(n_pend)
        src[pos_new] = n_pend + new_t * E + new_e
        rew = np.empty(n_total, dtype=np.float32)
        rew[pos_pend] = self.pending_rewards
        rew[pos_new] = rewards[new_t, new_e]
        pos = np.empty(n_total, dtype=bool)
        pos[pos_pend] = self.pending_positive
        pos[pos_new] = positive[new_t, new_e]
        done = np.zeros(n_total, dtype=bool)
        done[pos_new] = dones[new_t, new_e]

        # Segments: a new one starts at each env's first index and after each episode end.
        is_start = np.zeros(n_total, dtype=bool)
        is_start[env_first] = True
        is_start[1:] |= done[:-1]
        starts = np.flatnonzero(is_start)
        seg_ends = np.append(starts[1:], n_total) - 1
        seg_id = np.cumsum(is_start) - 1
        complete = done[seg_ends]
        seg_positive = np.logical_or.reduceat(pos, starts)
        from_end = seg_ends[seg_id] - np.arange(n_total)  # steps until the segment's last step
        within_cap = from_end < self.capacity
        keep = (complete & seg_positive)[seg_id] & within_cap
        pend = ~complete[seg_id] & within_cap

        def gather(sel: np.ndarray, pending: np.ndarray, new: np.ndarray) -> np.ndarray:
            row_shape = new.shape[2:]
            out = np.empty((sel.size, *row_shape), dtype=new.dtype)
            width = int(np.prod(row_shape, dtype=np.int64))
            _gather_rows(
                src[sel],
                np.ascontiguousarray(pending, dtype=new.dtype).reshape(-1, width),
                np.ascontiguousarray(new).reshape(T * E, width),
                out.reshape(sel.size, width),
            )
            return out

        kept = np.flatnonzero(keep)
        if kept.size:
            ret = discounted_returns(rew[kept], done[kept], self.gamma)
            self._insert(
                gather(kept, self.pending_observations, observations), gather(kept, self.pending_actions, actions), ret
            )
        new_pend = np.flatnonzero(pend)
        new_pending_obs = gather(new_pend, self.pending_observations, observations)
        new_pending_act = gather(new_pend, self.pending_actions, actions)
        self.pending_rewards, self.pending_positive = rew[new_pend], pos[new_pend]
        self.pending_observations, self.pending_actions = new_pending_obs, new_pending_act
        self.pending_counts = np.bincount(np.searchsorted(env_first, new_pend, side="right") - 1, minlength=E)
        n_stored_eps = int((complete & seg_positive).sum())
        self.episodes_stored += n_stored_eps
        return {
            "episodes_finished": int(complete.sum()),
            "episodes_stored": n_stored_eps,
            "transitions_stored": int(kept.size),
        }

    def _insert(self, observations: np.ndarray, actions: np.ndarray, returns: np.ndarray) -> None:
        n = len(returns)
        if n > self.capacity:
            observations, actions, returns = (
                observations[-self.capacity :],
                actions[-self.capacity :],
                returns[-self.capacity :],
            )
            n = self.capacity
        idx = (self.pos + np.arange(n)) % self.capacity
        self.observations[idx] = observations
        self.actions[idx] = actions
        self.returns[idx] = returns
        self.priorities[idx] = self.max_priority
        self.priorities_alpha[idx] = self.priorities[idx] ** self.alpha
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    # ---------------------------------------------------------------- sampling
    def sample(self, batch_size: int, beta: float) -> SILBatch:
        """Draw ``batch_size`` transitions (with replacement) with probability p^alpha / sum p^alpha."""
        if self.size == 0:
            raise ValueError("the SIL replay is empty; add episodes with a positive reward first")
        p = self.priorities_alpha[: self.size]
        cdf = np.empty_like(p)
        _running_sum(p, cdf)  # np.cumsum's numbers; the prioritised draw runs it over the whole replay each step
        total = cdf[-1]
        idx = np.minimum(np.searchsorted(cdf, np.random.random(batch_size) * total, side="right"), self.size - 1)
        prob = p[idx] / total
        weights = (self.size * prob) ** (-beta) / (self.size * p.min() / total) ** (-beta)
        return SILBatch(idx, self.observations[idx], self.actions[idx], self.returns[idx], weights.astype(np.float32))

    def update_priorities(self, indices: np.ndarray, clipped_advantages: np.ndarray) -> None:
        """Set the priorities of sampled transitions to their new ``clip(R - V, 0, clip)`` (>= 1e-6)."""
        pri = np.maximum(np.asarray(clipped_advantages, dtype=np.float64), _MIN_PRIORITY)
        self.priorities[indices] = pri
        self.priorities_alpha[indices] = self.priorities[indices] ** self.alpha
        self.max_priority = max(self.max_priority, float(pri.max(initial=0.0)))

    # ---------------------------------------------------------------- persistence
    def state_dict(self) -> dict[str, np.ndarray]:
        """Every array and counter needed to continue exactly (stored part only)."""
        n = self.size
        return {
            "observations": self.observations[:n],
            "actions": self.actions[:n],
            "returns": self.returns[:n],
            "priorities": self.priorities[:n],
            "pos": np.array(self.pos),
            "size": np.array(n),
            "max_priority": np.array(self.max_priority),
            "episodes_stored": np.array(self.episodes_stored),
            "capacity": np.array(self.capacity),
            "pending_observations": self.pending_observations,
            "pending_actions": self.pending_actions,
            "pending_rewards": self.pending_rewards,
            "pending_positive": self.pending_positive,
            "pending_counts": self.pending_counts,
        }

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict` output; pending episodes are dropped if the env count changed."""
        if int(state["capacity"]) != self.capacity or tuple(state["observations"].shape[1:]) != self.obs_shape:
            raise ValueError(
                f"saved SIL replay has capacity {int(state['capacity'])} and observation shape "
                f"{tuple(state['observations'].shape[1:])}, this model expects {self.capacity} and {self.obs_shape}; "
                "load it with the config and env it was saved with"
            )
        n = int(state["size"])
        self.observations[:n] = state["observations"]
        self.actions[:n] = state["actions"]
        self.returns[:n] = state["returns"]
        self.priorities[:n] = state["priorities"]
        self.priorities_alpha[:n] = self.priorities[:n] ** self.alpha
        self.size, self.pos = n, int(state["pos"])
        self.max_priority = float(state["max_priority"])
        self.episodes_stored = int(state["episodes_stored"])
        if len(state["pending_counts"]) == self.n_envs:
            self.pending_observations = state["pending_observations"].astype(self.observations.dtype)
            self.pending_actions = state["pending_actions"].astype(self.actions.dtype)
            self.pending_rewards = state["pending_rewards"].astype(np.float32)
            self.pending_positive = state["pending_positive"].astype(bool)
            self.pending_counts = state["pending_counts"].astype(np.int64)
        else:
            self.clear_pending()
