"""The discrete action layout (paper 3.4), written once: 27 actions = 3 thrust x 3 bank x 3 load factor.

Each held command (thrust, bank, load factor) moves one increment per agent step:
choice 0 decreases it, 1 holds it, 2 increases it. The ``Discrete(27)`` index is

    a = 9 * thrust + 3 * bank + load_factor,    each choice in {0, 1, 2},

so ``a = 13`` holds all three commands. ``MultiDiscrete([3, 3, 3])`` mode passes the three
choices directly. The env (:mod:`harness.envs.core`), the VecEnv, the scripted pilot and
the evaluation all encode and decode through this module; nothing else spells out 9/3/1.
"""

from __future__ import annotations

import numpy as np

#: Choices per command and their meaning.
N_CHOICES = 3
DOWN, HOLD, UP = 0, 1, 2
#: Commands per action, in index order: thrust, bank, load factor.
COMMANDS = ("thrust", "bank", "load_factor")
#: Size of the discrete action space.
N_ACTIONS = N_CHOICES ** len(COMMANDS)
#: Place value of each command's choice in the action index (9, 3, 1).
PLACE_VALUES = np.array([N_CHOICES**2, N_CHOICES, 1], np.int64)
#: The action that holds every command.
HOLD_ALL = int(HOLD * PLACE_VALUES.sum())


def decode_action(a: int) -> tuple[int, int, int]:
    """Discrete action index -> (thrust, bank, load-factor) choices, each 0 down / 1 hold / 2 up."""
    a = int(a)
    return a // 9, (a // 3) % 3, a % 3


def encode_action(thrust, bank, load_factor):
    """Inverse of :func:`decode_action`; works elementwise on integer arrays too."""
    return 9 * thrust + 3 * bank + load_factor


def decode_actions(actions: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(n,) action indices -> (n, 3) int64 choices (thrust, bank, load factor), written into ``out`` if given.

    Indices are not range-checked here (the env checks them against :data:`N_ACTIONS`).
    """
    a = np.asarray(actions).reshape(-1)
    if out is None:
        out = np.empty((a.shape[0], len(COMMANDS)), np.int64)
    np.floor_divide(a[:, None], PLACE_VALUES, out=out)
    np.remainder(out, N_CHOICES, out=out)
    return out
