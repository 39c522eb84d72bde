"""Throughput of the JSBSim backend (``uav-harness bench env --dynamics jsbsim [--json]``).

One call measures, for the same simulated time and the same command pattern (level
flight at 5 km / 250 m/s with a slow +-30 deg bank weave):

* ``agent_steps_per_s_single``: one aircraft, in-process backend (120 ``run()`` calls,
  autopilot, state read-out per agent step);
* ``raw_agent_steps_per_s``: a plain ``FGFDMExec`` of the stock ``f16`` calling ``run()``
  120 times per "step", no autopilot and no property I/O (the floor);
* ``overhead_fraction`` = single-aircraft time / raw time - 1 (target <= 0.25), from wall
  clock, and ``overhead_fraction_cpu`` the same from process CPU time;
* ``agent_steps_per_s_batched``: aircraft-steps/s of ``n_workers`` worker processes
  flying ``n_aircraft_batched = 2 n_workers`` aircraft, and ``scaling_vs_single`` its
  ratio to the single in-process figure (2.0 would be perfect on 2 free cores);
* ``ipc_round_trip_ms``: one pooled step of 2 workers x 1 aircraft x 1 JSBSim frame
  (pipe round trip + scheduling; the fixed cost a worker adds per agent step);
* ``reset_reuse_ms`` / ``reset_fresh_ms``: re-initialising an FGFDMExec (ic/ + trim)
  versus building a new one and trimming it;
* ``missions_per_min``: evaluation throughput, whole test missions per minute of wall clock
  when ``missions_workers`` JSBSim worker processes fly the scripted pilot on every case of
  scenario 1 and 2 (``missions_trials`` trials each, all in one batch, through
  :func:`harness.evaluate.evaluate`: the path ``evaluate``/``compare``/``reproduce`` take),
  with ``missions_agent_steps_per_s`` the aircraft-steps behind it and ``missions_per_cpu_min``
  the same per minute of CPU time of the main process and the workers together, which a shared
  machine's load does not change (:func:`bench_missions`).

Each rate is the fastest chunk of ``chunk`` agent steps over ``repeats`` x ``seconds_sim``
(single and raw interleaved): on a shared machine that is the closest estimate of the
undisturbed speed.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

from harness.config import load_aircraft
from harness.hostinfo import host_facts
from harness.units import M_TO_FT, MPS_TO_FPS


def _init(n: int) -> dict[str, np.ndarray]:
    vals = dict(
        north_m=0.0,
        east_m=0.0,
        altitude_m=5_000.0,
        airspeed_mps=250.0,
        heading_rad=0.0,
        flight_path_rad=0.0,
        fuel_kg=1_500.0,
    )
    return {k: np.full(n, v) for k, v in vals.items()}


def _fly(be, steps: int, chunk: int) -> list[tuple[float, float]]:
    """(wall, process CPU) seconds of each ``chunk`` agent steps of the bank weave."""
    be.reset(np.arange(be.n), _init(be.n))
    thrust = be.get("thrust_n").copy() * 1.1
    out = []
    for c in range(0, steps, chunk):
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(c, c + chunk):
            phi = math.radians(30.0 * math.sin(2 * math.pi * k / 40.0))
            codes = be.step(thrust, np.full(be.n, phi), np.full(be.n, 1.0 / math.cos(phi)))
            if codes.any():
                bad = np.flatnonzero(codes)
                be.reset(bad, {f: v[: len(bad)] for f, v in _init(be.n).items()})
        out.append((time.perf_counter() - t0, time.process_time() - c0))
    return out


def _raw(steps: int, chunk: int, frames_per_step: int) -> list[tuple[float, float]]:
    """(wall, process CPU) seconds of each ``chunk * frames_per_step`` run() calls of the stock f16."""
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    from harness.dynamics.jsbsim_backend import _silence_jsbsim

    _silence_jsbsim(False)
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("f16")
    fdm.disable_output()
    fdm["ic/h-sl-ft"] = 5_000.0 * M_TO_FT
    fdm["ic/vt-fps"] = 250.0 * MPS_TO_FPS
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["gear/gear-cmd-norm"] = 0.0
    fdm["gear/gear-pos-norm"] = 0.0
    fdm["simulation/do_simple_trim"] = 1
    run = fdm.run
    out = []
    for _ in range(0, steps, chunk):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(chunk * frames_per_step):
            run()
        out.append((time.perf_counter() - t0, time.process_time() - c0))
    return out


def _reset_ms(be, reps: int = 10) -> float:
    be.reset(np.array([0]), _init(1))
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        be.reset(np.array([0]), _init(1))
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def bench_missions(
    aircraft: str = "f16", n_workers: int = 2, trials: int = 2, scenarios: tuple[str, ...] = ("scenario1", "scenario2")
) -> dict[str, Any]:
    """Whole JSBSim test missions per minute: the scripted pilot on ``scenarios`` (``trials`` each, scaled to
    ``aircraft``) flown by :func:`harness.evaluate.evaluate` over ``n_workers`` worker processes."""
    from harness.envs.goal_env import make_env_config
    from harness.evaluate import evaluate
    from harness.missionscale import scale_cases, scale_env_config
    from harness.policies import make_policy
    from harness.scenarios import load_scenarios, select_cases

    cfg = scale_env_config(
        make_env_config(
            dynamics="jsbsim", aircraft=aircraft, max_episode_steps=2000, backend_options={"n_workers": n_workers}
        )
    )
    cases = scale_cases(select_cases(load_scenarios(), list(scenarios)), aircraft)
    import resource

    kids0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0, c0 = time.perf_counter(), time.process_time()
    trials_df, _, _ = evaluate(make_policy("scripted"), cases, trials, cfg, record_trajectories=False)
    wall = time.perf_counter() - t0
    kids1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the workers, joined when the backend closed
    workers_cpu = (kids1.ru_utime + kids1.ru_stime) - (kids0.ru_utime + kids0.ru_stime)
    main_cpu = time.process_time() - c0
    n = len(trials_df)
    return {
        "missions_aircraft": aircraft,
        "missions_workers": n_workers,
        "missions_flown": n,
        "missions_trials": trials,
        "missions_success_rate": float(trials_df["success"].mean()),
        "missions_wall_s": wall,
        "missions_main_cpu_s": main_cpu,
        "missions_workers_cpu_s": workers_cpu,
        "missions_per_min": 60.0 * n / wall,
        # load-independent: missions per minute of CPU (main + workers); 2 free cores give up to ~2x per wall minute
        "missions_per_cpu_min": 60.0 * n / max(main_cpu + workers_cpu, 1e-9),
        "missions_agent_steps_per_s": float(trials_df["time_s"].sum()) / cfg.agent_dt_s / wall,
    }


def bench_jsbsim(
    seconds_sim: float = 200.0,
    n_workers: int = 2,
    repeats: int = 3,
    chunk: int = 5,
    aircraft: str = "f16",
    missions_trials: int = 2,
) -> dict[str, Any]:
    """Measure the JSBSim backend; returns a flat dict of named figures and the input sizes.

    ``seconds_sim`` simulated seconds (= agent steps of 1 s) per repeat, timed in chunks of
    ``chunk`` steps; every rate is from the fastest chunk. ``missions_trials`` > 0 adds the
    mission throughput of :func:`bench_missions` with ``n_workers`` workers.
    """
    import jsbsim

    from harness.dynamics.jsbsim_backend import JSBSimBackend

    ac = load_aircraft(aircraft)
    steps = max(int(seconds_sim), chunk)
    single = JSBSimBackend(ac, n=1)
    fps = single.frames_per_step
    singles: list[tuple[float, float]] = []
    raws: list[tuple[float, float]] = []
    for _ in range(repeats):  # interleaved, so load changes on a shared machine hit both alike
        singles += _fly(single, steps, chunk)
        raws += _raw(steps, chunk, fps)
    t_single, c_single = min(w for w, _ in singles) / chunk, min(c for _, c in singles) / chunk
    t_raw, c_raw = min(w for w, _ in raws) / chunk, min(c for _, c in raws) / chunk
    reset_reuse_ms = _reset_ms(single)
    single.close()
    fresh = JSBSimBackend(ac, n=1, reuse_exec=False)
    reset_fresh_ms = _reset_ms(fresh)
    fresh.close()

    n_batched = 2 * n_workers
    t0 = time.perf_counter()
    pool = JSBSimBackend(ac, n=n_batched, n_workers=n_workers)
    startup_s = time.perf_counter() - t0
    try:
        t_pool = min(w for _ in range(repeats) for w, _ in _fly(pool, steps, chunk)) / chunk
    finally:
        pool.close()
    # round-trip cost of the pipes: 2 workers x 1 aircraft, one JSBSim frame per step
    tiny = JSBSimBackend(ac, n=2, n_workers=2, agent_dt_s=single.params.dt_s)
    try:
        t_tiny = min(w for w, _ in _fly(tiny, 200, 1))
    finally:
        tiny.close()
    single_rate = 1.0 / t_single
    batched_rate = n_batched / t_pool
    return {
        "jsbsim_version": jsbsim.__version__,
        "seconds_sim": float(steps),
        "repeats": repeats,
        "chunk_steps": chunk,
        "jsbsim_dt_s": single.params.dt_s,
        "n_aircraft_single": 1,
        "agent_steps_per_s_single": single_rate,
        "raw_run_calls_per_s": fps / t_raw,
        "raw_agent_steps_per_s": 1.0 / t_raw,
        "overhead_fraction": t_single / t_raw - 1.0,
        "overhead_fraction_cpu": c_single / c_raw - 1.0,
        "n_workers": n_workers,
        "n_aircraft_batched": n_batched,
        "agent_steps_per_s_batched": batched_rate,
        "scaling_vs_single": batched_rate / single_rate,
        "worker_startup_s": startup_s,
        "ipc_round_trip_ms": 1e3 * t_tiny,
        "reset_reuse_ms": reset_reuse_ms,
        "reset_fresh_ms": reset_fresh_ms,
        **host_facts(),
        "load_average_1min": os.getloadavg()[0],
        **(bench_missions(aircraft, n_workers, missions_trials) if missions_trials > 0 else {}),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(bench_jsbsim(), indent=2))
