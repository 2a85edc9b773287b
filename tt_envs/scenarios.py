"""Task scenarios: the parameters that randomisation draws, their checks, and the held-out sets.

A *scenario* is one value for each name in :data:`PARAMETERS` (the same names on every robot):

=========================  =====  ==========================================================
name                       unit   meaning
=========================  =====  ==========================================================
``stiffness``              N/m    penalty contact stiffness ``k`` of the surface
``damping``                N s/m  penalty contact damping ``b``
``friction``               -      Coulomb coefficient ``mu`` (smoothed)
``sensor_noise``           N      std of white Gaussian noise on the measured force, per physics step
``sensor_bias``            N      constant offset on the measured force
``disturbance_amplitude``  N      amplitude of the sinusoidal force on the tool link (along the normal)
``disturbance_frequency``  Hz     its frequency
``trajectory_amplitude``   m      amplitude ``A`` of the desired motion (the stroke's travel)
``trajectory_period``      s      its period ``T``
``desired_force``          N      desired contact force ``F^d`` along the normal
``surface_offset``         m      surface moved along its inward normal: > 0 opens a gap at the start
=========================  =====  ==========================================================

Noise and bias act on the force the *controller* sees (its force-controlled axes); rewards, logs and
metrics use the true contact force. Randomisation draws every parameter uniformly from its range with
the env's ``np_random``, in the order of :data:`PARAMETERS`, then applies the values pinned by
``reset(options={"scenario": {...}})``; pinning one parameter therefore leaves the others' draws as
they were for that seed.

The held-out sets (``configs/heldout/ROBOT.yaml``) are fixed lists of scenarios, written out value
by value, that no training or tuning run uses (those draw with ``randomize=True``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tt_envs.registry import ROBOT_ENV_IDS  # noqa: F401  (re-exported: robot name -> env id)
from tt_envs.resources import config_dir, config_path

#: Scenario parameter names in draw order, with their unit.
PARAMETERS: dict[str, str] = {
    "stiffness": "N/m", "damping": "N s/m", "friction": "-", "sensor_noise": "N", "sensor_bias": "N",
    "disturbance_amplitude": "N", "disturbance_frequency": "Hz", "trajectory_amplitude": "m",
    "trajectory_period": "s", "desired_force": "N", "surface_offset": "m",
}

#: Physical bounds (lo, hi, lo_is_strict) every value must respect; robots tighten the trajectory's.
_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "stiffness": (0.0, math.inf, True), "damping": (0.0, math.inf, False), "friction": (0.0, 2.0, False),
    "sensor_noise": (0.0, math.inf, False), "sensor_bias": (-math.inf, math.inf, False),
    "disturbance_amplitude": (0.0, math.inf, False), "disturbance_frequency": (0.0, math.inf, False),
    "trajectory_amplitude": (0.0, math.inf, False), "trajectory_period": (0.0, math.inf, True),
    "desired_force": (0.0, math.inf, True), "surface_offset": (-math.inf, math.inf, False),
}

#: Default randomisation (``randomize=True``) as multiples of the env's nominal value ("rel") or as
#: absolute values ("abs"). Relative ranges keep one rule for all robots and trajectories; the surface
#: offset is per robot (its scale depends on the surface's stiffness).
DEFAULT_RANGES: dict[str, tuple[str, float, float]] = {
    "stiffness": ("rel", 0.5, 2.0), "damping": ("rel", 0.5, 2.0), "friction": ("abs", 0.0, 0.2),
    "sensor_noise": ("rel_force", 0.0, 0.05), "sensor_bias": ("rel_force", -0.05, 0.05),
    "disturbance_amplitude": ("rel_force", 0.0, 0.3), "disturbance_frequency": ("abs", 0.5, 2.0),
    "trajectory_amplitude": ("rel", 0.5, 1.25), "trajectory_period": ("rel", 0.75, 1.5),
    "desired_force": ("rel", 0.5, 1.5),
}


class ScenarioError(ValueError):
    """A malformed scenario, randomisation range or held-out file; the message names the value."""


def check_value(name: str, value: Any, max_amplitude: float = math.inf) -> float:
    """``value`` as a float if it is allowed for parameter ``name``; otherwise raise naming both."""
    if name not in PARAMETERS:
        raise ScenarioError(f"unknown scenario parameter {name!r}; allowed: {list(PARAMETERS)}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"scenario {name}={value!r} must be a number") from None
    lo, hi, strict = _BOUNDS[name]
    if name == "trajectory_amplitude":
        hi = min(hi, max_amplitude)
    if not math.isfinite(v) or v < lo or (strict and v == lo) or v > hi:
        low = f"> {lo}" if strict else f">= {lo}"
        raise ScenarioError(f"scenario {name}={value!r} is not allowed: must be finite, {low} and <= {hi}")
    return v


def check_scenario(values: Mapping[str, Any], max_amplitude: float = math.inf) -> dict[str, float]:
    """Validate a (partial) scenario mapping; returns floats."""
    if not isinstance(values, Mapping):
        raise ScenarioError(f"a scenario must be a mapping name -> value, got {values!r}")
    return {k: check_value(k, v, max_amplitude) for k, v in values.items()}


def resolve_ranges(randomize: Any, nominal: Mapping[str, float], offset_range: tuple[float, float],
                   max_amplitude: float = math.inf) -> dict[str, tuple[float, float]]:
    """The ``randomize`` keyword as ranges name -> (lo, hi); ``{}`` when off.

    ``True`` gives :data:`DEFAULT_RANGES` around ``nominal`` (and ``offset_range``); a dict gives
    exactly its entries, each ``[lo, hi]`` or a single number (held fixed); parameters it leaves out
    stay at their nominal values.
    """
    if randomize is False or randomize is None:
        return {}
    if randomize is True:
        out: dict[str, tuple[float, float]] = {}
        f0 = nominal["desired_force"]
        for name, (kind, lo, hi) in DEFAULT_RANGES.items():
            scale = {"rel": nominal[name], "rel_force": f0, "abs": 1.0}[kind]
            out[name] = (lo * scale, hi * scale)
        a_lo, a_hi = out["trajectory_amplitude"]
        out["trajectory_amplitude"] = (min(a_lo, max_amplitude), min(a_hi, max_amplitude))
        out["surface_offset"] = (float(offset_range[0]), float(offset_range[1]))
        return out
    if not isinstance(randomize, Mapping):
        raise ScenarioError(f"randomize={randomize!r} must be False, True or a dict name -> [lo, hi]")
    out = {}
    for name, rng in randomize.items():
        if isinstance(rng, (list, tuple)):
            if len(rng) != 2:
                raise ScenarioError(f"randomize[{name!r}]={rng!r} must be [lo, hi] or one number")
            lo, hi = check_value(name, rng[0], max_amplitude), check_value(name, rng[1], max_amplitude)
            if lo > hi:
                raise ScenarioError(f"randomize[{name!r}]={rng!r}: lo must be <= hi")
        else:
            lo = hi = check_value(name, rng, max_amplitude)
        out[name] = (lo, hi)
    return out


def draw(rng: np.random.Generator, ranges: Mapping[str, tuple[float, float]],
         nominal: Mapping[str, float]) -> dict[str, float]:
    """One scenario: every parameter uniform in its range (draw order fixed), nominal otherwise."""
    out = {}
    for name in PARAMETERS:
        if name in ranges:
            lo, hi = ranges[name]
            out[name] = float(rng.uniform(lo, hi))
        else:
            out[name] = float(nominal[name])
    return out


# ------------------------------------------------------------------ held-out sets
#: The shipped held-out scenario files (the repository's configs/heldout/, installed as package data).
HELDOUT_DIR = config_dir() / "heldout"


@dataclass(frozen=True)
class HeldoutSet:
    """A fixed list of scenarios for one robot: ``env_kwargs`` are common to all its episodes."""

    name: str
    env_id: str
    env_kwargs: dict[str, Any]
    scenarios: list[dict[str, Any]]
    path: Path

    def options(self, i: int) -> dict[str, Any]:
        """``reset`` options for scenario ``i`` (its name stripped)."""
        return {"scenario": {k: v for k, v in self.scenarios[i].items() if k != "name"}}


def load_heldout(robot_or_path: str | Path) -> HeldoutSet:
    """The held-out set of a robot (``"planar"``, ``"puma"``, ``"stewart"``) or of a YAML file."""
    path = Path(robot_or_path)
    if str(robot_or_path) in ROBOT_ENV_IDS:
        path = config_path(f"heldout/{robot_or_path}.yaml")  # a shipped set: raises naming where it looked
    if not path.is_file():
        raise ScenarioError(f"no held-out set {robot_or_path!r}: robots {list(ROBOT_ENV_IDS)} or a YAML file path")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path}: expected a mapping with keys heldout, env_id, env_kwargs, scenarios")
    allowed = {"heldout", "env_id", "env_kwargs", "scenarios", "seed", "note"}
    unknown = set(doc) - allowed
    if unknown:
        raise ScenarioError(f"{path}: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    for key in ("heldout", "env_id", "scenarios"):
        if key not in doc:
            raise ScenarioError(f"{path}: missing key {key!r}")
    env_kwargs = doc.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ScenarioError(f"{path}: env_kwargs must be a mapping, got {env_kwargs!r}")
    if "randomize" in env_kwargs:
        raise ScenarioError(f"{path}: env_kwargs must not set randomize (each scenario is given in full)")
    scen = doc["scenarios"]
    if not isinstance(scen, list) or not scen:
        raise ScenarioError(f"{path}: scenarios must be a non-empty list")
    names = set()
    out = []
    for i, s in enumerate(scen):
        if not isinstance(s, dict) or "name" not in s:
            raise ScenarioError(f"{path}: scenario {i} must be a mapping with a name")
        if s["name"] in names:
            raise ScenarioError(f"{path}: duplicate scenario name {s['name']!r}")
        names.add(s["name"])
        values = {k: v for k, v in s.items() if k != "name"}
        try:
            checked = check_scenario(values)
        except ScenarioError as exc:
            raise ScenarioError(f"{path}: scenario {s['name']!r}: {exc}") from None
        out.append({"name": str(s["name"]), **checked})
    return HeldoutSet(name=str(doc["heldout"]), env_id=str(doc["env_id"]), env_kwargs=dict(env_kwargs),
                      scenarios=out, path=path)
