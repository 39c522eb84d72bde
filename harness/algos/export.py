"""Ship a trained policy: a small file that plain stable-baselines3 can load.

:func:`export_policy` writes only the actor-critic weights (no RND networks, no intrinsic
value head, no optimiser state, no SIL replay) as a plain SB3
``ActorCriticPolicy`` file (``torch.save`` of its state dict and constructor arguments).
Any SB3 user loads it without this package::

    from stable_baselines3.common.policies import ActorCriticPolicy
    policy = ActorCriticPolicy.load("policy.pt")
    action, _ = policy.predict(obs, deterministic=True)

:func:`load_policy` reads either such a file or a full training checkpoint (an SB3
``.zip`` from ``PPORNDSIL.save`` or ``PPO.save``) and returns an object with SB3's
``predict(obs, deterministic=...)``. Both leave the global random states untouched. The
files are pickles: load only files you trust.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import random
import zipfile
from typing import Iterator

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from harness.algos.numerics import FastTanh, RationalTanh
from harness.atomic import atomic_path

#: Constructor arguments only ActorCriticRNDPolicy knows; dropped when exporting.
_HARNESS_KWARGS = (
    "rnd_net_arch",
    "rnd_output_dim",
    "rnd_learning_rate",
    "rnd_obs_clip",
    "fast_categorical",
    "inverse_cdf_sampling",
)


@contextlib.contextmanager
def preserved_global_rng() -> Iterator[None]:
    """Restore Python's, numpy's and torch's (CPU) global random states on exit."""
    py_state, np_state = random.getstate(), np.random.get_state()
    with th.random.fork_rng(devices=[]):
        yield
    random.setstate(py_state)
    np.random.set_state(np_state)


def export_policy(model: BaseAlgorithm | ActorCriticPolicy, path: str | os.PathLike) -> pathlib.Path:
    """Atomically write ``model``'s actor-critic as a plain SB3 ``ActorCriticPolicy`` file; return the path."""
    policy = model.policy if isinstance(model, BaseAlgorithm) else model
    kwargs = {k: v for k, v in policy._get_constructor_parameters().items() if k not in _HARNESS_KWARGS}
    # the same function: torch's form keeps the file plain SB3
    if kwargs.get("activation_fn") in (FastTanh, RationalTanh):
        kwargs["activation_fn"] = nn.Tanh
    state = {k: v for k, v in policy.state_dict().items() if not k.startswith(("rnd.", "value_net_int."))}
    with preserved_global_rng():
        plain = ActorCriticPolicy(**kwargs)
    plain.load_state_dict(state)  # strict: every actor-critic weight must be there
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        plain.save(str(tmp))
    return path


def _is_sb3_checkpoint(path: pathlib.Path) -> bool:
    """SB3 algorithm zips hold ``data`` and ``policy.pth`` (torch.save files are zips too, without them)."""
    if not zipfile.is_zipfile(path):
        return False
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
    return {"data", "policy.pth"} <= names


def load_policy(path: str | os.PathLike, device: th.device | str = "cpu") -> ActorCriticPolicy:
    """Policy (in eval mode) from an :func:`export_policy` file or a full SB3/PPORNDSIL checkpoint zip."""
    path = pathlib.Path(path)
    if not path.exists() and pathlib.Path(f"{path}.zip").exists():
        path = pathlib.Path(f"{path}.zip")
    if not path.is_file():
        raise FileNotFoundError(
            f"policy file {str(path)!r} does not exist; pass an exported policy or a checkpoint .zip"
        )
    with preserved_global_rng():
        if _is_sb3_checkpoint(path):
            policy = PPO.load(path, device=device).policy  # PPO.load reseeds the global RNGs: hence the guard
        else:
            policy = ActorCriticPolicy.load(str(path), device=device)
    policy.set_training_mode(False)
    return policy
