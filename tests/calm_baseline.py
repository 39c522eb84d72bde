"""A fixed, seeded calm-air trajectory of the point-mass backend and the env's command path.

``tests/test_disturbance.py::test_calm_air_default_is_bit_identical`` compares a fresh run with
``tests/fixtures/pointmass_calm_baseline.npz``, recorded before wind, turbulence and the lagged
twin were added (``python -m tests.calm_baseline`` rewrites it; only do that on purpose).

The actions are seeded random choices per channel, nudged to keep the flight inside the
envelope (flight path within +-6 deg, bank within +-45 deg), independent of the observation, so
the recorded states depend only on the dynamics and the held-command logic, and no aircraft
meets a ground/envelope/fuel limit (whose handling other changes may legitimately refine).
Two batch sizes cover the serial (n = 6) and the parallel (n = 600) numba kernels.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from harness.dynamics.base import STATE_FIELDS
from harness.envs.config import EnvConfig
from harness.envs.core import GoalCore
from harness.envs.missions import Mission

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "pointmass_calm_baseline.npz"
FIELDS = STATE_FIELDS  # the backend interface's state fields, in its order


def calm_trajectory(n: int, steps: int, seed: int = 1234, config: EnvConfig | None = None) -> np.ndarray:
    """(steps, len(FIELDS), n) backend states of ``n`` aircraft flown by seeded random actions."""
    core = GoalCore(config or EnvConfig(), n=n)
    rng = np.random.default_rng(seed)
    missions = [Mission(((150_000.0, 10_000.0 * (i % 5 - 2), 6_000.0),)) for i in range(n)]
    core.reset_indices(np.arange(n), missions)
    out = np.zeros((steps, len(FIELDS), n))
    b = core.backend
    for k in range(steps):
        act3 = rng.choice(3, size=(n, 3), p=(0.25, 0.5, 0.25)).astype(np.int64)
        gam, bank = b.get("flight_path_rad"), core.cmd_b
        act3[gam < -0.1, 2] = 2
        act3[gam > 0.1, 2] = 0
        act3[bank > 0.8, 1] = 0
        act3[bank < -0.8, 1] = 2
        core.step(act3)
        for j, f in enumerate(FIELDS):
            out[k, j] = core.backend.get(f)
    core.backend.close()
    return out


def digest(arr: np.ndarray) -> str:
    """SHA-256 of the array's float64 bytes (bitwise identity)."""
    return hashlib.sha256(np.ascontiguousarray(arr, dtype=np.float64).tobytes()).hexdigest()


def main() -> None:
    small = calm_trajectory(6, 300)
    big = calm_trajectory(600, 60)
    np.savez_compressed(FIXTURE, small=small, small_sha256=digest(small), big_sha256=digest(big), big_last=big[-1])
    print(f"wrote {FIXTURE}: small {digest(small)[:12]}, big {digest(big)[:12]}")


if __name__ == "__main__":
    main()
