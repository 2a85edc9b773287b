"""Scenario families: what changes *during* an episode, so that adapting the gains can pay.

Today's randomisation (``randomize=True``, the family ``"stationary"``) draws one set of surface,
sensor and task parameters per episode and holds it: the best policy that holds its gains is then
one vector per scenario. A family adds, on top of that stationary draw, a physically motivated
change along the path or in time (``randomize="stiffness_patches"`` etc.):

=====================  ==============================================================================
family                 what changes, and the physical reason
=====================  ==============================================================================
``stationary``         nothing (today's ``randomize=True``)
``stiffness_patches``  2-3 patches of another surface stiffness along the path (a weld seam, a
                       composite insert, a softer coating), blended over a transition length: the
                       force loop's gain times the stiffness sets its bandwidth and stability
``friction_patches``   2-3 patches of higher Coulomb friction (0.4-1.0: a rough or dry zone): the
                       tangential drag loads the position loop and couples into the normal force
``force_bursts``       bursts of an external force along the normal, 0.3-0.8 s long, every 1-3 s
                       (a grinder's kickback, a vibrating fixture), with smooth 50 ms ramps
``force_steps``        2-4 steps of the desired force (a process recipe: 0.5-1.5 x the scenario's
                       force), held between steps
``surface_edges``      1-2 grooves in the surface along the path (planar arm and PUMA only), 0.5-3 mm
                       deep with rounded edges of 2-5 mm: contact is lost over the edge and regained
                       with an impact on the far side
=====================  ==============================================================================

A family's features are scenario entries like the scalar parameters (``info["scenario"]``, held-out
files, ``reset(options={"scenario": {...}})`` can pin them), each a list of records:

========================  ===================================================  =======================
key                       one record (a mapping)                               units
========================  ===================================================  =======================
``stiffness_patches``     ``start``, ``end`` (path), ``stiffness``, ``blend``  m, m, N/m, m
``friction_patches``      ``start``, ``end`` (path), ``friction``, ``blend``   m, m, -, m
``grooves``               ``start``, ``end`` (path), ``depth``, ``edge``       m, m, m, m
``force_bursts``          ``start``, ``duration``, ``force``, ``ramp``         s, s, N, s
``force_steps``           ``time``, ``force``                                  s, N
========================  ===================================================  =======================

The *path coordinate* ``s`` is the tool's position along the trajectory's direction, from the
point the task starts at (0) to the far end of the stroke (``2 A`` for the sinusoids, ``A`` for the
constant-speed stroke); where a record applies in full is ``[start, end]``, and it blends in over
``blend`` (``edge``) before ``start`` and out after ``end`` (raised cosine; stiffness in log scale).
A groove lowers the surface by ``depth`` (the normal tilts with the slope, as on the planar ramp).
A burst pushes along the surface's inward normal (``force`` > 0 presses the tool in), rising and
falling over ``ramp``. A force step sets the desired force from ``time`` on.

The env turns these records into a table over ``s`` (stiffness, friction, height, slope) and two
series over physics steps (burst force, desired force), which both inner loops read
(:func:`terrain_table`, :func:`time_series`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tt_envs import validation as val
from tt_envs.parameters import check_bound

#: Fields of one record of each feature key, with units (in order).
FEATURE_KEYS: dict[str, tuple[tuple[str, str], ...]] = {
    "stiffness_patches": (("start", "m"), ("end", "m"), ("stiffness", "N/m"), ("blend", "m")),
    "friction_patches": (("start", "m"), ("end", "m"), ("friction", "-"), ("blend", "m")),
    "grooves": (("start", "m"), ("end", "m"), ("depth", "m"), ("edge", "m")),
    "force_bursts": (("start", "s"), ("duration", "s"), ("force", "N"), ("ramp", "s")),
    "force_steps": (("time", "s"), ("force", "N")),
}
#: Path features (over s) and time features (over t).
PATH_KEYS = ("stiffness_patches", "friction_patches", "grooves")
#: The field of a path record that holds its transition length.
TRANSITION_FIELD = {"stiffness_patches": "blend", "friction_patches": "blend", "grooves": "edge"}
#: The scenario parameter a patch sets (checked as that parameter is).
PATCH_PARAMETER = {"stiffness_patches": "stiffness", "friction_patches": "friction"}
TIME_KEYS = ("force_bursts", "force_steps")
#: Grid points of the terrain table over the path (0.5 mm apart on a 0.5 m stroke).
TERRAIN_POINTS = 1024
#: Columns of the terrain table.
TERRAIN_COLUMNS = ("stiffness", "friction", "height", "slope")
#: Margin of the terrain table beyond the stroke (m): the tool overshoots the stroke's ends a little.
TERRAIN_MARGIN = 0.05
#: Deepest groove (m): beyond 2 cm a "groove" is a step or a wall, no longer an edge of one surface.
MAX_GROOVE_DEPTH = 0.02
#: Longest blend or edge (m).
MAX_BLEND = 0.2
#: Farthest a path record may lie from the path's start (m): beyond the robots' workspaces.
MAX_PATH = 2.0


class FeatureError(ValueError):
    """A malformed family feature; the message names the key, the record and the value."""


@dataclass(frozen=True)
class FamilyContext:
    """What a family's draw needs to know of the env and of the scenario drawn so far."""

    robot: str
    stroke: float            # m, path length the trajectory covers (2 A or the stroke's travel)
    episode_length: float    # s
    desired_force: float     # N, the scenario's (stationary) desired force
    stiffness: float         # N/m, the env's nominal stiffness (keyword)
    force_limit: float       # N
    max_desired_force: float  # N
    #: stiffness_patches' range, as factors of ``stiffness`` (log-uniform): the env class's
    #: ``patch_stiffness_range``.
    patch_stiffness: tuple[float, float] = (0.25, 8.0)


@dataclass(frozen=True)
class Family:
    """One scenario family: the scenario keys it draws, and the privileged state a schedule oracle reads
    (``TargetTrackEnv.privileged_state()`` key ``feature``). Which robots take it is the robots' own data
    (an env class's ``refused_families``, with the reason; :func:`offered`)."""

    name: str
    doc: str
    keys: tuple[str, ...] = ()
    feature: str = "path"

    def draw(self, rng: np.random.Generator, ctx: FamilyContext) -> dict[str, list[dict[str, float]]]:
        """This family's feature records for one episode (empty for ``stationary``)."""
        return {key: _DRAWS[key](rng, ctx) for key in self.keys}


FAMILIES: dict[str, Family] = {f.name: f for f in (
    Family("stationary", "today's randomisation: parameters drawn per episode and held", feature="path"),
    Family("stiffness_patches", "2-3 patches of another stiffness along the path, blended",
           keys=("stiffness_patches",), feature="stiffness"),
    Family("friction_patches", "2-3 patches of high friction (0.4-1.0) along the path, blended",
           keys=("friction_patches",), feature="friction"),
    Family("force_bursts", "external force bursts along the normal, 0.3-0.8 s every 1-3 s",
           keys=("force_bursts",), feature="burst_force"),
    Family("force_steps", "2-4 steps of the desired force (0.5-1.5 x)", keys=("force_steps",),
           feature="desired_force"),
    Family("surface_edges", "1-2 grooves 0.5-3 mm deep across the path: contact loss and impact",
           keys=("grooves",), feature="surface_height"),
)}


def family_of(randomize: Any) -> str | None:
    """The family name a ``randomize`` keyword selects: ``True`` is ``"stationary"``, a string is a family,
    ``False``/``None``/a dict of ranges select none (no family features)."""
    if randomize is True:
        return "stationary"
    if isinstance(randomize, str):
        if randomize not in FAMILIES:
            raise ValueError(f"randomize={randomize!r} is not allowed; choose True, False, a dict of ranges or a "
                             f"family: {list(FAMILIES)}")
        return randomize
    return None


def offered(robot: str) -> list[str]:
    """The families the robot's env takes, in :data:`FAMILIES` order (its class's ``refused_families`` left out)."""
    from tt_envs.registry import robot as find_robot

    refused = find_robot(robot).env_class().refused_families
    return [name for name in FAMILIES if name not in refused]


def check_family_robot(family: str, robot: str) -> None:
    """Refuse a family the robot's env does not take, with the robot's reason and the families it takes."""
    from tt_envs.registry import robot as find_robot

    reason = find_robot(robot).env_class().refused_families.get(family)
    if reason is not None:
        raise ValueError(f"randomize={family!r} is not available on the {robot} env ({reason}); "
                         f"families here: {offered(robot)}")


# ----------------------------------------------------------------------------- draws
def _slots(rng: np.random.Generator, stroke: float, n: int, width: tuple[float, float],
           blend: tuple[float, float]) -> list[tuple[float, float, float]]:
    """``n`` disjoint (start, end, blend) intervals, one per equal slot of the stroke, each with its
    blends inside its slot (so records never overlap and the start point s = 0 is outside all)."""
    out = []
    slot = stroke / n
    for j in range(n):
        w = float(rng.uniform(*width)) * slot
        b = float(rng.uniform(*blend)) * slot
        free = max(slot - w - 2.0 * b, 0.0)
        start = j * slot + b + float(rng.uniform(0.0, free))
        out.append((start, start + w, b))
    return out


def _draw_stiffness(rng: np.random.Generator, ctx: FamilyContext) -> list[dict[str, float]]:
    n = int(rng.integers(2, 4))
    lo, hi = ctx.patch_stiffness
    return [{"start": s, "end": e, "stiffness": ctx.stiffness * 10.0 ** float(rng.uniform(math.log10(lo),
                                                                                          math.log10(hi))),
             "blend": b} for s, e, b in _slots(rng, ctx.stroke, n, (0.3, 0.5), (0.08, 0.15))]


def _draw_friction(rng: np.random.Generator, ctx: FamilyContext) -> list[dict[str, float]]:
    n = int(rng.integers(2, 4))
    return [{"start": s, "end": e, "friction": float(rng.uniform(0.4, 1.0)), "blend": b}
            for s, e, b in _slots(rng, ctx.stroke, n, (0.3, 0.5), (0.08, 0.15))]


def _draw_grooves(rng: np.random.Generator, ctx: FamilyContext) -> list[dict[str, float]]:
    n = int(rng.integers(1, 3))
    out = []
    for s, e, _ in _slots(rng, ctx.stroke, n, (0.25, 0.5), (0.1, 0.15)):
        edge = float(rng.uniform(0.002, 0.005))
        out.append({"start": s, "end": e, "depth": float(rng.uniform(0.0005, 0.003)), "edge": edge})
    return out


def _draw_bursts(rng: np.random.Generator, ctx: FamilyContext) -> list[dict[str, float]]:
    out = []
    t = float(rng.uniform(0.5, 2.0))
    while True:
        d = float(rng.uniform(0.3, 0.8))
        if t + d > ctx.episode_length - 0.2:
            break
        sign = 1.0 if rng.uniform() < 0.5 else -1.0
        out.append({"start": t, "duration": d, "force": sign * float(rng.uniform(0.2, 0.5)) * ctx.desired_force,
                    "ramp": 0.05})
        t += d + float(rng.uniform(1.0, 3.0))
    return out


def _draw_steps(rng: np.random.Generator, ctx: FamilyContext) -> list[dict[str, float]]:
    n = int(rng.integers(2, 5))
    # n step times in [m, T - m] at least g apart (1.5 s each in a 15 s episode, less in short ones):
    # the gaps above the minimum are a uniform split.
    m = min(1.5, 0.1 * ctx.episode_length)
    g = min(1.5, (ctx.episode_length - 2.0 * m) / (2.0 * n))
    span = ctx.episode_length - 2.0 * m - g * (n - 1)
    cuts = np.sort(rng.uniform(0.0, span, n))
    hi = min(ctx.max_desired_force, 0.5 * ctx.force_limit)
    return [{"time": m + float(c) + g * i,
             "force": float(min(ctx.desired_force * rng.uniform(0.5, 1.5), hi))} for i, c in enumerate(cuts)]


_DRAWS = {"stiffness_patches": _draw_stiffness, "friction_patches": _draw_friction, "grooves": _draw_grooves,
          "force_bursts": _draw_bursts, "force_steps": _draw_steps}


# ----------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class FeatureLimits:
    """The env's limits the features are checked against (``inf``: unchecked)."""

    force_limit: float = math.inf
    max_desired_force: float = math.inf
    episode_length: float = math.inf


def check_feature(key: str, value: Any, limits: FeatureLimits | None = None, *, where: str = "scenario",
                  error: type[Exception] = FeatureError) -> list[dict[str, float]]:
    """A family feature (a list of records) checked and as floats; raise ``error`` naming the record."""
    lim = limits or FeatureLimits()
    label = f"{where} {key}" if where == "scenario" else f"{where}: {key}"
    if key not in FEATURE_KEYS:
        raise error(f"{label}: unknown family feature; allowed: {list(FEATURE_KEYS)}")
    fields_ = FEATURE_KEYS[key]
    names = [f for f, _ in fields_]
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise error(f"{label}={value!r:.80} is not allowed: must be a list of records with keys {names}")
    out: list[dict[str, float]] = []
    for i, rec in enumerate(value):
        at = f"{label}[{i}]"
        if isinstance(rec, Sequence) and not isinstance(rec, (str, bytes)) and len(rec) == len(names):
            rec = dict(zip(names, rec, strict=True))
        if not isinstance(rec, Mapping) or set(rec) != set(names):
            raise error(f"{at}={rec!r:.80} is not allowed: must be a mapping with exactly the keys {names}")
        r = {}
        for f, unit in fields_:
            r[f] = val.real(f"{at}.{f}", rec[f], unit=unit, error=error)
        _check_record(key, r, at, lim, error)
        out.append(r)
    _check_order(key, out, label, error)
    return out


def _check_record(key: str, r: dict[str, float], at: str, lim: FeatureLimits, error: type[Exception]) -> None:
    def refuse(field_: str, allowed: str, reason: str = "") -> None:
        why = f" ({reason})" if reason else ""
        raise error(f"{at}.{field_}={r[field_]!r} is not allowed: must be {allowed}{why}")

    if key in PATH_KEYS:
        if abs(r["start"]) > MAX_PATH:
            refuse("start", f"within +-{MAX_PATH:g} m of the path's start", "beyond every robot's workspace")
        if not r["end"] > r["start"]:
            refuse("end", f"> start={r['start']:g} m")
        if r["end"] > MAX_PATH:
            refuse("end", f"<= {MAX_PATH:g} m", "beyond every robot's workspace")
        width = TRANSITION_FIELD[key]
        if not 0.0 < r[width] <= MAX_BLEND:
            refuse(width, f"> 0 and <= {MAX_BLEND:g} m", "a physical transition has a length; an instantaneous "
                   "change at the same surface height would put the tool deep into a stiff material at once")
    if key in PATCH_PARAMETER:
        name = PATCH_PARAMETER[key]
        check_bound(name, r[name], where=at, error=error)
    if key == "grooves" and not 0.0 < r["depth"] <= MAX_GROOVE_DEPTH:
        refuse("depth", f"> 0 and <= {MAX_GROOVE_DEPTH:g} m", "a deeper recess is a step or a wall, not an edge")
    if key == "force_bursts":
        if r["start"] < 0.0 or r["start"] >= lim.episode_length:
            refuse("start", f">= 0 and < episode_length={lim.episode_length:g} s")
        if r["duration"] <= 0.0:
            refuse("duration", "> 0 s")
        if not 0.0 <= r["ramp"] <= 0.5 * r["duration"]:
            refuse("ramp", f">= 0 and <= duration / 2 = {0.5 * r['duration']:g} s")
        if abs(r["force"]) >= lim.force_limit:
            refuse("force", f"between -{lim.force_limit:g} and {lim.force_limit:g} N (|force| < force_limit)",
                   "a burst that large ends the episode at the force limit by itself")
    if key == "force_steps":
        if not 0.0 < r["time"] < lim.episode_length:
            refuse("time", f"> 0 and < episode_length={lim.episode_length:g} s")
        if not 0.0 < r["force"] < lim.force_limit:
            refuse("force", f"> 0 and < force_limit={lim.force_limit:g} N", "the tool must press, and holding a force "
                   "at the force limit ends the episode")
        if r["force"] > lim.max_desired_force:
            refuse("force", f"<= {lim.max_desired_force:g} N", "about what the motors can push along the normal")


def _check_order(key: str, recs: list[dict[str, float]], label: str, error: type[Exception]) -> None:
    """Records sorted and disjoint (path records with their blends, bursts with their durations)."""
    for i in range(1, len(recs)):
        a, b = recs[i - 1], recs[i]
        if key in PATH_KEYS:
            w = TRANSITION_FIELD[key]
            if b["start"] - b[w] < a["end"] + a[w]:
                raise error(f"{label}[{i}]: start - {w} = {b['start'] - b[w]:g} m overlaps record {i - 1} "
                            f"(end + {w} = {a['end'] + a[w]:g} m); allowed: sorted, disjoint records")
        elif key == "force_bursts":
            if b["start"] < a["start"] + a["duration"]:
                raise error(f"{label}[{i}]: start={b['start']:g} s is inside burst {i - 1} (until "
                            f"{a['start'] + a['duration']:g} s); allowed: sorted, disjoint bursts")
        elif b["time"] <= a["time"]:
            raise error(f"{label}[{i}]: time={b['time']:g} s must be after the step before ({a['time']:g} s)")


# ----------------------------------------------------------------------------- what the loops read
def _smooth_weight(s: np.ndarray, start: float, end: float, blend: float) -> np.ndarray:
    """1 on [start, end], 0 beyond the blends, raised-cosine in between."""
    w = np.zeros_like(s)
    w[(s >= start) & (s <= end)] = 1.0
    up = (s > start - blend) & (s < start)
    w[up] = 0.5 * (1.0 - np.cos(np.pi * (s[up] - (start - blend)) / blend))
    down = (s > end) & (s < end + blend)
    w[down] = 0.5 * (1.0 + np.cos(np.pi * (s[down] - end) / blend))
    return w


def terrain_grid(stroke: float, n: int = TERRAIN_POINTS) -> tuple[float, float]:
    """(s0, ds) of the table: the stroke with a margin on both sides."""
    s0 = -TERRAIN_MARGIN
    return s0, (stroke + 2.0 * TERRAIN_MARGIN) / (n - 1)


def terrain_table(scenario: Mapping[str, Any], s0: float, ds: float, out: np.ndarray) -> bool:
    """Fill ``out`` (points x 4: stiffness, friction, height, slope over s) from the scenario's
    stiffness, friction and path features; returns whether any path feature is present."""
    n = out.shape[0]
    s = s0 + ds * np.arange(n)
    k0, mu0 = float(scenario["stiffness"]), float(scenario["friction"])
    logk = np.full(n, math.log(k0))
    mu = np.full(n, mu0)
    h = np.zeros(n)
    on = False
    for r in scenario.get("stiffness_patches") or ():
        w = _smooth_weight(s, r["start"], r["end"], r["blend"])
        logk += w * (math.log(r["stiffness"]) - math.log(k0))
        on = True
    for r in scenario.get("friction_patches") or ():
        w = _smooth_weight(s, r["start"], r["end"], r["blend"])
        mu += w * (r["friction"] - mu0)
        on = True
    for r in scenario.get("grooves") or ():
        h -= r["depth"] * _smooth_weight(s, r["start"], r["end"], r["edge"])
        on = True
    out[:, 0] = np.exp(logk)
    out[:, 1] = mu
    out[:, 2] = h
    out[:, 3] = np.gradient(h, ds)
    return on


def time_series(scenario: Mapping[str, Any], dt: float, out: np.ndarray) -> bool:
    """Fill ``out`` (physics steps x 2: burst force along the normal, desired force) from the
    scenario's time features; returns whether any is present. Step ``k`` is time ``k dt``."""
    n = out.shape[0]
    t = dt * np.arange(n)
    burst = np.zeros(n)
    for r in scenario.get("force_bursts") or ():
        a, d, ramp = r["start"], r["duration"], r["ramp"]
        inside = (t >= a) & (t <= a + d)
        w = np.zeros(n)
        w[inside] = 1.0
        if ramp > 0:
            up = inside & (t < a + ramp)
            w[up] = 0.5 * (1.0 - np.cos(np.pi * (t[up] - a) / ramp))
            down = inside & (t > a + d - ramp)
            w[down] = 0.5 * (1.0 - np.cos(np.pi * (a + d - t[down]) / ramp))
        burst += r["force"] * w
    fd = np.full(n, float(scenario["desired_force"]))
    for r in scenario.get("force_steps") or ():
        fd[t >= r["time"] - 1e-12] = r["force"]
    out[:, 0] = burst
    out[:, 1] = fd
    return bool(scenario.get("force_bursts") or scenario.get("force_steps"))
