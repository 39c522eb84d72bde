"""How an episode ended: the one termination-reason enum and the one success rule of the project.

Every layer speaks these names: the dynamics backends flag ``ground`` (both the point
mass and JSBSim, at altitude below 0 m), the env kernel ends episodes with them, the
evaluation writes them to ``termination_reason`` and the report groups failures by them.
The module imports only the standard library and numpy, so the report layer can use it
without pulling in simulation code.

=================  ====  =======================================================
label              code  the episode ended because ...
=================  ====  =======================================================
``success``        1     the final goal was reached (terminated); the *mission*
                         succeeded only if every subgoal was reached too
                         (:func:`mission_success`)
``ground``         2     the aircraft hit the ground, altitude < 0 m (terminated)
``out_of_bounds``  3     it left the world box anywhere else (terminated)
``fuel``           4     the fuel ran out during this step (terminated)
``time_limit``     5     ``max_episode_steps`` was reached (truncated, never
                         terminated)
``diverged``       6     the backend left its flight envelope or failed, or (training
                         with ``airspeed_margin_mps`` / ``flight_path_margin_deg``) the
                         airspeed fell below the raised floor or the flight path rose
                         above the lowered ceiling; ``termination_detail`` names which
                         limit (terminated)
``missed_subgoal`` 7     a subgoal was flown past (the give-up rule) in an env with
                         ``end_on_missed_subgoal`` (training only; terminated)
=================  ====  =======================================================

Code 0 (``running``, label ``""``) marks an episode that has not ended. The codes are
stored as int8 in the env and compiled into its numba kernel as the module-level
constants below: never renumber them (numba caches compiled kernels across runs).
"""

from __future__ import annotations

import enum
from typing import Any, Iterable

import numpy as np


class Reason(enum.IntEnum):
    """Termination reason of an episode (see the module docstring for the table)."""

    RUNNING = 0
    SUCCESS = 1
    GROUND = 2
    OUT_OF_BOUNDS = 3
    FUEL = 4
    TIME_LIMIT = 5
    DIVERGED = 6
    MISSED_SUBGOAL = 7

    @property
    def label(self) -> str:
        """The name written to tables and infos (``""`` while the episode runs)."""
        return "" if self is Reason.RUNNING else self.name.lower()


# Plain ints for numba kernels (numba freezes module-level ints at compile time).
RUNNING = int(Reason.RUNNING)
SUCCESS = int(Reason.SUCCESS)
GROUND = int(Reason.GROUND)
OUT_OF_BOUNDS = int(Reason.OUT_OF_BOUNDS)
FUEL = int(Reason.FUEL)
TIME_LIMIT = int(Reason.TIME_LIMIT)
DIVERGED = int(Reason.DIVERGED)
MISSED_SUBGOAL = int(Reason.MISSED_SUBGOAL)

#: code -> label, for every code (``""`` for a running episode).
LABELS: dict[int, str] = {int(r): r.label for r in Reason}
#: The labels an ended episode can carry, in code order.
ENDED_LABELS: tuple[str, ...] = tuple(r.label for r in Reason if r is not Reason.RUNNING)

#: How a report names a failed trial that ended ``success``: final goal reached after a skipped subgoal.
SUBGOAL_MISSED = "final goal, subgoal missed"


def failure_reasons_of(termination_reasons: "Any") -> "Any":
    """The reasons of *failed* trials as a report names them (a pandas Series in, one out).

    A failed trial that ended ``success`` reached the final goal after skipping a subgoal:
    it reads :data:`SUBGOAL_MISSED`; every other label is kept.
    """
    return termination_reasons.where(termination_reasons != Reason.SUCCESS.label, SUBGOAL_MISSED)


#: Labels written before the reasons were unified (result folders made by older versions).
_LEGACY: dict[str, str] = {"goal_reached": "success", "fuel_empty": "fuel", "diverged_ground": "ground"}


def mission_success(reached: Iterable[bool] | np.ndarray) -> bool:
    """The paper's success rule (6.2) on one episode's per-goal reached flags (subgoals..., final).

    Goals can only be reached in order (the env activates them one at a time), so the
    mission succeeded iff every flag is set: a skipped subgoal, or a final goal reached
    after skipping one, is a failure. The one place this rule lives: the env's
    ``is_success``, evaluation's ``success`` and training's ``episodes.csv`` all call it.
    """
    flags = np.asarray(reached, dtype=bool)
    return bool(flags.size > 0 and flags.all())


def normalize_label(label: str) -> str:
    """Map a reason label of any version to the current one (``goal_reached`` -> ``success``, ...).

    ``diverged_<limit>`` labels of older versions become ``diverged`` (their ground case
    ``ground``); current labels pass through unchanged; unknown labels are returned as
    they are, so a report shows what the producer wrote.
    """
    if label in _LEGACY:
        return _LEGACY[label]
    if label.startswith("diverged_"):
        return "diverged"
    return label
