"""Typed, validated configuration loaded from TOML data files.

Every config is a frozen dataclass. :func:`from_mapping` builds one from a mapping,
rejecting unknown keys and wrong types with an error that names the key, the value,
what is allowed and the fix. Configs convert back to plain dicts (:func:`to_dict`) so a
run can save its resolved config.
"""

from __future__ import annotations

import dataclasses
import math
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, TypeVar

import tomllib

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")

#: Repository root when running from a checkout; data folders live beside ``harness/``.
REPO_ROOT = Path(__file__).resolve().parent.parent

#: Largest seed numpy's legacy global generator (used by SB3's seeding) accepts; seeds are 0 .. SEED_MAX
#: (``--seed`` flags: :data:`harness.commands.argtypes.SEED`; a training config's ``seed``: ``TrainConfig``).
SEED_MAX = 2**32 - 1


def repo_relative(path: str | Path) -> str:
    """``path`` relative to :data:`REPO_ROOT` when it lies inside the checkout, else unchanged.

    For paths written into shared records (policy cards): ``reports/.../x.zip`` means the
    same file in every clone, ``/home/someone/uav-harness/reports/.../x.zip`` only on one machine.
    """
    p = Path(path)
    try:
        return p.resolve().relative_to(REPO_ROOT).as_posix() if p.is_absolute() else str(path)
    except ValueError:
        return str(path)


class ConfigError(ValueError):
    """A config value is missing, unknown or out of range; the message says how to fix it."""


class RunInterrupted(Exception):
    """A command stopped early on purpose (SIGINT/SIGTERM) after saving its work.

    The CLI prints the message (which says how to continue) and exits with ``exit_code``
    (128 + the signal number, as a shell reports a signal).
    """

    def __init__(self, message: str, exit_code: int = 130) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def data_dir(kind: str) -> Path:
    """Folder holding ``aircraft`` or ``curriculum`` data files.

    Looks first in ``$UAV_HARNESS_DATA/<kind>``, then in the checkout next to the
    package, then in the copy shipped inside the package (``harness/data/<kind>``).
    """
    env = os.environ.get("UAV_HARNESS_DATA")
    candidates = [Path(env) / kind] if env else []
    candidates += [REPO_ROOT / kind, Path(__file__).resolve().parent / "data" / kind]
    for c in candidates:
        if c.is_dir():
            return c
    raise ConfigError(f"no {kind!r} data folder found; looked in {[str(c) for c in candidates]}")


def data_file(path: str | os.PathLike, kind: str = "curriculum") -> Path:
    """``path`` as given when it exists; a missing relative ``<kind>/NAME`` is the data folder's ``NAME``.

    So the ``curriculum/...`` defaults of the commands (``missions --config``, ``finetune-gap
    --config``, ``reproduce --config``) work from any folder: :func:`data_dir` finds the data
    (``$UAV_HARNESS_DATA``, the checkout, the copy inside the package). Anything else is returned
    unchanged, for the loader's own "does not exist" message.
    """
    p = Path(path)
    if p.exists() or p.is_absolute() or len(p.parts) < 2 or p.parts[0] != kind:
        return p
    try:
        found = data_dir(kind).joinpath(*p.parts[1:])
    except ConfigError:
        return p
    return found if found.exists() else p


def load_toml(path: str | os.PathLike, kind: str = "config file") -> dict[str, Any]:
    """Read a TOML file, turning syntax errors into a :class:`ConfigError` naming the file as ``kind``."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{kind} {str(p)!r} is a folder, not a file; give the path of the .toml file")
    if not p.is_file():
        raise ConfigError(f"{kind} {str(p)!r} does not exist; check the path")
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{kind} {str(p)!r} is not valid TOML: {e}") from e
    except UnicodeDecodeError as e:  # tomllib decodes the bytes first: a binary file (a .zip, an image) lands here
        raise ConfigError(
            f"{kind} {str(p)!r} is not UTF-8 text ({e.reason} at byte {e.start}), so not a TOML file; "
            f"give the path of the .toml file"
        ) from e


def _check_type(where: str, value: Any, tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arg in typing.get_args(tp):
            if arg is type(None) and value is None:
                return None
            try:
                return _check_type(where, value, arg)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(f"{where}={value!r} matches none of {tp}")
    if origin is typing.Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{where}={value!r} is not allowed; use one of {list(allowed)}")
        return value
    if origin in (tuple, list):
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            fixed = origin is tuple and args and args[-1] is not Ellipsis
            items = [getattr(a, "__name__", str(a)) for a in (args if fixed else args[:1])]
            what = (
                f"a list of {len(args)} values ({', '.join(items)})"
                if fixed
                else f"a list of {items[0]} values"
                if items
                else "a list"
            )
            raise ConfigError(f"{where}={value!r} must be {what}, in brackets: [...]")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{where}={value!r} must have {len(args)} items")
            return tuple(_check_type(f"{where}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        out = [_check_type(f"{where}[{i}]", v, inner) for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict or tp is dict:  # ``dict[str, Any]`` and a bare ``dict`` annotation
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}={value!r} must be a table")
        return dict(value)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}={value!r} must be a table of {tp.__name__} fields")
        return from_mapping(tp, value, where=where)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}={value!r} must be a number")
        if not math.isfinite(value):
            raise ConfigError(f"{where}={value!r} must be finite")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}={value!r} must be an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}={value!r} must be true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}={value!r} must be a string")
        return value
    return value


def from_mapping(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, validating keys and types.

    Unknown keys are errors (they are usually typos); missing keys take the dataclass
    default or are errors when there is none. After construction the dataclass's own
    ``validate()`` (if any) checks ranges.
    """
    prefix = f"{where}." if where else ""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"unknown key(s) {[prefix + k for k in unknown]} in {cls.__name__}; allowed keys: {sorted(names)}"
        )
    kwargs = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.name in data:
            kwargs[f.name] = _check_type(prefix + f.name, data[f.name], hints[f.name])
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing required key {prefix + f.name!r} in {cls.__name__}")
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if callable(validate):
        validate()
    return obj


def to_dict(obj: Any) -> Any:
    """Plain, TOML/JSON-friendly representation of a config dataclass (keys sorted)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in sorted(dataclasses.fields(obj), key=lambda f: f.name)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(obj[k]) for k in sorted(obj)}
    return obj


def require(cond: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``cond``."""
    if not cond:
        raise ConfigError(message)


def check_plain_name(what: str, name: str, becomes: str) -> None:
    """Refuse a ``name = ...`` of a config that is path-like: empty, with ``/`` or ``\\``, or starting with ``.``.

    ``what`` names it in the message (``config name``, ``stage name``), ``becomes`` says what it names (a
    folder or file name: a ``../x`` there would write outside the folder, a ``.x`` would hide it).
    """
    if not name.strip() or "/" in name or "\\" in name or name.startswith("."):
        fixed = name.replace("/", "_").replace("\\", "_").lstrip(".").strip() or "my_run"
        raise ConfigError(
            f"{what} {name!r} is not allowed: {becomes}, so it must be non-empty, without '/' or '\\' and "
            f"not start with '.'; set e.g. name = {fixed!r}"
        )


# --------------------------------------------------------------------------------------
# Aircraft files (aircraft/<name>.toml)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointMassParams:
    """Parameters of the paper's 3-DoF point-mass model (see ``aircraft/f16.toml``)."""

    mass_empty_kg: float
    fuel_capacity_kg: float
    wing_area_m2: float
    cd0: float
    induced_drag_k: float
    thrust_max_sl_n: float
    thrust_lapse_exponent: float
    thrust_speed_coeff_per_mach: float
    tsfc_kg_per_n_s: float
    fuel_flow_idle_kgps: float
    airspeed_min_mps: float
    airspeed_max_mps: float
    flight_path_max_rad: float
    substep_s: float
    integrator: typing.Literal["rk4", "euler"] = "rk4"
    calibration: dict[str, Any] = field(default_factory=dict)
    #: ``[pointmass.twin]``: the lagged twin's fitted lags and limits (used only with ``twin = "lagged"``,
    #: validated by :class:`harness.dynamics.pointmass_ext.TwinParams`)
    twin: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        for name in ("mass_empty_kg", "wing_area_m2", "thrust_max_sl_n", "substep_s", "airspeed_min_mps"):
            require(getattr(self, name) > 0, f"pointmass.{name}={getattr(self, name)!r} must be > 0")
        for name in ("fuel_capacity_kg", "cd0", "induced_drag_k", "tsfc_kg_per_n_s", "fuel_flow_idle_kgps"):
            require(getattr(self, name) >= 0, f"pointmass.{name}={getattr(self, name)!r} must be >= 0")
        require(
            self.airspeed_max_mps > self.airspeed_min_mps,
            f"pointmass.airspeed_max_mps={self.airspeed_max_mps} must exceed airspeed_min_mps={self.airspeed_min_mps}",
        )
        require(
            0 < self.flight_path_max_rad < math.pi / 2,
            f"pointmass.flight_path_max_rad={self.flight_path_max_rad} must lie in (0, pi/2)",
        )


@dataclass(frozen=True)
class CommandConfig:
    """Held-command limits and the per-step increments of the 27 discrete actions."""

    thrust_min_n: float
    thrust_max_n: float
    thrust_step_n: float
    bank_max_deg: float
    bank_step_deg: float
    load_factor_min: float
    load_factor_max: float
    load_factor_step: float

    def validate(self) -> None:
        require(self.thrust_max_n > self.thrust_min_n >= 0, "commands: need 0 <= thrust_min_n < thrust_max_n")
        require(0 < self.bank_max_deg < 90, f"commands.bank_max_deg={self.bank_max_deg} must lie in (0, 90)")
        require(
            self.load_factor_max > self.load_factor_min,
            "commands: need load_factor_min < load_factor_max",
        )
        for name in ("thrust_step_n", "bank_step_deg", "load_factor_step"):
            require(getattr(self, name) > 0, f"commands.{name}={getattr(self, name)!r} must be > 0")


#: Most thrust an aircraft file may give, in units of its empty weight (``mass_empty_kg`` x g), for both
#: ``pointmass.thrust_max_sl_n`` and ``commands.thrust_max_n``. Jet fighters reach about 1.2-1.8 at empty
#: weight with afterburner (the f16 file: 0.8 dry, the c172p: 0.3-0.45); 3 leaves room for any fixed-wing UAV yet
#: refuses a slipped unit or exponent (1e30 N), which the point mass would fly as a rocket.
THRUST_TO_WEIGHT_MAX = 3.0


@dataclass(frozen=True)
class AircraftConfig:
    """One airframe as data: point-mass parameters, command limits, JSBSim section."""

    name: str
    description: str
    pointmass: PointMassParams
    commands: CommandConfig
    jsbsim: dict[str, Any] = field(default_factory=dict)
    autopilot: dict[str, Any] = field(default_factory=dict)
    #: how the reference missions (scenario files, random presets, curriculum, start, world box; all drawn
    #: for the f16) map onto this airframe: ``harness.missionscale.MissionScale`` fields; empty = unchanged
    missions: dict[str, Any] = field(default_factory=dict)
    #: scripted-pilot settings for this airframe (``harness.pilots.ScriptedPilot`` fields)
    pilot: dict[str, Any] = field(default_factory=dict)
    #: calibration flight plan (``harness.calibrate.CalibrationPlan`` fields); empty = the f16's plan
    calibration_flights: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        from harness.atmosphere import G0_MPS2

        weight_n = self.pointmass.mass_empty_kg * G0_MPS2
        for key, thrust_n in (
            ("pointmass.thrust_max_sl_n", self.pointmass.thrust_max_sl_n),
            ("commands.thrust_max_n", self.commands.thrust_max_n),
        ):
            require(
                thrust_n <= THRUST_TO_WEIGHT_MAX * weight_n,
                f"{key}={thrust_n:g} N is {thrust_n / weight_n:.3g} times the empty weight ({weight_n:.0f} N of "
                f"pointmass.mass_empty_kg={self.pointmass.mass_empty_kg:g}); a thrust-to-weight ratio of at most "
                f"{THRUST_TO_WEIGHT_MAX:g} is plausible: give the thrust in newtons, at most "
                f"{THRUST_TO_WEIGHT_MAX * weight_n:.0f} N",
            )


def available_aircraft() -> list[str]:
    """Names of the aircraft files in the aircraft data folder."""
    return sorted(p.stem for p in data_dir("aircraft").glob("*.toml"))


def load_aircraft(name_or_path: str | os.PathLike) -> AircraftConfig:
    """Load ``aircraft/<name>.toml`` (or an explicit path) into an :class:`AircraftConfig`."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = data_dir("aircraft") / f"{name_or_path}.toml"
        if not p.is_file():
            raise ConfigError(
                f"unknown aircraft {str(name_or_path)!r}; available: {available_aircraft()}; "
                f"pass one of those names or a path to an aircraft .toml file"
            )
    data = load_toml(p)
    try:
        return from_mapping(AircraftConfig, data, where=p.stem)
    except ConfigError as e:
        raise ConfigError(f"malformed aircraft file {str(p)!r}: {e}") from None


# --------------------------------------------------------------------------------------
# Writing resolved configs
# --------------------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in sorted(v.items())) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def dump_toml(data: Mapping[str, Any], _prefix: str = "") -> str:
    """Serialise nested dicts (keys sorted) to TOML: tables, arrays of tables, scalars and lists."""
    scalars, tables, arrays = [], [], []
    for k in sorted(data):
        v = data[k]
        if isinstance(v, Mapping):
            tables.append((k, v))
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, Mapping) for x in v):
            arrays.append((k, v))
        else:
            scalars.append(f"{_toml_key(k)} = {_toml_value(v)}")
    out = "\n".join(scalars) + ("\n" if scalars else "")
    for k, v in tables:
        name = f"{_prefix}{_toml_key(k)}"
        body = dump_toml(v, name + ".")
        out += f"\n[{name}]\n{body}"
    for k, items in arrays:
        name = f"{_prefix}{_toml_key(k)}"
        for item in items:
            out += f"\n[[{name}]]\n{dump_toml(item, name + '.')}"
    return out
