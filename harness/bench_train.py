"""``uav-harness bench train``: the trainer's env-steps/s beside plain SB3 PPO, like with like, and where the time goes.

Measured in one run, on stage-1 missions of ``curriculum/paper.toml`` (its env, network,
rollout and minibatch sizes):

- ``reference``: what a first script gets: ``PPO("MlpPolicy", DummyVecEnv([UAVGoalEnv] * 16))``
  with torch's default thread count (the README's first-script baseline);
- ``plain_ppo_t1`` / ``plain_ppo_t2``: plain SB3 ``PPO`` on the project's batched
  ``UAVGoalVecEnv`` with the paper config's n_envs, n_steps, batch_size, n_epochs, gamma,
  GAE lambda, clip range, entropy / value coefficients and network (its activation module too:
  ``FastTanh`` under ``algo.fast_tanh``, ``RationalTanh`` under ``algo.rational_tanh``; its action
  distribution and its sampling stay SB3's), at 1 and 2 torch threads;
- ``harness_t1`` / ``harness_t2``: the trainer's algorithm (``build_model``: PPO + RND + SIL as
  configured) on the same env at 1 and 2 torch threads;
- with ``components`` (``bench train --components``), at the largest thread count N: the trainer
  with RND and SIL off (``harness_off_tN``: plain PPO's work, and its very numbers at
  ``reward_scale = 1``, so its gap to ``plain_ppo_tN`` is this implementation's against SB3's),
  with RND only (``harness_rnd_tN``) and with SIL only (``harness_sil_tN``).
  ``component_us_per_step`` turns them into microseconds per
  env step: ``implementation`` (off minus plain), ``rnd`` and ``sil`` (each minus off) and
  ``rnd_and_sil`` (the configured trainer minus off): what the method itself adds to a PPO step.

``linear_macs_per_step`` (:mod:`harness.algos.cost`) counts the same parts in arithmetic, from the
config: the multiply-accumulates of the linear layers per env step of plain PPO and of what RND
and SIL add, and ``ceiling_vs_plain_ppo``, the trainer's speed over plain PPO's if every one cost
the same time. With ``components``, ``component_ns_per_kmac`` divides the measured microseconds by
those counts (``ppo``: the trainer with RND and SIL off; ``method``: ``rnd_and_sil``), and
``ceiling_at_ppo_cost_per_mac`` is the ratio to plain PPO the trainer would reach if the method's
MACs cost what PPO's do in ``harness_off``.

``tN`` is N threads for torch's intra-op pool and for numba's env kernels alike
(:func:`harness.algos.ppo.set_compute_threads`), for plain PPO and the trainer.

Each is warmed up with one ``learn`` call (compilation, RND warm-up, first rollout); the
trainer's SIL replay is then filled to its capacity with the warm-up rollout's transitions
(early stage-1 rollouts hold almost no successful episode, and a long run's replay is full,
so ``sil_update`` costs what it costs in training). Then the measurements take turns, one
whole iteration (rollout + update) each, for ``seconds`` per measurement in all: every one sees
the same share of whatever else runs on the machine. For every measurement the
profile splits the wall-clock into ``env_step`` (VecEnv.step), ``policy_inference`` (actions,
values, time-out bootstraps during the rollout), ``rnd_rollout`` (RND bonus, normalisers and
intrinsic GAE), ``sil_store`` (SIL episode bookkeeping), ``ppo_update`` (the PPO epochs, with
RND's intrinsic value and predictor losses when enabled), ``sil_update`` (SIL gradient steps)
and ``other`` (buffers, GAE, SB3 bookkeeping), as shares of wall-clock and as CPU microseconds
per env step. ``cpu_per_wall`` is process CPU time over wall time: well below the thread count
means other processes held the cores (a contended run); then ``steps_per_cpu_s`` and the CPU
profile of the 1-thread runs are the better guide to an idle machine.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from pathlib import Path
from typing import Any, Callable

from harness.hostinfo import host_facts

SECTIONS = ("env_step", "policy_inference", "rnd_rollout", "sil_store", "ppo_update", "sil_update")


class SectionTimer:
    """Exclusive wall-clock per named section, by wrapping callables on live objects.

    A timed call inside another (SIL's update inside ``train``) is charged to its own section
    and subtracted from the enclosing one.
    """

    def __init__(
        self, clock: Callable[[], float] = time.perf_counter, cpu_clock: Callable[[], float] = time.process_time
    ) -> None:
        self.clock, self.cpu_clock = clock, cpu_clock
        self.wall_s: dict[str, float] = {s: 0.0 for s in SECTIONS}
        self.cpu_s: dict[str, float] = {s: 0.0 for s in SECTIONS}
        self._stack: list[list[float]] = []  # [wall, cpu] spent in nested timed calls, per open call

    def wrap(self, obj: Any, attr: str, section: str) -> None:
        """Replace ``obj.attr`` (a bound method) by a timed version on the instance."""
        inner: Callable = getattr(obj, attr)

        @functools.wraps(inner)
        def timed(*args: Any, **kw: Any) -> Any:
            self._stack.append([0.0, 0.0])
            t0, c0 = self.clock(), self.cpu_clock()
            try:
                return inner(*args, **kw)
            finally:
                elapsed, cpu = self.clock() - t0, self.cpu_clock() - c0
                nested = self._stack.pop()
                self.wall_s[section] += elapsed - nested[0]
                self.cpu_s[section] += cpu - nested[1]
                if self._stack:
                    self._stack[-1][0] += elapsed
                    self._stack[-1][1] += cpu

        setattr(obj, attr, timed)

    def reset(self) -> None:
        self.wall_s = {s: 0.0 for s in SECTIONS}
        self.cpu_s = {s: 0.0 for s in SECTIONS}


def instrument(model: Any) -> SectionTimer:
    """Time the sections of a PPO / PPORNDSIL model (see the module docstring)."""
    from harness.algos import PPORNDSIL

    t = SectionTimer()
    t.wrap(model.env, "step", "env_step")
    t.wrap(model.policy, "predict_values", "policy_inference")
    t.wrap(model, "train", "ppo_update")
    if isinstance(model, PPORNDSIL):
        t.wrap(model.policy, "forward_rollout", "policy_inference")
        if model.policy.rnd is not None:
            t.wrap(model, "_add_intrinsic_rewards", "rnd_rollout")
        if model.sil_buffer is not None:
            t.wrap(model.sil_buffer, "add_rollout", "sil_store")
            t.wrap(model, "_train_sil", "sil_update")
    else:
        t.wrap(model.policy, "forward", "policy_inference")
    return t


@dataclasses.dataclass
class _Measured:
    """One measurement of :func:`bench_train`: a model, its torch thread count, its timer and its counters."""

    model: Any
    steps_per_iter: int
    torch_threads: int
    timer: SectionTimer | None
    steps: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    iter_cpu_s: list[float] = dataclasses.field(default_factory=list)

    def iterate(self) -> None:
        """One whole iteration (rollout + update) at this measurement's thread count, timed."""
        from harness.algos.ppo import set_compute_threads

        set_compute_threads(self.torch_threads)
        c0, t0 = time.process_time(), time.perf_counter()
        self.model.learn(total_timesteps=self.steps_per_iter, reset_num_timesteps=False)
        self.wall_s += time.perf_counter() - t0
        cpu = time.process_time() - c0
        self.cpu_s += cpu
        self.iter_cpu_s.append(cpu)
        self.steps += self.steps_per_iter

    def result(self) -> dict:
        """env-steps/s, CPU/wall and (with a timer) the section profile, as JSON-friendly numbers."""
        import numpy as np

        wall, cpu, done = self.wall_s, self.cpu_s, self.steps
        out: dict[str, Any] = {
            "steps_per_s": done / wall,
            "wall_s": wall,
            "steps": done,
            "iterations": len(self.iter_cpu_s),
            "cpu_per_wall": cpu / wall,
            "steps_per_cpu_s": done / cpu,
            "steps_per_cpu_s_median_iteration": self.steps_per_iter / float(np.median(self.iter_cpu_s)),
            "torch_threads": self.torch_threads,
        }
        if self.timer is not None:
            timer = self.timer
            prof = {k: v / wall for k, v in timer.wall_s.items()}
            prof["other"] = max(0.0, 1.0 - sum(prof.values()))
            out["profile_fraction"] = {k: round(v, 4) for k, v in prof.items()}
            out["profile_us_per_step"] = {k: round(1e6 * v * wall / done, 3) for k, v in prof.items()}
            cpu_prof = {k: 1e6 * v / done for k, v in timer.cpu_s.items()}
            cpu_prof["other"] = max(0.0, 1e6 * cpu / done - sum(cpu_prof.values()))
            out["profile_cpu_us_per_step"] = {k: round(v, 3) for k, v in cpu_prof.items()}
        return out


def _fill_sil_replay(model: Any) -> None:
    """Fill a trainer's SIL replay to capacity with its last rollout's transitions (no-op without SIL)."""
    replay = getattr(model, "sil_buffer", None)
    if replay is None:
        return
    buf = model.rollout_buffer
    obs = buf.observations.reshape(-1, *replay.obs_shape)
    actions = buf.actions.reshape(len(obs), -1)
    returns = buf.returns.reshape(-1)
    while replay.size < replay.capacity:
        n = min(len(obs), replay.capacity - replay.size)
        replay._insert(obs[:n], actions[:n], returns[:n])


def _round_robin(runs: dict[str, _Measured], seconds: float) -> dict[str, dict]:
    """Warm each run up (one ``learn``), then time one iteration of each in turn for ``seconds`` per run.

    Taking turns, every measurement sees the same share of whatever else the machine runs, so the
    ratios between them hold on a contended machine too (each gets at least one iteration).
    """
    from harness.algos.ppo import set_compute_threads

    for r in runs.values():
        set_compute_threads(r.torch_threads)
        r.model.learn(total_timesteps=r.steps_per_iter)  # warm-up: compilation, RND warm-up, first rollout
        _fill_sil_replay(r.model)
        if r.timer is not None:
            r.timer.reset()
    t0 = time.perf_counter()
    while True:
        for r in runs.values():
            r.iterate()
        if time.perf_counter() - t0 >= seconds * len(runs):
            break
    return {name: r.result() for name, r in runs.items()}


def bench_train(
    seconds: float = 10.0,
    plain_envs: int = 16,
    threads: tuple[int, ...] = (1, 2),
    config: str | os.PathLike | None = None,
    components: bool = False,
) -> dict:
    """The measurements of the module docstring as one JSON-friendly dict (steps/s, profiles, ratios)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from harness.algos import build_model
    from harness.algos.cost import step_arithmetic_of_env
    from harness.curriculum import StageSampler
    from harness.envs import UAVGoalEnv
    from harness.envs.goal_env import make_env_config
    from harness.envs.vec_env import UAVGoalVecEnv
    from harness.train import load_train_config

    cfg_path = Path(config) if config else Path(__file__).resolve().parent.parent / "curriculum" / "paper.toml"
    cfg = load_train_config(cfg_path)
    a = cfg.algo
    sampler = StageSampler(cfg.curriculum.stages[0], cfg.curriculum.candidates)
    env_cfg = make_env_config(cfg.env, max_episode_steps=cfg.curriculum.stages[0].max_episode_steps)
    default_threads = torch.get_num_threads()
    ppo_kwargs: dict[str, Any] = dict(
        n_steps=a.n_steps,
        batch_size=a.batch_size,
        n_epochs=a.n_epochs,
        gamma=a.gamma,
        gae_lambda=a.gae_lambda,
        clip_range=a.clip_range,
        ent_coef=a.ent_coef,
        vf_coef=a.vf_coef,
        max_grad_norm=a.max_grad_norm,
        learning_rate=a.learning_rate,
        seed=0,
        device="cpu",
    )
    from harness.algos.ppo import activation_class, set_compute_threads

    # the trainer's activation module (FastTanh / RationalTanh under fast_tanh / rational_tanh): the same
    # network, like with like
    policy_kwargs = {"net_arch": list(a.net_arch), "activation_fn": activation_class(a)}
    res: dict[str, Any] = {
        "config": str(cfg_path.name),
        "n_envs": cfg.n_envs,
        "n_steps": a.n_steps,
        "batch_size": a.batch_size,
        "n_epochs": a.n_epochs,
        "net_arch": list(a.net_arch),
        "rnd": a.rnd,
        "sil": a.sil,
        "config_torch_threads": a.torch_threads,
        "fast_categorical": a.fast_categorical,
        "fast_tanh": a.fast_tanh,
        "rational_tanh": a.rational_tanh,
        "inverse_cdf_sampling": a.inverse_cdf_sampling,
        **host_facts(),
        "seconds_per_measurement": seconds,
    }

    # 1. the first script: DummyVecEnv of single envs, torch's default threads, a 128-step rollout
    set_compute_threads(default_threads)
    plain = DummyVecEnv([lambda: UAVGoalEnv(mission=sampler, config=env_cfg) for _ in range(plain_envs)])
    ref = PPO(
        "MlpPolicy",
        plain,
        n_steps=128,
        batch_size=512,
        n_epochs=4,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": list(a.net_arch)},
    )
    runs = {"reference": _Measured(ref, 128 * plain_envs, default_threads, None)}
    steps_per_iter = a.n_steps * cfg.n_envs
    venvs = []
    for n in threads:
        set_compute_threads(n)
        venvs.append(UAVGoalVecEnv(cfg.n_envs, mission=sampler, config=env_cfg, seed=0))
        model = PPO("MlpPolicy", venvs[-1], policy_kwargs=policy_kwargs, **ppo_kwargs)
        runs[f"plain_ppo_t{n}"] = _Measured(model, steps_per_iter, n, instrument(model))
    for n in threads:
        venvs.append(UAVGoalVecEnv(cfg.n_envs, mission=sampler, config=env_cfg, seed=0))
        model = build_model(venvs[-1], dataclasses.replace(a, torch_threads=n), seed=0)
        runs[f"harness_t{n}"] = _Measured(model, steps_per_iter, n, instrument(model))
    top = max(threads)
    parts = {"off": (False, False), "rnd": (True, False), "sil": (False, True)}  # (rnd, sil)
    for part, (rnd, sil) in parts.items() if components else ():
        venvs.append(UAVGoalVecEnv(cfg.n_envs, mission=sampler, config=env_cfg, seed=0))
        model = build_model(venvs[-1], dataclasses.replace(a, torch_threads=top, rnd=rnd, sil=sil), seed=0)
        runs[f"harness_{part}_t{top}"] = _Measured(model, steps_per_iter, top, instrument(model))
    res.update(_round_robin(runs, seconds))
    arithmetic = step_arithmetic_of_env(a, venvs[0], cfg.n_envs)
    res["linear_macs_per_step"] = arithmetic.as_dict()
    if components:
        us = {name: 1e6 / res[name]["steps_per_s"] for name in runs}
        off = us[f"harness_off_t{top}"]
        res["component_threads"] = top
        res["component_us_per_step"] = {
            "implementation": off - us[f"plain_ppo_t{top}"],
            "rnd": us[f"harness_rnd_t{top}"] - off,
            "sil": us[f"harness_sil_t{top}"] - off,
            "rnd_and_sil": us[f"harness_t{top}"] - off,
            "plain_ppo": us[f"plain_ppo_t{top}"],
        }
        # time per multiply-accumulate of PPO's own work (the trainer with RND and SIL off) and of what the
        # method adds; with equal costs the trainer would run at ceiling_vs_plain_ppo of harness_off's speed
        res["component_ns_per_kmac"] = {
            "ppo": 1e6 * off / arithmetic.plain_ppo,
            "method": 1e6 * res["component_us_per_step"]["rnd_and_sil"] / arithmetic.method
            if arithmetic.method
            else None,
        }
        res["ceiling_at_ppo_cost_per_mac"] = arithmetic.ceiling_vs_plain_ppo * us[f"plain_ppo_t{top}"] / off
    res["reference"].update(n_envs=plain_envs, what="PPO('MlpPolicy', DummyVecEnv([UAVGoalEnv]*16))")
    for venv in venvs:
        venv.close()
    set_compute_threads(default_threads)
    best_plain = max(res[f"plain_ppo_t{n}"]["steps_per_s"] for n in threads)
    best_ours = max(res[f"harness_t{n}"]["steps_per_s"] for n in threads)
    res["best_plain_ppo_steps_per_s"] = best_plain
    res["best_harness_steps_per_s"] = best_ours
    res["harness_vs_best_plain_ppo"] = best_ours / best_plain
    res["harness_at_config_threads_vs_best_plain_ppo"] = (
        res[f"harness_t{a.torch_threads}"]["steps_per_s"] / best_plain if a.torch_threads in threads else None
    )
    res["speedup_vs_reference"] = best_ours / res["reference"]["steps_per_s"]
    # by CPU time: on a contended machine (cpu_per_wall well below the thread count) the fairer ratio
    best_plain_cpu = max(res[f"plain_ppo_t{n}"]["steps_per_cpu_s"] for n in threads)
    res["harness_vs_best_plain_ppo_per_cpu_s"] = (
        max(res[f"harness_t{n}"]["steps_per_cpu_s"] for n in threads) / best_plain_cpu
    )
    # flat keys kept from the first version of this benchmark
    res["plain_sb3_ppo_dummyvecenv_steps_per_s"] = res["reference"]["steps_per_s"]
    res["harness_ppo_rnd_sil_steps_per_s"] = (
        res[f"harness_t{a.torch_threads}"]["steps_per_s"] if a.torch_threads in threads else best_ours
    )
    return res


def format_bench_train(res: dict) -> str:
    """A text table of :func:`bench_train`'s result: steps/s, CPU/wall and the profile per measurement."""
    names = [k for k in res if isinstance(res[k], dict) and "steps_per_s" in res[k]]
    cols = ["steps/s", "cpu/wall", *SECTIONS, "other"]
    lines = [f"{'':<16}" + "".join(f"{c:>17}" for c in cols), f"{'':<16}{'':>34}" + "  share of wall-clock ->"]
    for n in names:
        r = res[n]
        prof = r.get("profile_fraction", {})
        cells = [f"{r['steps_per_s']:>17,.0f}", f"{r['cpu_per_wall']:>17.2f}"]
        cells += [f"{100 * prof[c]:>16.1f}%" if c in prof else f"{'-':>17}" for c in cols[2:]]
        lines.append(f"{n:<16}" + "".join(cells))
    if "component_us_per_step" in res:
        parts = ", ".join(f"{k} {v:+.2f}" for k, v in res["component_us_per_step"].items() if k != "plain_ppo")
        lines.append(
            f"us per env step at {res['component_threads']} threads against plain PPO's "
            f"{res['component_us_per_step']['plain_ppo']:.2f}: {parts}"
        )
    if "linear_macs_per_step" in res:
        macs = res["linear_macs_per_step"]
        line = (
            f"linear-layer MACs per env step: plain PPO {macs['plain_ppo']:,.0f}, RND and SIL add "
            f"{macs['method']:,.0f}: ceiling {macs['ceiling_vs_plain_ppo']:.3f} of plain PPO at equal cost per MAC"
        )
        if "component_ns_per_kmac" in res and res["component_ns_per_kmac"]["method"] is not None:
            ns = res["component_ns_per_kmac"]
            line += (
                f"; measured {ns['ppo']:.0f} ns per 1,000 MACs of PPO's work, {ns['method']:.0f} of the method's "
                f"(at PPO's cost: {res['ceiling_at_ppo_cost_per_mac']:.3f})"
            )
        lines.append(line)
    lines.append(
        f"trainer / best plain PPO on the same env: {res['harness_vs_best_plain_ppo']:.3f}; "
        f"trainer / first-script reference: {res['speedup_vs_reference']:.2f}x"
    )
    return "\n".join(lines)


def bench_learn_curriculum(
    config: str | Path, seed: int = 0, run_dir: str | Path | None = None, budget: str = "paper"
) -> dict:
    """Train ``config`` to the end of its curriculum; wall-clock and steps to each stage promotion and to the end.

    ``bench learn --config CONFIG``. The run is an ordinary run folder (``run_dir``, or a temporary
    one that is deleted). A promotion is recorded at the episode that ends a stage: its
    ``timesteps``, ``train_wall_s`` (the trainer's clock), ``wall_s`` (since this call began,
    set-up and checkpoints included), episodes so far, the stage's recent success rate, and
    whether the success gate (``success_threshold`` over ``success_window`` episodes) was met or
    the stage's episode budget ran out first. ``reached`` is True when the last stage ended at its
    success gate: the curriculum's acceptance level; ``wall_to_end_s`` / ``timesteps_to_end`` are
    the last promotion's. ``cpu_s`` / ``cpu_per_wall`` (process CPU time) tell a contended run
    (well below ``torch_threads``) from an idle one.
    """
    import tempfile

    import torch

    from harness.train import Trainer, load_train_config

    cfg = load_train_config(config, seed=seed, budget=budget)
    cur = cfg.curriculum
    promotions: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        c0, t0 = time.process_time(), time.perf_counter()
        t = Trainer.create(cfg, run_dir if run_dir is not None else Path(tmp) / "run", progress=False)
        st = t.state
        advance = st.advance

        def recorded_advance() -> None:
            """Note the promotion (the callback calls this right after the stage's last counted episode)."""
            stage = st.stage
            threshold = stage.success_threshold or cur.success_threshold
            rate = st.recent_success_rate()
            promotions.append(
                {
                    "stage": stage.name,
                    "stage_index": st.stage_index,
                    "timesteps": t.timesteps,
                    "train_wall_s": round(t.wall_s, 3),
                    "wall_s": round(time.perf_counter() - t0, 3),
                    "episodes": st.total_episodes,
                    "episodes_in_stage": st.episodes_in_stage,
                    "recent_success_rate": rate,
                    "success_gate_met": cur.promotion == "success"
                    and len(st.recent) >= cur.success_window
                    and rate >= threshold,
                    "budget_spent": st.episodes_in_stage >= stage.episodes,
                }
            )
            advance()

        st.advance = recorded_advance  # type: ignore[method-assign]  # instance-level wrap, as SectionTimer
        t.run()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    last = promotions[-1] if promotions else None
    return {
        "config": str(config),
        "config_name": cfg.name,
        "seed": cfg.seed,
        "budget": cfg.budget,
        "n_envs": cfg.n_envs,
        "torch_threads": cfg.algo.torch_threads,
        "torch_threads_used": torch.get_num_threads(),
        **host_facts(),
        "promotion": cur.promotion,
        "success_threshold": cur.success_threshold,
        "success_window_episodes": cur.success_window,
        "stages": [
            {
                "name": s.name,
                "episodes_budget": s.episodes,
                "success_threshold": s.success_threshold or cur.success_threshold,
            }
            for s in cur.stages
        ],
        "promotions": promotions,
        "reached": bool(last is not None and last["stage_index"] == len(cur.stages) - 1 and last["success_gate_met"]),
        "wall_to_end_s": last["wall_s"] if last else None,
        "train_wall_to_end_s": last["train_wall_s"] if last else None,
        "timesteps_to_end": last["timesteps"] if last else None,
        "wall_s": wall,
        "cpu_s": cpu,
        "cpu_per_wall": cpu / wall,
        "timesteps": t.timesteps,
        "episodes": st.total_episodes,
        "steps_per_s": t.timesteps / wall,
        "run_dir": str(run_dir) if run_dir is not None else None,
    }


def bench_learn(threshold: float = 0.95, window: int = 1000, seed: int = 0, run_dir: str | None = None) -> dict:
    """Wall-clock for stage 1 to reach ``threshold`` success over the last ``window`` episodes (``bench learn``).

    Trains the paper config's stage 1 (``curriculum/baseline.toml``) with promotion by
    success rate, so the run stops as soon as the target is met (or at the stage-1 budget).
    """
    import tempfile

    from harness.config import data_dir
    from harness.train import Trainer, load_train_config

    cfg = load_train_config(data_dir("curriculum") / "baseline.toml", seed=seed, budget="paper")
    cfg = dataclasses.replace(
        cfg,
        curriculum=dataclasses.replace(
            cfg.curriculum, promotion="success", success_threshold=threshold, success_window=window
        ),
    )
    with tempfile.TemporaryDirectory() as tmp:
        t = Trainer.create(cfg, run_dir or Path(tmp) / "run", progress=False)
        t0 = time.perf_counter()
        t.run()
        wall = time.perf_counter() - t0
        reached = t.state.total_episodes < cfg.curriculum.stages[0].episodes
        return {
            "stage": "stage1",
            "success_threshold": threshold,
            "success_window_episodes": window,
            "reached": reached,
            "wall_s": wall,
            "timesteps": t.timesteps,
            "episodes": t.state.total_episodes,
            "steps_per_s": t.timesteps / wall,
            "n_envs": cfg.n_envs,
            "seed": seed,
            **host_facts(),
        }
