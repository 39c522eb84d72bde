"""The wind, turbulence and twin flags of the commands that fly one disturbance (``evaluate``, ``fly``).

One definition of the flags, their defaults and their checks, so the commands agree: calm air by
default (the paper's setting), a wind from the west (270 deg) when only a speed is given, and the
paper's point-mass twin. ``robustness`` sweeps series of winds and levels with flags of its own
(and this ``--twin``).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from harness.commands.argtypes import number
from harness.config import from_mapping

if TYPE_CHECKING:
    from harness.disturbance import Disturbance


def add_disturbance_arguments(p: Any, turbulence_seed: str = "trial t's gusts come from its seed") -> None:
    """``--wind-mps --wind-from-deg --wind-shear-mps-per-km --turbulence --twin`` on a parser or argument group.

    :param turbulence_seed: how the command seeds the gusts, for ``--turbulence``'s help.
    """
    from harness.disturbance import TURBULENCE_LEVELS

    p.add_argument(
        "--wind-mps",
        type=number("the wind speed in m/s (0..100)"),
        default=0.0,
        help="steady wind speed, m/s (default 0: calm air)",
    )
    p.add_argument(
        "--wind-from-deg",
        type=number("the wind direction in degrees (-360..360)"),
        default=270.0,
        help="direction the wind blows from, degrees clockwise from north (default 270: from the west)",
    )
    p.add_argument(
        "--wind-shear-mps-per-km",
        type=number("the wind shear in m/s per km (-50..50)"),
        default=0.0,
        help="wind speed change per km above 5 km altitude (default 0)",
    )
    p.add_argument(
        "--turbulence",
        choices=TURBULENCE_LEVELS,
        default="none",
        help=f"MIL-F-8785C Dryden turbulence level ({turbulence_seed})",
    )
    add_twin_argument(p)


def add_twin_argument(p: Any) -> None:
    """``--twin paper|lagged``: the point-mass twin (``robustness`` takes it beside its own wind series)."""
    p.add_argument(
        "--twin",
        choices=("paper", "lagged"),
        default="paper",
        help="point-mass twin: paper (instant bank/n) or lagged (the fitted [pointmass.twin])",
    )


def disturbance_from_args(args: argparse.Namespace, seed: int = 0) -> Disturbance:
    """The :class:`~harness.disturbance.Disturbance` of the flags (validated, one-line errors).

    :param seed: the seed of its turbulence streams (``fly``: ``--seed``; evaluate seeds each trial).
    """
    from harness.disturbance import Disturbance

    return from_mapping(
        Disturbance,
        {
            "wind_mps": args.wind_mps,
            "wind_from_deg": args.wind_from_deg,
            "shear_mps_per_km": args.wind_shear_mps_per_km,
            "turbulence": args.turbulence,
            "seed": seed,
        },
        where="disturbance",
    )
