"""Policies the evaluation runner can fly: the scripted pilot and trained SB3 policies.

A policy here has ``name`` and ``act(obs, core, rngs) -> actions``: ``obs`` is the (n, d)
observation batch, ``core`` the :class:`~harness.envs.core.GoalCore` (the scripted pilot
reads the flight state from it; learned policies only use ``obs``), ``rngs`` one
``np.random.Generator`` per aircraft. Learned policies sample their action for aircraft i
from ``rngs[i]`` (inverse CDF of the policy's categorical distribution), so a trial's
result depends only on its own seed, whether it is evaluated alone or in a batch.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Sequence, cast

import numpy as np

from harness.config import ConfigError
from harness.envs.core import GoalCore
from harness.pilots import ScriptedPilot

if TYPE_CHECKING:
    from torch.distributions import Categorical  # torch is imported only when a learned policy is used


class Policy(Protocol):
    name: str

    def act(self, obs: np.ndarray, core: GoalCore, rngs: Sequence[np.random.Generator]) -> np.ndarray: ...


class ScriptedPolicy:
    """The scripted guidance pilot as an evaluation policy (deterministic).

    Without an explicit ``pilot`` it flies each core with :meth:`ScriptedPilot.for_aircraft` of
    the core's aircraft (the f16 gets the defaults; the c172p its ``[pilot]`` airspeed and climb).
    """

    def __init__(self, pilot: ScriptedPilot | None = None) -> None:
        self.pilot = pilot
        self._per_aircraft: dict[str, ScriptedPilot] = {}
        self.name = "scripted"
        self.card: dict | None = {"policy": "scripted", "description": "rule-based guidance pilot (harness.pilots)"}

    def act(self, obs, core, rngs):
        pilot = self.pilot
        if pilot is None:
            name = core.aircraft.name
            if name not in self._per_aircraft:
                self._per_aircraft[name] = ScriptedPilot.for_aircraft(core.aircraft)
            pilot = self._per_aircraft[name]
        return pilot.act(core)


class SB3Policy:
    """A trained policy file (``harness.algos.export_policy`` output or an SB3 model zip)."""

    def __init__(self, path: str | Path, name: str | None = None, deterministic: bool = False) -> None:
        p = Path(path)
        if str(path) == "":
            raise ConfigError(f"--policy '' is empty; {POLICY_FIX}")
        if p.is_dir():
            raise ConfigError(f"--policy {str(path)!r} is a folder, not a policy file; {policy_fix_for_folder(p)}")
        if not p.is_file():
            raise ConfigError(
                f"policy file {str(p)!r} does not exist; pass --policy PATH to a trained policy "
                f"(e.g. runs/NAME/final_policy.zip or the shipped policy: --policy shipped)"
            )
        card = _read_card(p)  # a bad card fails before the (slower) load of the weights
        from harness.algos import load_policy  # torch import only when a learned policy is used

        try:
            self.policy = load_policy(p)
        except Exception as e:  # noqa: BLE001 - report any unpickling/shape problem with the path
            raise ConfigError(f"--policy {str(path)!r} {not_a_policy(p, e)}; {POLICY_FIX}") from e
        bad = [k for k, v in self.policy.state_dict().items() if v.is_floating_point() and not v.isfinite().all()]
        if bad:
            raise ConfigError(
                f"policy file {str(p)!r} holds non-finite weights ({', '.join(bad[:3])}"
                f"{', ...' if len(bad) > 3 else ''}): its training diverged; use an earlier checkpoint "
                "(runs/NAME/checkpoints/) or retrain"
            )
        self.path = p
        self.name = name or p.stem
        self.deterministic = deterministic
        self.card = card

    def check_spaces(self, observation_space, action_space) -> None:
        ps = self.policy.observation_space
        if ps.shape != observation_space.shape:
            from harness.envs.observation import OBS_DIM

            trained = (self.card or {}).get("obs_mode")
            fits = [m for m, d in OBS_DIM.items() if ps.shape == (d,)]
            mode = f"--obs-mode {trained}" if trained in fits else f"an obs_mode of that size: {fits}" if fits else ""
            raise ConfigError(
                f"policy {str(self.path)!r} expects observations of shape {ps.shape} but the env gives "
                f"{observation_space.shape}; evaluate with the obs_mode it was trained with"
                + (f" ({mode})" if mode else "")
            )
        if getattr(self.policy.action_space, "n", None) != getattr(action_space, "n", None):
            raise ConfigError(f"policy {str(self.path)!r} action space {self.policy.action_space} != {action_space}")

    def probabilities(self, obs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            t = torch.as_tensor(obs, dtype=torch.float32)
            dist = self.policy.get_distribution(t)
            # A Discrete action space (checked in __init__) gives SB3's CategoricalDistribution.
            categorical = cast("Categorical", dist.distribution)
            return categorical.probs.cpu().numpy().astype(np.float64)

    def act(self, obs, core, rngs):
        probs = self.probabilities(obs)
        if self.deterministic:
            return probs.argmax(axis=1)
        u = np.array([r.random() for r in rngs])
        cdf = np.cumsum(probs, axis=1)
        cdf[:, -1] = 1.0
        return (cdf < u[:, None]).sum(axis=1)


#: What to give instead of a file that is not a policy (the end of the one-line messages).
POLICY_FIX = "give a final_policy.zip or policies/<stage>.zip from a run folder, or 'shipped'"


def policy_fix_for_folder(folder: Path) -> str:
    """The fix for a folder given as a policy: a policy file inside it when it holds one (a run folder's
    final_policy.zip, a checkpoint's model.zip, one of policies/), else :data:`POLICY_FIX`."""
    try:
        inside = sorted(p for p in folder.glob("*.zip") if p.is_file())
    except OSError:
        inside = []
    if inside:
        best = next((p for p in inside if p.name in ("final_policy.zip", "model.zip")), inside[0])
        return f"give a policy file inside it, e.g. {str(best)!r}, or 'shipped'"
    return POLICY_FIX


def not_a_policy(path: Path, error: BaseException) -> str:
    """Why ``path`` failed to load as a policy (``error``), in a few words, for a one-line message.

    "could not be loaded as an SB3 policy: not a policy saved by uav-harness train or SB3 (REASON)",
    REASON from the file's bytes where they tell (empty, not a zip, truncated), else the error's type.
    """
    import pickle
    import zipfile

    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            head = f.read(8)
    except OSError as e:
        return f"could not be read ({e.strerror or type(e).__name__})"
    if size == 0:
        reason = "the file is empty"
    elif not zipfile.is_zipfile(path):
        if head.startswith(b"PK"):
            reason = "a truncated or damaged zip archive"
        else:
            kinds = {b"\x89PNG": "a PNG image", b"\xff\xd8\xff": "a JPEG image", b"%PDF": "a PDF file"}
            kind = next((k for magic, k in kinds.items() if head.startswith(magic)), "")
            reason = f"not a zip archive{': ' + kind if kind else ''}"
    elif not _holds_saved_object(path) or isinstance(
        error, (KeyError, TypeError, IndexError, AttributeError, EOFError, pickle.UnpicklingError)
    ):
        reason = "a zip archive without a saved policy's data"
    else:
        text = " ".join(str(error).split())
        reason = f"{type(error).__name__}: {text[:100]}{'...' if len(text) > 100 else ''}"
    return f"could not be loaded as an SB3 policy: not a policy saved by uav-harness train or SB3 ({reason})"


def _holds_saved_object(path: Path) -> bool:
    """The zip at ``path`` is a torch archive (``.../data.pkl``) or an SB3 checkpoint (``data``, ``policy.pth``)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (OSError, zipfile.BadZipFile):
        return False
    return any(n.endswith("/data.pkl") for n in names) or {"data", "policy.pth"} <= set(names)


def card_path(policy_file: Path) -> Path:
    """The card beside a policy file: ``NAME.zip`` -> ``NAME.card.json`` (written by train, finetune and ship)."""
    return policy_file.with_suffix(".card.json")


def _read_card(path: Path) -> dict | None:
    import json

    card = card_path(path)
    if not card.is_file():
        return None
    try:
        data = json.loads(card.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ConfigError(
            f"policy card {str(card)!r} is not valid JSON ({e}); fix it, or delete it to evaluate "
            f"without a card (obs_mode and aircraft then come from the flags)"
        ) from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"policy card {str(card)!r} holds a JSON {type(data).__name__}, not an object of card "
            f"fields (policy, obs_mode, ...); fix it or delete it"
        )
    _check_card_fields(card, data)
    return data


def _check_card_fields(card: Path, data: dict) -> None:
    """Check the card fields the harness takes as settings (``obs_mode``, ``aircraft``: the defaults of
    evaluate/fly; ``algo.net_arch``: the network of ``--init``) with the rules of the configs they go into,
    so a bad value is refused naming the card as its source, not as if a flag or config had given it."""
    from harness.config import from_mapping
    from harness.envs.config import EnvConfig

    try:
        if data.get("obs_mode") not in (None, ""):
            from_mapping(EnvConfig, {"obs_mode": data["obs_mode"]})
        # the aircraft is only type-checked here: it is loaded where it is used (card_setting), so a card
        # naming an aircraft file deleted since still serves with --aircraft
        if data.get("aircraft") not in (None, "") and not isinstance(data["aircraft"], str):
            raise ConfigError(f"aircraft={data['aircraft']!r} must be a string: an aircraft name or .toml path")
        algo = data.get("algo")
        if algo not in (None, {}):
            if not isinstance(algo, dict):
                raise ConfigError(f"algo={algo!r} must be an object (rnd, sil, net_arch)")
            if algo.get("net_arch"):
                from harness.algos.config import AlgoConfig

                from_mapping(AlgoConfig, {"net_arch": algo["net_arch"]}, where="algo")
    except ConfigError as e:
        raise _card_error(card, e) from None


def _card_error(card: Path, e: ConfigError) -> ConfigError:
    """``e`` about a field of ``card``, named as the card's, with the two fixes."""
    return ConfigError(
        f"policy card {str(card)!r}: {e}; fix that field of the card, or delete the card to use the policy "
        f"without it (obs_mode and aircraft then come from the flags)"
    )


def card_setting(policy: Policy, field: str, flag: str | None, fallback: str) -> str:
    """The ``aircraft`` or ``obs_mode`` a command flies ``policy`` with: the flag's value, else the
    policy card's, else ``fallback``.

    The card's aircraft is loaded here, only when it is the one used: an aircraft file that no longer
    exists (or no longer loads) is refused naming the card, and ``--aircraft`` replaces it without error.
    """
    if flag:
        return flag
    value = (getattr(policy, "card", None) or {}).get(field)
    if not value:
        return fallback
    if field == "aircraft":
        from harness.config import available_aircraft, load_aircraft

        try:
            load_aircraft(value)
        except ConfigError as e:
            path = getattr(policy, "path", None)
            card = str(card_path(path)) if isinstance(path, Path) else "(its card)"
            raise ConfigError(
                f"policy card {card!r}: aircraft={value!r}, the policy's default airframe, does not load ({e}); "
                f"pass --aircraft NAME (one of {available_aircraft()} or a .toml file) to fly it on another, "
                "or fix that field of the card"
            ) from None
    return str(value)


def shipped_policy_path() -> Path:
    """The policy shipped inside the package (``harness/data/policies/curriculum.zip``)."""
    return Path(__file__).resolve().parent / "data" / "policies" / "curriculum.zip"


#: The name the shipped policy flies under in the tables (``--policy shipped``).
SHIPPED_NAME = "curriculum"


def policy_name(spec: str) -> str:
    """The name :func:`make_policy` gives ``spec`` in the tables (without a label): ``scripted``, the shipped
    policy's :data:`SHIPPED_NAME`, else the policy file's stem (``runs/X/final_policy.zip`` -> ``final_policy``)."""
    return spec if spec == "scripted" else SHIPPED_NAME if spec == "shipped" else Path(spec).stem


def make_policy(spec: str, deterministic: bool = False) -> Policy:
    """``scripted``, ``shipped`` or a path to a policy file, named :func:`policy_name` of ``spec``."""
    if spec == "scripted":
        return ScriptedPolicy()
    if spec == "shipped":
        return SB3Policy(shipped_policy_path(), name=policy_name(spec), deterministic=deterministic)
    return SB3Policy(spec, name=policy_name(spec), deterministic=deterministic)
