"""Export trajectories to Tacview's ACMI 2.1 text format (``.acmi``) for 3D replay.

The file starts with the two mandatory header lines ``FileType=text/acmi/tacview`` and
``FileVersion=2.1``, then global properties on object ``0`` (``ReferenceTime``,
``ReferenceLongitude``, ``ReferenceLatitude``, ``DataSource``, ``Title``, ``Comments``),
then time frames ``#t`` (seconds after ``ReferenceTime``) with one line per object and
``-id`` lines removing an aircraft after its last sample. Object ids are hexadecimal.

* One aircraft per trial (``Type=Air+FixedWing``), ``T=lon|lat|alt|roll|pitch|yaw`` with
  longitude/latitude as offsets in degrees from the reference point (as ACMI allows, so
  the numbers stay short), altitude in metres above sea level, roll = ``bank_rad``,
  pitch = ``flight_path_rad`` (the point-mass state has no angle of attack, so pitch is
  approximated by the flight-path angle), yaw = ``heading_rad`` (from north towards
  east), all in degrees; ``TAS`` is the airspeed in m/s. Colour per backend
  (point-mass Blue, JSBSim Red), ``Group`` = backend.
* Goals of missions.csv as static objects (``Type=Navaid+Static+Waypoint``) with
  ``Radius`` = the goal radius in metres.

Local frame to geodetic: the project's frame is north/east metres from the start point.
They are converted with a flat-earth (local tangent plane) approximation about the
reference point: ``dlat = north / M``, ``dlon = east / (N cos lat0)`` with ``M`` and ``N``
the WGS-84 meridional and prime-vertical radii of curvature at ``lat0``. Over the
tens-of-kilometres missions of the paper the horizontal error is below ~0.1% of the
distance from the reference (the neglected terms grow with (d/R)^2 and tan(lat0) d/R).

Default reference point: 36.0 N, 125.0 E, over the open Yellow Sea west of the Korean
peninsula (the paper's authors are Korean; open sea means flat terrain at 0 m, so
altitudes above sea level display correctly whatever terrain Tacview loads).

Output is deterministic (fixed float formats, sorted objects) so a test can compare it
with a committed reference file.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import overload

import numpy as np
import pandas as pd

__all__ = [
    "DEFAULT_REFERENCE_LAT_DEG",
    "DEFAULT_REFERENCE_LON_DEG",
    "DEFAULT_REFERENCE_TIME",
    "local_to_geodetic",
    "geodetic_to_local",
    "export_acmi",
    "FINITE_COLUMNS",
]

DEFAULT_REFERENCE_LAT_DEG = 36.0
DEFAULT_REFERENCE_LON_DEG = 125.0
DEFAULT_REFERENCE_TIME = "2025-01-01T00:00:00Z"
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
BACKEND_ACMI_COLORS = {"pointmass": "Blue", "jsbsim": "Red"}
_AIRCRAFT_ID0 = 0x100
_GOAL_ID0 = 0x10000
_TRIAL_KEY = ["backend", "policy", "policy_stage", "scenario", "case", "seed", "trial"]
#: columns that must be finite in every exported row (the frame times and the positions)
FINITE_COLUMNS = ("t_s", "north_m", "east_m", "altitude_m")


@overload
def local_to_geodetic(
    north_m: float, east_m: float, reference_lat_deg: float = ..., reference_lon_deg: float = ...
) -> tuple[float, float]: ...
@overload
def local_to_geodetic(
    north_m: np.ndarray, east_m: np.ndarray, reference_lat_deg: float = ..., reference_lon_deg: float = ...
) -> tuple[np.ndarray, np.ndarray]: ...
def local_to_geodetic(
    north_m: np.ndarray | float,
    east_m: np.ndarray | float,
    reference_lat_deg: float = DEFAULT_REFERENCE_LAT_DEG,
    reference_lon_deg: float = DEFAULT_REFERENCE_LON_DEG,
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Flat-earth conversion of local north/east metres to ``(latitude_deg, longitude_deg)``."""
    m_radius, n_cos = _radii_m(reference_lat_deg)
    lat = reference_lat_deg + np.degrees(np.asarray(north_m, dtype=float) / m_radius)
    lon = reference_lon_deg + np.degrees(np.asarray(east_m, dtype=float) / n_cos)
    return (float(lat), float(lon)) if np.ndim(lat) == 0 else (lat, lon)


@overload
def geodetic_to_local(
    latitude_deg: float, longitude_deg: float, reference_lat_deg: float = ..., reference_lon_deg: float = ...
) -> tuple[float, float]: ...
@overload
def geodetic_to_local(
    latitude_deg: np.ndarray, longitude_deg: np.ndarray, reference_lat_deg: float = ..., reference_lon_deg: float = ...
) -> tuple[np.ndarray, np.ndarray]: ...
def geodetic_to_local(
    latitude_deg: np.ndarray | float,
    longitude_deg: np.ndarray | float,
    reference_lat_deg: float = DEFAULT_REFERENCE_LAT_DEG,
    reference_lon_deg: float = DEFAULT_REFERENCE_LON_DEG,
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Inverse of :func:`local_to_geodetic`: ``(north_m, east_m)`` of a latitude/longitude.

    The longitude difference is wrapped to [-180, 180) degrees, so points across the
    antimeridian from the reference map to short distances.
    """
    m_radius, n_cos = _radii_m(reference_lat_deg)
    north = np.radians(np.asarray(latitude_deg, dtype=float) - reference_lat_deg) * m_radius
    dlon = np.mod(np.asarray(longitude_deg, dtype=float) - reference_lon_deg + 180.0, 360.0) - 180.0
    east = np.radians(dlon) * n_cos
    return (float(north), float(east)) if np.ndim(north) == 0 else (north, east)


def _radii_m(reference_lat_deg: float) -> tuple[float, float]:
    """WGS-84 meridional radius ``M`` and ``N cos(lat0)`` (prime-vertical radius times cos) at ``lat0``."""
    phi = math.radians(reference_lat_deg)
    w = 1.0 - WGS84_E2 * math.sin(phi) ** 2
    m_radius = WGS84_A_M * (1.0 - WGS84_E2) / w**1.5  # meridional radius of curvature
    n_radius = WGS84_A_M / math.sqrt(w)  # prime-vertical radius of curvature
    return m_radius, n_radius * math.cos(phi)


def _text(value: object) -> str:
    """ACMI text property value: commas and newlines escaped with a backslash."""
    return str(value).replace("\\", "\\\\").replace(",", "\\,").replace("\n", "\\\n")


def _f(x: float, decimals: int) -> str:
    """Fixed-point text without a negative zero (``-0.0`` -> ``0.0``), for stable output."""
    s = f"{x:.{decimals}f}"
    return s[1:] if s.startswith("-") and not s.strip("-0.") else s


def export_acmi(
    trajectories: pd.DataFrame,
    path: str | Path,
    missions: pd.DataFrame | None = None,
    reference_lat_deg: float = DEFAULT_REFERENCE_LAT_DEG,
    reference_lon_deg: float = DEFAULT_REFERENCE_LON_DEG,
    reference_time: str = DEFAULT_REFERENCE_TIME,
    title: str | None = None,
    time_decimals: int = 2,
) -> Path:
    """Write ``trajectories`` (rows of trajectories.parquet) as an ACMI 2.1 text file.

    ``missions``: rows of missions.csv; goals of the (scenario, case) pairs present in
    ``trajectories`` become static waypoint objects. Returns the written path. The file
    is written atomically (temporary file, then rename).
    """
    from harness.reporting.io import TRAJECTORIES_SCHEMA, atomic_path, validate_table

    traj = validate_table(trajectories, TRAJECTORIES_SCHEMA, Path(path), "trajectories")
    if traj.empty:
        raise ValueError("no trajectory rows to export; check the --scenario/--case/--trial/--backend filters")
    finite = np.isfinite(traj[list(FINITE_COLUMNS)].to_numpy(dtype=float)).all(axis=1)
    if not finite.all():
        raise ValueError(
            f"{int((~finite).sum())} of {len(traj)} trajectory rows have a NaN or infinite "
            f"{'/'.join(FINITE_COLUMNS)}; ACMI needs finite times and positions: drop those trials or re-evaluate"
        )
    traj = traj.sort_values(_TRIAL_KEY + ["t_s"], kind="stable").reset_index(drop=True)
    frames: dict[float, list[str]] = {}

    def fmt_t(t: float) -> float:
        return round(float(t), time_decimals)

    # Static goals at the first frame.
    t0 = fmt_t(traj["t_s"].min())
    pairs = list(dict.fromkeys(zip(traj["scenario"], traj["case"])))
    if missions is not None and len(missions):
        goal_lines = []
        gid = _GOAL_ID0
        for scen, case in pairs:
            g = missions[(missions["scenario"] == scen) & (missions["case"] == case)].sort_values("goal_index")
            n_sub = int((g["kind"] == "subgoal").sum())
            for _, r in g.iterrows():
                lat, lon = local_to_geodetic(r["north_m"], r["east_m"], reference_lat_deg, reference_lon_deg)
                kind = r["kind"]
                label = (
                    "start"
                    if kind == "start"
                    else "final goal"
                    if kind == "final"
                    else f"subgoal {int(r['goal_index']) + 1} of {n_sub}"
                )
                color = {"start": "White", "final": "Yellow"}.get(kind, "Green")
                goal_lines.append(
                    f"{gid:x},T={_f(lon - reference_lon_deg, 7)}|{_f(lat - reference_lat_deg, 7)}|"
                    f"{_f(r['altitude_m'], 1)},"
                    f"Type=Navaid+Static+Waypoint,Name={_text(f'{scen} {case} {label}')},"
                    f"Radius={_f(r['radius_m'], 1)},Color={color}"
                )
                gid += 1
        frames.setdefault(t0, []).extend(goal_lines)

    all_times = sorted({fmt_t(t) for t in traj["t_s"]})
    for i, (key, d) in enumerate(traj.groupby(_TRIAL_KEY, sort=False)):
        backend, policy, stage, scen, case, seed, trial = key
        oid = f"{_AIRCRAFT_ID0 + i:x}"
        lat, lon = local_to_geodetic(
            d["north_m"].to_numpy(), d["east_m"].to_numpy(), reference_lat_deg, reference_lon_deg
        )
        roll = np.degrees(d["bank_rad"].to_numpy())
        pitch = np.degrees(d["flight_path_rad"].to_numpy())
        yaw = np.mod(np.degrees(d["heading_rad"].to_numpy()), 360.0)
        for j, (t, la, lo, h, r, p, y, v) in enumerate(
            zip(d["t_s"], lat, lon, d["altitude_m"], roll, pitch, yaw, d["airspeed_mps"])
        ):
            line = (
                f"{oid},T={_f(lo - reference_lon_deg, 7)}|{_f(la - reference_lat_deg, 7)}|{_f(h, 1)}|"
                f"{_f(r, 1)}|{_f(p, 1)}|{_f(y, 1)},TAS={_f(v, 1)}"
            )
            if j == 0:
                name = f"{policy} {scen} {case} seed {seed} trial {trial} ({backend})"
                line += (
                    f",Type=Air+FixedWing,Name={_text(name)},Pilot={_text(f'{policy}/{stage}')},"
                    f"Group={_text(backend)},Color={BACKEND_ACMI_COLORS.get(backend, 'Green')}"
                )
            frames.setdefault(fmt_t(t), []).append(line)
        t_end = fmt_t(d["t_s"].iloc[-1])
        later = [t for t in all_times if t > t_end]
        if later:
            frames.setdefault(later[0], []).append(f"-{oid}")

    name = title or "uav-harness trajectories: " + ", ".join(f"{s} {c}" for s, c in pairs)
    lines = [
        "FileType=text/acmi/tacview",
        "FileVersion=2.1",
        f"0,ReferenceTime={reference_time}",
        f"0,ReferenceLongitude={reference_lon_deg:.6f}",
        f"0,ReferenceLatitude={reference_lat_deg:.6f}",
        "0,DataSource=uav-harness",
        f"0,Title={_text(name)}",
        "0,Comments="
        + _text(
            "local north/east metres converted to lon/lat with a flat-earth "
            "approximation about the reference point; pitch is the flight-path angle"
        ),
    ]
    for t in sorted(frames):
        lines.append(f"#{_f(t, time_decimals)}")
        lines.extend(frames[t])
    out = Path(path)
    with atomic_path(out) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8", newline="\n")
    return out
