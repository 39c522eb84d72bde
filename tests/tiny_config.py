"""A tiny training config for tests: small networks, one torch thread, two short curriculum stages.

It extends ``curriculum/paper.toml`` (so every other key is the paper's) and trains in seconds;
``tests/test_train.py``, ``tests/test_sweep.py`` and ``tests/test_bench_train.py`` write it
with :func:`write_tiny_config`.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from harness.config import REPO_ROOT

PAPER = REPO_ROOT / "curriculum" / "paper.toml"

ALGO = """[algo]
n_steps = {n_steps}
batch_size = 128
n_epochs = 1
net_arch = [16, 16]
rnd_net_arch = [16]
rnd_output_dim = 8
rnd_obs_warmup_steps = 2
sil_batch_size = 32
sil_updates_per_iteration = 2
sil_min_buffer_size = 16
torch_threads = 1
"""

STAGES = """[[curriculum.stages]]
name = "stage1"
episodes = {e1}
n_goals = 1
max_episode_steps = 60
[[curriculum.stages]]
name = "stage2_step1"
episodes = {e2}
n_goals = 2
max_episode_steps = 80
"""


def write_tiny_config(
    folder: Path,
    *,
    relative_extends: bool = False,
    n_envs: int = 8,
    n_steps: int = 32,
    episodes: tuple[int, int] | None = (16, 8),
    **top_level: float,
) -> Path:
    """Write ``folder/tiny.toml`` and return its path.

    * ``relative_extends``: copy ``paper.toml`` beside it and extend it by that relative name (as a
      user's own config does); otherwise extend the repository's file by its absolute path;
    * ``episodes``: the episode counts of the two stages (1 goal, 60 steps; 2 goals, 80 steps);
      None keeps the paper's curriculum;
    * ``top_level``: further top-level keys, e.g. ``checkpoint_interval_s=0.2``.
    """
    if relative_extends:
        shutil.copy(PAPER, folder / "paper.toml")
    extends = "paper.toml" if relative_extends else PAPER.as_posix()
    text = f'extends = "{extends}"\nname = "tiny"\nn_envs = {n_envs}\n'
    text += "".join(f"{key} = {value}\n" for key, value in top_level.items())
    text += ALGO.format(n_steps=n_steps)
    if episodes is not None:
        text += STAGES.format(e1=episodes[0], e2=episodes[1])
    path = folder / "tiny.toml"
    path.write_text(text)
    return path
