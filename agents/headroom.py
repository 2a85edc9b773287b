"""``tt-headroom``: the headroom map. Where does a within-episode gain schedule beat the best constant gains?

    tt-headroom run --robots planar puma --families stationary --budget 8192 --out results/headroom
    tt-headroom run --robots planar --budget 16 --per-trial 2 --first 2 --oracle-trials 4 --schedule-trials 4
    tt-headroom agent --robot puma --family stationary --results results/heldout-puma/results.json
    tt-headroom report --out results/headroom          # table + figure from the JSON only (make eval)

One *cell* is (robot, scenario family). Costs are held-out mean episode costs (``episode_metrics["cost"]``
= -return) on the cell's held-out set (``tt_envs.scenarios.load_heldout("ROBOT")`` for ``stationary``,
``"ROBOT-FAMILY"`` otherwise), each episode run as ``tt-eval --suite heldout-ROBOT`` runs it: the
scenario pinned, reset seed ``--eval-seed + index``. A cell computes:

1. **best_constant**: ONE constant gain vector per law (HC ``hybrid`` and TT ``target_tracking``) found
   on *training* scenarios only (the family's ``randomize`` draws, seeds from tt-tune's stream minus
   every seed the held-out set was drawn with or is evaluated with), then run on the held-out set.
   The search is over log10 multipliers ``m`` in ``[-D, D]`` (``--gain-decades D``, default 2) around
   the env's nominal (paper) gains, each trial the mean cost of the same ``M`` training scenarios
   (``--per-trial``; common random numbers). ``--budget`` episodes per law (the budget of the agent
   it is compared with): ``--coarse-fraction`` of them on a Latin hypercube over the box plus the
   nominal point, the rest on CMA-ES (the ``cmaes`` package) restarted ``--restarts`` times from the
   best distinct coarse points whose episodes all ended without a penalty (stable starts, so the
   cliff of force-limit episodes, each costing more than any finished one, cannot stall it;
   distinct = at least
   ``--min-distance`` decades apart in some gain). A restart that converges early hands its budget
   on; after the planned restarts, any budget left restarts from the best point. If a gain of the
   best point lies within 0.1 decade of the box's edge, the law's search is run again with
   ``D + --widen-step`` (up to ``--max-widen`` times); an edge that remains is flagged. The cell's
   best_constant is the law with the lower mean cost on 16 *validation* scenarios of the training
   distribution (seeds disjoint from training and held-out; the held-out set picks nothing: a search's
   own objective is optimistic, and on the platform HC's best on 6 training scenarios tripped the force
   limit on 3 of 20 held-out ones while TT's did not);
   both laws' held-out costs are reported. Convergence: best-so-far objective against episodes, per
   stage and restart, and the spread of the restarts' final values.
2. **oracle_constant**: for each of the first ``--first`` held-out scenarios, CMA-ES over the same
   gains of the best law ON that scenario's held-out episode (``--oracle-trials`` episodes),
   warm-started at (and including) the best constant: an upper bound for any policy that holds its
   gains, never a method.
3. **oracle_schedule**: privileged within-episode schedule, ``log10(K/K0) = c + s * feature(state)``
   per gain, read every agent step (``agent_dt`` 0.02 s, ``action_mode="gains"``; the action is
   ``clip((c + s f) / D, -1, 1)``) from ``env.unwrapped.privileged_state()`` through the family's
   feature (:data:`FEATURES`); ``c, s`` tuned per scenario by CMA-ES (``--schedule-trials``
   episodes) warm-started at the scenario's oracle constant with ``s = 0``. Per scenario the value
   is ``min(schedule, oracle_constant)``, so it never exceeds the constant oracle. ``s`` is searched
   as ``s * scale`` in ``[-D, D]`` (``scale``: the feature's typical size). For a binary feature
   ``c + s f`` *is* the two-level schedule (``c_off = c``, ``c_on = c + s``).
4. **floor** (per scenario, then the mean): what the available information cannot remove:

   * the t = 0 row, exactly: the reward integrates the log from row 0, the state at t = 0 before
     any torque acts, so ``dt (w_x ||S X_e(0)|| / x_scale + w_f ||(I-S) F_e(0)|| / f_scale)`` is
     paid by every controller (read from one physics step of the env; the initial force is the
     surface's penetration force, the initial position error the trajectory's start gap);
   * the sensor bias, every later row: the law sees only ``F + b`` and the bias is not identifiable
     from the reading (an unknown surface offset shifts it the same way), so a controller that
     holds its reading at the desired force leaves ``|b|`` (times sqrt of the force axes) of true
     force error: ``w_f |b| sqrt(n_f) (N - 1) dt / f_scale``. This is the floor of regulating the
     reading perfectly, not a bound on every controller: one with a steady-state offset of just
     ``-b`` would pass it by luck; no gains can *know* to do that.

   Not included (not provable here without a dynamics bound): the force's rise from the initial
   contact and the initial position gap's closing under the torque limits (a bound needs the
   arm's largest tool acceleration; for the arms it is milliseconds, ~1e-3 of cost; the Stewart
   platform starts a trajectory amplitude off its path, so its true floor is higher), sensor noise
   passed by a finite-bandwidth loop, and a desired-force step's transient.
5. **headroom** = ``(bc - os) / bc`` and ``headroom_above_floor`` = ``(bc - os) / (bc - floor)``, with
   ``bc``, ``os`` and ``floor`` the means over the SAME first ``--first`` scenarios (``best_constant``
   itself is the mean over the whole held-out set; ``best_constant_first`` is the one used here).

Output (``--out``, default ``results/headroom``): ``cells/ROBOT-FAMILY.json`` per cell (written
atomically as soon as the cell is done; a done cell is skipped unless ``--overwrite``), the map
``headroom.json`` (one row per cell: ``robot, family, best_constant, oracle_constant, oracle_schedule,
floor, headroom, agent`` and more), ``headroom.md`` and ``headroom.png``. ``agent`` is null until
``tt-headroom agent`` reads a ``tt-eval --suite heldout-...`` result (its ``--method``, default
``trained``) into the cell.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError
from tt_envs.families import FAMILIES
from tt_envs.scenarios import heldout_name

LAWS = ("hybrid", "target_tracking")
LAW_SHORT = {"hybrid": "HC", "target_tracking": "TT"}
#: A gain this close (decades) to the box's edge counts as "on the edge".
EDGE_DECADES = 0.1
#: The schedule oracle's agent step (s).
SCHEDULE_AGENT_DT = 0.02
DEFAULT_OUT = Path("results/headroom")
MAP_FIELDS = ("robot", "family", "best_constant", "oracle_constant", "oracle_schedule", "floor", "headroom", "agent")


# ------------------------------------------------------------------ families and features
def randomize_value(family: str) -> Any:
    return True if family == "stationary" else family


def _travel(env: Any) -> float:
    """The trajectory's travel along its axis (``TargetTrackEnv.stroke_length``), never 0."""
    base = env.unwrapped
    amp, _ = base.trajectory.amplitude_period()
    return max(base.stroke_length(amp), 1e-9)


def _nominal(env: Any, name: str) -> float:
    return float(env.unwrapped.nominal_scenario[name])


@dataclass(frozen=True)
class FeatureSpec:
    """How the schedule oracle reads one family's privileged state: ``fn(state, env) -> float``;
    ``scale`` is the feature's typical size (the slope is searched as ``s * scale`` in ``[-D, D]``)."""

    family: str
    fn: Callable[[Mapping[str, float], Any], float]
    scale: float
    binary: bool
    doc: str


FEATURES: dict[str, FeatureSpec] = {f.family: f for f in (
    FeatureSpec("stationary", lambda s, env: s["path"] / _travel(env), 1.0, False,
                "path / travel: the pose along the stroke, 0 at the start"),
    FeatureSpec("stiffness_patches", lambda s, env: math.log10(max(s["stiffness"], 1e-9) / _nominal(env, "stiffness")),
                0.5, False, "log10(stiffness / nominal stiffness) under the tool"),
    FeatureSpec("friction_patches", lambda s, env: s["friction"], 0.5, False, "friction coefficient under the tool"),
    FeatureSpec("force_bursts", lambda s, env: 1.0 if abs(s["burst_force"]) > 0.0 else 0.0, 1.0, True,
                "1 while a disturbance burst acts, else 0"),
    FeatureSpec("force_steps", lambda s, env: s["desired_force"] / _nominal(env, "desired_force") - 1.0, 0.5, False,
                "desired force / nominal desired force - 1"),
    FeatureSpec("surface_edges", lambda s, env: 1.0 if s["surface_height"] < 0.0 else 0.0, 1.0, True,
                "1 inside a groove or past an edge (surface_height < 0), else 0"),
)}


def state_reader(env: Any) -> Callable[[], Mapping[str, float]]:
    """After ``reset``: a ``() -> dict`` of the privileged state now (``TargetTrackEnv.privileged_state``)."""
    return env.unwrapped.privileged_state


# ------------------------------------------------------------------ episodes (in this process or a pool)
@dataclass(frozen=True)
class EpisodeTask:
    """One episode: ``x`` = log10 multipliers (constant), or ``c`` then ``s * scale`` (schedule)."""

    env_id: str
    env_kwargs_json: str  # sorted JSON: hashable, picklable, the env cache's key
    kind: str  # "constant" or "schedule"
    x: tuple[float, ...]
    seed: int
    scenario: tuple[tuple[str, float], ...] | None = None  # pinned (held-out) scenario
    family: str = "stationary"


@dataclass(frozen=True)
class EpisodeResult:
    cost: float
    penalised: bool  # the episode ended at the force limit or diverged


_ENVS: dict[tuple[str, str], Any] = {}


def _env_for(task: EpisodeTask) -> Any:
    key = (task.env_id, task.env_kwargs_json)
    env = _ENVS.get(key)
    if env is None:
        import gymnasium as gym

        import tt_envs  # noqa: F401  (registers the ids in a worker process)

        env = _ENVS[key] = gym.make(task.env_id, **json.loads(task.env_kwargs_json))
    return env


def run_task(task: EpisodeTask) -> EpisodeResult:
    env = _env_for(task)
    base = env.unwrapped
    decades = float(base.gain_decades)
    n = len(base.action_gains)
    options = None if task.scenario is None else {"scenario": dict(task.scenario)}
    env.reset(seed=int(task.seed), options=options)
    x = np.asarray(task.x, dtype=float)
    if task.kind == "constant":
        action = np.clip(x / decades, -1.0, 1.0)
        schedule = None
    else:
        spec = FEATURES[task.family]
        c, s = x[:n], x[n:] / spec.scale
        read = state_reader(env)
        schedule = (c, s, spec, read)
    total, info = 0.0, {}
    while True:
        if schedule is not None:
            c, s, spec, read = schedule
            f = float(spec.fn(read(), env))
            action = np.clip((c + s * f) / decades, -1.0, 1.0)
        _, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if terminated or truncated:
            break
    metrics = info.get("episode_metrics", {})
    cost = float(metrics.get("cost", -total))
    ended_early = bool(metrics.get("diverged", 0.0) or metrics.get("force_limit_exceeded", 0.0))
    return EpisodeResult(cost if math.isfinite(cost) else 1e12, ended_early)


class Runner:
    """Runs lists of episodes, here or in a pool of ``workers`` processes (each caches its envs)."""

    def __init__(self, workers: int = 1):
        self.workers = workers
        self.pool = None
        if workers > 1:
            import multiprocessing as mp

            self.pool = mp.get_context("forkserver").Pool(workers)

    def run(self, tasks: Sequence[EpisodeTask]) -> list[EpisodeResult]:
        if self.pool is not None and len(tasks) > 1:
            return list(self.pool.map(run_task, tasks, chunksize=max(1, len(tasks) // (4 * self.workers))))
        return [run_task(t) for t in tasks]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None


def kwargs_json(kwargs: Mapping[str, Any]) -> str:
    return json.dumps(dict(kwargs), sort_keys=True)


# ------------------------------------------------------------------ search records
@dataclass
class Curve:
    """Best-so-far objective against the episodes used, for one stage or restart."""

    stage: str
    episodes: list[int] = field(default_factory=list)
    best: list[float] = field(default_factory=list)
    start: list[float] | None = None  # restart: its start point
    final: float | None = None  # best objective the stage itself reached
    trials: int = 0
    stopped_early: bool = False

    def add(self, episodes: int, best: float) -> None:
        self.episodes.append(int(episodes))
        self.best.append(float(best))


@dataclass
class SearchState:
    """The trials of one search: every point evaluated, its objective and whether a penalty occurred."""

    per_trial: int  # episodes per trial
    xs: list[np.ndarray] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    penalised: list[bool] = field(default_factory=list)
    curves: list[Curve] = field(default_factory=list)

    @property
    def episodes(self) -> int:
        return len(self.values) * self.per_trial

    @property
    def best_index(self) -> int:
        return int(np.argmin(self.values))

    @property
    def best_value(self) -> float:
        return float(self.values[self.best_index]) if self.values else math.inf


Objective = Callable[[list[np.ndarray]], list[tuple[float, bool]]]


def latin_hypercube(n: int, dim: int, lo: float, hi: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` points, one per stratum in every coordinate (random permutations, jitter inside strata)."""
    u = (np.stack([rng.permutation(n) for _ in range(dim)], axis=1) + rng.random((n, dim))) / n
    return lo + (hi - lo) * u


def _evaluate(state: SearchState, objective: Objective, points: list[np.ndarray], curve: Curve,
              bar: Any = None) -> None:
    for x, (v, pen) in zip(points, objective(points), strict=True):
        state.xs.append(np.array(x, dtype=float))
        state.values.append(float(v))
        state.penalised.append(bool(pen))
        curve.trials += 1
        curve.final = v if curve.final is None else min(curve.final, v)
        curve.add(state.episodes, state.best_value)
    if bar is not None:
        bar.update(len(points) * state.per_trial)
        bar.set_postfix(best=f"{state.best_value:.4g}", refresh=False)


def cma_run(state: SearchState, objective: Objective, x0: np.ndarray, sigma0: float, lo: float, hi: float,
            n_trials: int, seed: int, stage: str, bar: Any = None) -> Curve:
    """CMA-ES from ``x0`` for at most ``n_trials`` trials (a partial last generation is evaluated, not
    told). Stops early when the strategy converges (``should_stop``)."""
    from cmaes import CMA

    dim = x0.size
    curve = Curve(stage, start=[float(v) for v in x0])
    state.curves.append(curve)
    bounds = np.array([[lo, hi]] * dim, dtype=float)
    opt = CMA(mean=np.clip(x0, lo + 1e-9, hi - 1e-9), sigma=sigma0, bounds=bounds, seed=seed)
    left = n_trials
    while left > 0:
        if opt.should_stop():
            curve.stopped_early = True
            break
        k = min(opt.population_size, left)
        points = [opt.ask() for _ in range(k)]
        n0 = len(state.values)
        _evaluate(state, objective, points, curve, bar)
        left -= k
        if k == opt.population_size:
            opt.tell([(p, state.values[n0 + i]) for i, p in enumerate(points)])
    return curve


def distinct_starts(state: SearchState, k: int, min_distance: float) -> list[int]:
    """Indices of up to ``k`` best trials without a penalised episode, pairwise at least ``min_distance``
    decades apart in some gain (Chebyshev); penalised ones only if no stable one exists."""
    order = sorted(range(len(state.values)), key=lambda i: state.values[i])
    stable = [i for i in order if not state.penalised[i]] or order
    chosen: list[int] = []
    for i in stable:
        if all(np.max(np.abs(state.xs[i] - state.xs[j])) >= min_distance for j in chosen):
            chosen.append(i)
        if len(chosen) == k:
            break
    return chosen


# ------------------------------------------------------------------ settings and cells
@dataclass(frozen=True)
class HeadroomSettings:
    """Everything a cell's numbers depend on (stored in each cell file)."""

    budget: int  # episodes per law for best_constant
    per_trial: int  # M training scenarios per trial (the same M for every trial)
    gain_decades: float
    coarse_fraction: float
    restarts: int
    min_distance: float
    sigma0: float  # CMA-ES step of the best-constant restarts (decades)
    max_widen: int
    widen_step: float
    first: int  # oracle scenarios
    oracle_trials: int
    schedule_trials: int
    oracle_sigma: float
    seed: int
    eval_seed: int
    laws: tuple[str, ...] = LAWS
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # overrides of the held-out set's keywords

    @property
    def trials(self) -> int:
        return self.budget // self.per_trial


@dataclass(frozen=True)
class Cell:
    robot: str
    family: str
    env_id: str
    heldout: Any  # tt_envs.scenarios.HeldoutSet

    @property
    def heldout_seed(self) -> int | None:
        """The seed the held-out scenarios were drawn with (the file's ``seed``)."""
        return self.heldout.seed

    @property
    def name(self) -> str:
        return f"{self.robot}-{self.family}"

    def forbidden_seeds(self, eval_seed: int) -> set[int]:
        """Seeds the training stream must not use: those the held-out scenarios were drawn with and
        those their episodes run with."""
        n = len(self.heldout.scenarios)
        out = {eval_seed + i for i in range(n)}
        if self.heldout_seed is not None:
            out |= {self.heldout_seed + i for i in range(n)}
        return out


def make_cells(robots: Sequence[str], fams: Sequence[str]) -> list[Cell]:
    """The cells asked for (families that do not apply to a robot are left out); raises ConfigError."""
    from tt_envs.scenarios import ROBOT_ENV_IDS, load_heldout

    known = FAMILIES
    for r in robots:
        if r not in ROBOT_ENV_IDS:
            raise ConfigError(f"--robots: robot={r!r} is not allowed; choose from {list(ROBOT_ENV_IDS)}")
    for f in fams:
        if f not in known:
            raise ConfigError(f"--families: family={f!r} is not allowed; choose from {list(known)}")
        if f not in FEATURES:
            raise ConfigError(f"--families: family={f!r} has no schedule feature in agents.headroom.FEATURES "
                              f"(known: {list(FEATURES)})")
    cells = []
    for r in robots:
        for f in fams:
            if r not in tuple(known[f].robots):
                continue
            try:
                hs = load_heldout(heldout_name(r, f))
            except ValueError as exc:  # ScenarioError
                raise ConfigError(f"cell {r}-{f}: no held-out set {heldout_name(r, f)!r}: {exc}") from None
            if hs.env_id != ROBOT_ENV_IDS[r]:
                raise ConfigError(f"cell {r}-{f}: held-out set {hs.name!r} is for {hs.env_id}, not {ROBOT_ENV_IDS[r]}")
            cells.append(Cell(r, f, hs.env_id, hs))
    if not cells:
        raise ConfigError(f"no cell: none of the families {list(fams)} applies to the robots {list(robots)}")
    return cells


def training_seeds(cell: Cell, settings: HeadroomSettings) -> list[int]:
    """``M`` seeds of tt-tune's stream of ``--seed``, skipping the held-out set's seeds."""
    from agents.tune import training_seeds as stream

    bad = cell.forbidden_seeds(settings.eval_seed)
    n = settings.per_trial
    seeds = [s for s in stream(settings.seed, n + len(bad)) if s not in bad]
    return seeds[:n]


#: Validation scenarios per law (training distribution; seeds disjoint from training and held-out).
VALIDATION_EPISODES = 16


def validation_seeds(cell: Cell, settings: HeadroomSettings) -> list[int]:
    """Seeds of a second stream (``--seed + 7919``) that avoid the training and held-out seeds: the law
    is chosen on these, so that a gain vector that only the few training scenarios leave stable is not
    picked (a search's own objective is an optimistic estimate of its point)."""
    from agents.tune import training_seeds as stream

    bad = cell.forbidden_seeds(settings.eval_seed) | set(training_seeds(cell, settings))
    n = VALIDATION_EPISODES
    return [s for s in stream(settings.seed + 7919, n + len(bad)) if s not in bad][:n]


def validate_law(cell: Cell, settings: HeadroomSettings, ls: Any, runner: Any) -> None:
    """The law's best constant on the validation scenarios (its mean cost and penalised episodes)."""
    kw = train_kwargs(cell, settings, ls.law, ls.gain_decades)
    key = kwargs_json(kw)
    res = runner.run([EpisodeTask(cell.env_id, key, "constant", tuple(ls.log10_multipliers), s)
                      for s in validation_seeds(cell, settings)])
    ls.validation_costs = [r.cost for r in res]
    ls.validation_early = [r.penalised for r in res]


def _base_kwargs(cell: Cell, settings: HeadroomSettings, law: str, decades: float) -> dict[str, Any]:
    kw = dict(cell.heldout.env_kwargs)
    kw.update(settings.env_kwargs)
    kw.update(controller=law, action_mode="gains", gain_decades=float(decades))
    kw.pop("randomize", None)
    return kw


def episode_length(env_id: str, kwargs: Mapping[str, Any]) -> float:
    from agents.envs import env_properties

    return env_properties(env_id, kwargs)["episode_length"]


def train_kwargs(cell: Cell, settings: HeadroomSettings, law: str, decades: float) -> dict[str, Any]:
    kw = _base_kwargs(cell, settings, law, decades)
    kw["agent_dt"] = episode_length(cell.env_id, kw)  # one decision per episode
    kw["randomize"] = randomize_value(cell.family)
    return kw


def eval_kwargs(cell: Cell, settings: HeadroomSettings, law: str, decades: float, *, schedule: bool = False
                ) -> dict[str, Any]:
    kw = _base_kwargs(cell, settings, law, decades)
    kw["agent_dt"] = SCHEDULE_AGENT_DT if schedule else episode_length(cell.env_id, kw)
    return kw


def _scenario_items(cell: Cell, i: int) -> tuple[tuple[str, float], ...]:
    return tuple(sorted(cell.heldout.options(i)["scenario"].items()))


# ------------------------------------------------------------------ stage 1: best constant
@dataclass
class LawSearch:
    """One law's best-constant search (possibly several attempts with a widened box)."""

    law: str
    gain_names: list[str]
    nominal_gains: dict[str, float]
    gain_decades: float
    log10_multipliers: list[float]
    objective: float  # training mean cost of the best point
    episodes: int  # of the final attempt
    episodes_all_attempts: int
    attempts: list[dict[str, Any]]
    edge: list[str]  # gains still within EDGE_DECADES of the box's edge
    heldout_costs: list[float] = field(default_factory=list)
    validation_costs: list[float] = field(default_factory=list)
    heldout_penalised: int = 0
    heldout_early: list[bool] = field(default_factory=list)  # per episode: ended at the force limit or diverged
    validation_early: list[bool] = field(default_factory=list)

    @property
    def gains(self) -> dict[str, float]:
        return {g: self.nominal_gains[g] * 10.0 ** m for g, m in zip(self.gain_names, self.log10_multipliers,
                                                                     strict=True)}

    @property
    def heldout_mean(self) -> float:
        return float(np.mean(self.heldout_costs)) if self.heldout_costs else math.nan


def _progress(total: int, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="ep", disable=quiet, dynamic_ncols=True,
                mininterval=0.2 if sys.stderr.isatty() else 10.0)


def search_constant(cell: Cell, settings: HeadroomSettings, law: str, decades: float, runner: Runner, *,
                    quiet: bool = True, attempt: int = 0, carry: Sequence[np.ndarray] = ()
                    ) -> tuple[SearchState, list[str], dict[str, float]]:
    """One attempt: coarse Latin hypercube (+ the nominal point and ``carry``: a narrower attempt's best,
    so that a widened search, on the same scenarios, can only improve on it) then CMA-ES restarts.
    Returns the state, gain names and nominal gains."""
    from agents.envs import env_properties

    kw = train_kwargs(cell, settings, law, decades)
    props = env_properties(cell.env_id, kw)
    names, dim = list(props["action_gains"]), len(props["action_gains"])
    seeds = training_seeds(cell, settings)
    key = kwargs_json(kw)

    def objective(points: list[np.ndarray]) -> list[tuple[float, bool]]:
        tasks = [EpisodeTask(cell.env_id, key, "constant", tuple(float(v) for v in x), s) for x in points
                 for s in seeds]
        res = runner.run(tasks)
        m = len(seeds)
        out = []
        for j in range(len(points)):
            chunk = res[j * m:(j + 1) * m]
            out.append((float(np.mean([r.cost for r in chunk])), any(r.penalised for r in chunk)))
        return out

    state = SearchState(per_trial=len(seeds))
    total = settings.trials
    rng = np.random.default_rng([settings.seed, attempt, LAWS.index(law)])
    n_coarse = max(1, min(total, round(settings.coarse_fraction * total)))
    bar = _progress(total * len(seeds), f"{cell.name} {LAW_SHORT[law]} D={decades:g}", quiet)
    try:
        coarse = Curve("coarse")
        state.curves.append(coarse)
        fixed = [np.zeros(dim), *(np.asarray(c, dtype=float) for c in carry)][:n_coarse]
        points = fixed + list(latin_hypercube(n_coarse - len(fixed), dim, -decades, decades, rng))
        _evaluate(state, objective, points, coarse, bar)
        starts = distinct_starts(state, settings.restarts, settings.min_distance)
        k = 0
        while len(state.values) < total:
            left = total - len(state.values)
            planned_left = max(1, len(starts) - k)
            n = left // planned_left if k < len(starts) else left
            n = max(1, n)
            x0 = state.xs[starts[k]] if k < len(starts) else state.xs[state.best_index]
            curve = cma_run(state, objective, x0, settings.sigma0, -decades, decades, n,
                            seed=int(rng.integers(2**31)), stage=f"restart{k}", bar=bar)
            k += 1
            if curve.trials == 0 and k > len(starts):  # converged before a trial: nothing left to learn
                break
    finally:
        bar.close()
    return state, names, dict(props["nominal_gains"])


def edge_gains(x: np.ndarray, names: Sequence[str], decades: float) -> list[str]:
    return [n for n, v in zip(names, x, strict=True) if decades - abs(float(v)) < EDGE_DECADES]


def search_summary(state: SearchState, decades: float, names: Sequence[str]) -> dict[str, Any]:
    restarts = [c for c in state.curves if c.stage.startswith("restart")]
    finals = [c.final for c in restarts if c.final is not None]
    best = state.xs[state.best_index]
    return {
        "gain_decades": decades, "episodes": state.episodes, "trials": len(state.values),
        "best_objective": state.best_value, "best_log10_multipliers": [float(v) for v in best],
        "edge": edge_gains(best, names, decades),
        # Per gain: decades between the best point and the nearer edge of the box (< EDGE_DECADES: on the edge).
        "edge_distance": {n: float(decades - abs(float(v))) for n, v in zip(names, best, strict=True)},
        "penalised_trials": int(sum(state.penalised)),
        "restart_finals": finals,
        "restart_spread": {"min": min(finals), "max": max(finals), "std": float(np.std(finals))} if finals else None,
        "curves": [asdict(c) for c in state.curves],
    }


def best_constant_for_law(cell: Cell, settings: HeadroomSettings, law: str, runner: Runner, *, quiet: bool
                          ) -> LawSearch:
    decades = settings.gain_decades
    attempts: list[dict[str, Any]] = []
    for attempt in range(settings.max_widen + 1):
        carry = [np.array(attempts[-1]["best_log10_multipliers"])] if attempts else []
        state, names, nominal = search_constant(cell, settings, law, decades, runner, quiet=quiet, attempt=attempt,
                                                carry=carry)
        summary = search_summary(state, decades, names)
        attempts.append(summary)
        if not summary["edge"] or attempt == settings.max_widen:
            break
        if not quiet:
            print(f"tt-headroom: {cell.name} {LAW_SHORT[law]}: {summary['edge']} within {EDGE_DECADES} decade of "
                  f"the +-{decades:g} box; widening to +-{decades + settings.widen_step:g}", file=sys.stderr)
        decades += settings.widen_step
    final = attempts[-1]
    return LawSearch(law=law, gain_names=names, nominal_gains=nominal, gain_decades=decades,
                     log10_multipliers=final["best_log10_multipliers"], objective=final["best_objective"],
                     episodes=final["episodes"], episodes_all_attempts=sum(a["episodes"] for a in attempts),
                     attempts=attempts, edge=final["edge"])


def evaluate_heldout(cell: Cell, settings: HeadroomSettings, ls: LawSearch, runner: Runner) -> None:
    """The law's best constant on every held-out scenario (tt-eval's seeding)."""
    kw = eval_kwargs(cell, settings, ls.law, ls.gain_decades)
    key = kwargs_json(kw)
    tasks = [EpisodeTask(cell.env_id, key, "constant", tuple(ls.log10_multipliers), settings.eval_seed + i,
                         _scenario_items(cell, i)) for i in range(len(cell.heldout.scenarios))]
    res = runner.run(tasks)
    ls.heldout_costs = [r.cost for r in res]
    ls.heldout_early = [r.penalised for r in res]
    ls.heldout_penalised = sum(r.penalised for r in res)


# ------------------------------------------------------------------ stages 2 and 3: the oracles
@dataclass
class OracleRow:
    """One held-out scenario: the best constant, the oracles and the floor on its episode."""

    index: int
    name: str
    seed: int
    best_constant: float
    oracle_constant: float
    oracle_constant_log10: list[float]
    schedule_search: float  # best schedule found (before the min with the constant oracle)
    oracle_schedule: float  # min(schedule_search, oracle_constant)
    schedule_c: list[float]
    schedule_s: list[float]
    schedule_improved: bool
    floor: float
    floor_terms: dict[str, float]
    oracle_curve: dict[str, Any]
    schedule_curve: dict[str, Any]


def _single_episode_objective(runner: Runner, cell: Cell, kw_key: str, kind: str, seed: int, scenario: Any
                              ) -> Objective:
    def objective(points: list[np.ndarray]) -> list[tuple[float, bool]]:
        res = runner.run([EpisodeTask(cell.env_id, kw_key, kind, tuple(float(v) for v in x), seed, scenario,
                                      cell.family) for x in points])
        return [(r.cost, r.penalised) for r in res]

    return objective


def tune_single(objective: Objective, x0: np.ndarray, decades: float, n_trials: int, sigma: float, seed: int,
                stage: str, bar: Any = None) -> SearchState:
    """Warm start ``x0`` evaluated first, then CMA-ES (restarted from the best when it converges)."""
    state = SearchState(per_trial=1)
    warm = Curve("warm_start")
    state.curves.append(warm)
    _evaluate(state, objective, [x0], warm, bar)
    k = 0
    while len(state.values) < n_trials:
        curve = cma_run(state, objective, state.xs[state.best_index], sigma, -decades, decades,
                        n_trials - len(state.values), seed=seed + k, stage=f"{stage}{k}", bar=bar)
        k += 1
        if curve.trials == 0:  # converged before a trial
            break
    return state


def floor_of(cell: Cell, settings: HeadroomSettings, law: str, decades: float, i: int) -> tuple[float, dict]:
    """The floor of held-out scenario ``i`` (module docstring, item 4): the t = 0 row exactly (one physics
    step of the Python loop: the row is logged before any torque acts, so the gains do not matter) plus
    the sensor bias over the remaining rows."""
    import gymnasium as gym

    import tt_envs  # noqa: F401

    kw = {**_base_kwargs(cell, settings, law, decades), "inner_loop": "python"}
    probe = gym.make(cell.env_id, **kw)
    dt = probe.unwrapped.dt_physics
    probe.close()
    env = gym.make(cell.env_id, **{**kw, "agent_dt": dt})  # one agent step = the t = 0 physics step
    try:
        base = env.unwrapped
        env.reset(seed=settings.eval_seed + i, options=cell.heldout.options(i))
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        row0 = -(float(info["reward_position"]) + float(info["reward_force"]))
        b = abs(float(base.scenario["sensor_bias"]))
        n_force = float(np.sum(base.force_mask))
        bias = base.force_weight * b * math.sqrt(n_force) * (base.n_physics - 1) * base.dt_physics / base.force_scale
    finally:
        env.close()
    return row0 + bias, {"t0_row": row0, "sensor_bias": bias}


def oracle_rows(cell: Cell, settings: HeadroomSettings, ls: LawSearch, runner: Runner, *, quiet: bool
                ) -> list[OracleRow]:
    decades = ls.gain_decades
    n = len(ls.gain_names)
    spec = FEATURES[cell.family]
    const_key = kwargs_json(eval_kwargs(cell, settings, ls.law, decades))
    sched_key = kwargs_json(eval_kwargs(cell, settings, ls.law, decades, schedule=True))
    rows = []
    total = settings.first * (settings.oracle_trials + settings.schedule_trials)
    bar = _progress(total, f"{cell.name} oracles {LAW_SHORT[ls.law]}", quiet)
    try:
        for i in range(settings.first):
            seed = settings.eval_seed + i
            scen = _scenario_items(cell, i)
            x0 = np.array(ls.log10_multipliers, dtype=float)
            oc = tune_single(_single_episode_objective(runner, cell, const_key, "constant", seed, scen), x0, decades,
                             settings.oracle_trials, settings.oracle_sigma, settings.seed + 1000 * i, "cma", bar)
            m_best = oc.xs[oc.best_index]
            y0 = np.concatenate([m_best, np.zeros(n)])
            sc = tune_single(_single_episode_objective(runner, cell, sched_key, "schedule", seed, scen), y0, decades,
                             settings.schedule_trials, settings.oracle_sigma, settings.seed + 1000 * i + 500, "cma",
                             bar)
            y = sc.xs[sc.best_index]
            fl, terms = floor_of(cell, settings, ls.law, decades, i)
            improved = sc.best_value < oc.best_value
            rows.append(OracleRow(
                index=i, name=cell.heldout.scenarios[i]["name"], seed=seed, best_constant=ls.heldout_costs[i],
                oracle_constant=oc.best_value, oracle_constant_log10=[float(v) for v in m_best],
                schedule_search=sc.best_value, oracle_schedule=min(sc.best_value, oc.best_value),
                schedule_c=[float(v) for v in (y[:n] if improved else m_best)],
                schedule_s=[float(v) / spec.scale for v in y[n:]] if improved else [0.0] * n,
                schedule_improved=bool(improved), floor=fl, floor_terms=terms,
                oracle_curve={"episodes": list(range(1, len(oc.values) + 1)),
                              "best": list(np.minimum.accumulate(oc.values).tolist())},
                schedule_curve={"episodes": list(range(1, len(sc.values) + 1)),
                                "best": list(np.minimum.accumulate(sc.values).tolist())}))
    finally:
        bar.close()
    return rows


# ------------------------------------------------------------------ a cell
def _ratio(num: float, den: float) -> float | None:
    return float(num / den) if den and math.isfinite(den) and den > 0 else None


def run_cell(cell: Cell, settings: HeadroomSettings, runner: Runner, *, quiet: bool = True) -> dict[str, Any]:
    t0 = time.perf_counter()
    laws: dict[str, LawSearch] = {}
    for law in settings.laws:
        laws[law] = best_constant_for_law(cell, settings, law, runner, quiet=quiet)
        validate_law(cell, settings, laws[law], runner)
        evaluate_heldout(cell, settings, laws[law], runner)
    t_const = time.perf_counter() - t0
    # The law: the lower mean cost on validation scenarios of the training distribution, never the held-out set.
    best = min(laws.values(), key=lambda s: float(np.mean(s.validation_costs)))
    rows = oracle_rows(cell, settings, best, runner, quiet=quiet)
    floors_all = [floor_of(cell, settings, best.law, best.gain_decades, i)[0] if i >= settings.first else rows[i].floor
                  for i in range(len(cell.heldout.scenarios))]
    bc_first = float(np.mean([r.best_constant for r in rows]))
    oc = float(np.mean([r.oracle_constant for r in rows]))
    os_ = float(np.mean([r.oracle_schedule for r in rows]))
    fl_first = float(np.mean([r.floor for r in rows]))
    law_docs = {}
    for law, ls in laws.items():
        law_docs[law] = {
            "heldout_mean": ls.heldout_mean, "heldout_std": float(np.std(ls.heldout_costs)),
            "heldout_costs": ls.heldout_costs, "heldout_penalised": ls.heldout_penalised,
            "heldout_ended_early": ls.heldout_early, "validation_ended_early": ls.validation_early,
            "training_objective": ls.objective, "validation_mean": float(np.mean(ls.validation_costs)),
            "validation_costs": ls.validation_costs, "gains": ls.gains, "log10_multipliers": dict(
                zip(ls.gain_names, ls.log10_multipliers, strict=True)), "nominal_gains": ls.nominal_gains,
            "gain_decades": ls.gain_decades, "edge": ls.edge, "edge_flag": bool(ls.edge),
            "episodes": ls.episodes, "episodes_all_attempts": ls.episodes_all_attempts, "attempts": ls.attempts,
        }
    by_heldout = min(laws.values(), key=lambda s: s.heldout_mean).law
    return {
        "robot": cell.robot, "family": cell.family, "env_id": cell.env_id, "heldout": cell.heldout.name,
        "n_heldout": len(cell.heldout.scenarios), "first": settings.first,
        "best_constant": best.heldout_mean, "best_constant_law": best.law,
        "best_constant_std": float(np.std(best.heldout_costs)),
        "best_constant_first": bc_first, "best_law_by_heldout": by_heldout,
        "oracle_constant": oc, "oracle_schedule": os_,
        "floor": float(np.mean(floors_all)), "floor_first": fl_first,
        "headroom": _ratio(bc_first - os_, bc_first),
        "headroom_above_floor": _ratio(bc_first - os_, bc_first - fl_first),
        "oracle_constant_gap": _ratio(bc_first - oc, bc_first),
        # Scenarios where the schedule oracle went below the floor: the bias floor is the cost of holding the
        # reading at the desired force, not a bound on every controller (module docstring, item 4).
        "floor_beaten": [r.name for r in rows if r.oracle_schedule < r.floor],
        "agent": None, "agent_first": None, "agent_source": None,
        "feature": {"family": cell.family, "doc": FEATURES[cell.family].doc, "scale": FEATURES[cell.family].scale,
                    "family_feature": FAMILIES[cell.family].feature},
        "laws": law_docs, "scenarios": [asdict(r) for r in rows],
        "settings": {**asdict(settings), "laws": list(settings.laws), "trials": settings.trials,
                     "training_seeds": training_seeds(cell, settings),
                     "heldout_seed": cell.heldout_seed, "schedule_agent_dt": SCHEDULE_AGENT_DT},
        "wall_time_s": {"best_constant": t_const, "total": time.perf_counter() - t0},
        "floor_definition": "t0 row (exact) + |sensor_bias| force error on the remaining rows (see agents/headroom.py)",
    }


# ------------------------------------------------------------------ files: cells, map, table, figure
def cell_path(out: Path, robot: str, family: str) -> Path:
    return out / "cells" / f"{robot}-{family}.json"


def map_row(doc: Mapping[str, Any]) -> dict[str, Any]:
    keys = (*MAP_FIELDS, "best_constant_law", "best_constant_std", "best_constant_first", "floor_first",
            "headroom_above_floor", "oracle_constant_gap", "agent_first", "first", "n_heldout")
    row = {k: doc.get(k) for k in keys}
    laws = doc.get("laws", {})
    row["laws"] = {law: {"heldout_mean": d.get("heldout_mean"), "heldout_std": d.get("heldout_std"),
                         "edge": d.get("edge"), "episodes": d.get("episodes"),
                         "restart_spread": (d.get("attempts") or [{}])[-1].get("restart_spread")}
                   for law, d in laws.items()}
    return row


def read_cells(out: Path) -> list[dict[str, Any]]:
    docs = []
    for p in sorted((out / "cells").glob("*.json")):
        try:
            docs.append(json.loads(p.read_text()))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{p}: not a readable cell file ({exc})") from None
    return docs


def write_map(out: Path) -> list[dict[str, Any]]:
    """``headroom.json`` from the cell files, then the table and figure."""
    from baselines.io import atomic_write_json

    rows = [map_row(d) for d in read_cells(out)]
    atomic_write_json(out / "headroom.json", rows)
    write_report(out, rows)
    return rows


def _fmt(v: Any, pct: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{100 * v:+.1f} %" if pct else f"{v:.4g}"


def table_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = ["# Headroom map", "",
             "Held-out mean cost (-return). best constant: one gain vector per law tuned on training scenarios "
             "(law in brackets; mean over all held-out scenarios, then over the oracles' first N); oracles and "
             "floor: means over the first N scenarios. headroom = (best constant - oracle schedule) / best "
             "constant on those N; above floor: divided by (best constant - floor). agent: a scheduling agent's "
             "held-out mean (first N in brackets). Written by tt-headroom (agents/headroom.py).", "",
             "| robot | family | best constant | best constant (first N) | oracle constant | oracle schedule | "
             "floor | headroom | above floor | agent | N |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        agent = "-" if r.get("agent") is None else f"{_fmt(r['agent'])} ({_fmt(r.get('agent_first'))})"
        floor = r.get("floor_first") if r.get("floor_first") is not None else r["floor"]
        lines.append(f"| {r['robot']} | {r['family']} | {_fmt(r['best_constant'])} "
                     f"({LAW_SHORT.get(r.get('best_constant_law'), '?')}) | {_fmt(r.get('best_constant_first'))} | "
                     f"{_fmt(r['oracle_constant'])} | {_fmt(r['oracle_schedule'])} | {_fmt(floor)} | "
                     f"{_fmt(r['headroom'], True)} | {_fmt(r.get('headroom_above_floor'), True)} | {agent} | "
                     f"{r.get('first', '-')} |")
    edges = [f"{r['robot']}-{r['family']} {LAW_SHORT.get(law, law)}: {d['edge']}" for r in rows
             for law, d in (r.get("laws") or {}).items() if d.get("edge")]
    lines += ["", "Gains whose best constant stayed on the edge of the search box: " + ("; ".join(edges) or "none"), ""]
    return "\n".join(lines)


def plot_map(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.io import atomic_write_bytes

    series = [("best constant", "best_constant_first", "tab:green"), ("oracle constant", "oracle_constant", "tab:blue"),
              ("oracle schedule", "oracle_schedule", "tab:purple"), ("floor", "floor_first", "0.5"),
              ("agent", "agent_first", "tab:red")]
    series = [s for s in series if any(r.get(s[1]) is not None for r in rows)]
    n, k = len(rows), max(1, len(series))
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.9 * n * k / 3 + 3.0)), 4.5))
    x = np.arange(n)
    width = 0.8 / k
    for j, (label, key, colour) in enumerate(series):
        vals = np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])
        ax.bar(x + (j - (k - 1) / 2) * width, vals, width, color=colour, label=label)
    vals = np.array([float(r[s[1]]) for r in rows for s in series if r.get(s[1]) is not None])
    pos = vals[np.isfinite(vals) & (vals > 0)]
    if pos.size and pos.max() / pos.min() > 30.0:
        ax.set_yscale("log")
    elif pos.size:
        ax.set_ylim(0.0, 1.2 * float(pos.max()))  # room for the legend above the bars
    ax.set_xticks(x)
    ax.set_xticklabels([f"{r['robot']}\n{r['family']}" for r in rows], fontsize=8)
    ax.set_ylabel("held-out mean cost, first N scenarios")
    ax.set_title("Headroom map: best constant gains vs oracles and floor", fontsize=10)
    ax.legend(fontsize=8, ncol=min(k, 5))
    ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def write_report(out: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    from baselines.io import atomic_write_text

    atomic_write_text(out / "headroom.md", table_markdown(rows))
    if rows:
        plot_map(out / "headroom.png", rows)


def report(out: Path) -> list[dict[str, Any]]:
    """Table and figure from ``headroom.json`` alone (no simulation, no cell files needed)."""
    path = out / "headroom.json"
    try:
        rows = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: cannot read the headroom map ({exc}); run tt-headroom run first") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and all(f in r for f in MAP_FIELDS) for r in rows):
        raise ConfigError(f"{path}: must be a list of rows with the fields {list(MAP_FIELDS)}")
    write_report(out, rows)
    return rows


def fill_agent(out: Path, robot: str, family: str, results: Path, method: str) -> dict[str, Any]:
    """Put a ``tt-eval --suite heldout-...`` result's method into a cell (its held-out mean, and the mean over
    the oracles' first N scenarios), then rewrite the map."""
    from baselines.io import atomic_write_json

    cp = cell_path(out, robot, family)
    if not cp.is_file():
        raise ConfigError(f"no cell {robot}-{family} in {out / 'cells'}: run tt-headroom run for it first")
    doc = json.loads(cp.read_text())
    try:
        res = json.loads(Path(results).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--results {results}: cannot read ({exc})") from None
    rows = [r for r in res.get("rows", []) if r.get("method") == method]
    if not rows:
        methods = sorted({r.get("method") for r in res.get("rows", [])})
        raise ConfigError(f"--method={method!r} is not in {results}; its methods: {methods}")
    by_name = {r["scenario"]: float(r["cost"]) for r in rows}
    want = [s["name"] for s in doc["scenarios"]]
    missing = [n for n in want if n not in by_name]
    if missing:
        raise ConfigError(f"{results} lacks the cell's scenarios {missing} (is it the held-out set "
                          f"{doc['heldout']!r}?)")
    doc["agent"] = float(np.mean(list(by_name.values())))
    doc["agent_first"] = float(np.mean([by_name[n] for n in want]))
    doc["agent_source"] = {"results": str(results), "method": method, "n_scenarios": len(by_name)}
    atomic_write_json(cp, doc)
    write_map(out)
    return doc


# ------------------------------------------------------------------ CLI
def _check_out_dir(out: Path) -> None:
    try:
        (out / "cells").mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out / "cells", prefix=".probe.")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise ConfigError(f"--out={str(out)!r} is not a writable folder ({exc.strerror or exc})") from None


def _env_overrides(items: Iterable[str]) -> dict[str, Any]:
    import yaml

    out = {}
    for kv in items:
        if "=" not in kv:
            raise ConfigError(f"--env-kwargs {kv!r} must be KEY=VALUE")
        k, v = kv.split("=", 1)
        if k in ("controller", "action_mode", "agent_dt", "gain_decades", "randomize", "gains"):
            raise ConfigError(f"--env-kwargs {k}= is set by tt-headroom itself; not allowed")
        out[k] = yaml.safe_load(v)
    return out


def _check_env_kwargs(cells: Sequence[Cell], settings: HeadroomSettings) -> None:
    """Every cell's env built once per law with the keywords its episodes use (the held-out set's,
    ``--env-kwargs``, tt-headroom's own; cheap: nothing runs), so that a bad keyword is refused before
    the first episode, naming it."""
    import gymnasium as gym

    import tt_envs  # noqa: F401

    for cell in cells:
        for law in settings.laws:
            try:
                gym.make(cell.env_id, **_base_kwargs(cell, settings, law, settings.gain_decades)).close()
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"--env-kwargs rejected by {cell.env_id}: {exc}") from None


def settings_from_args(args: argparse.Namespace) -> HeadroomSettings:
    checks = [("--budget", args.budget, 1), ("--per-trial", args.per_trial, 1), ("--restarts", args.restarts, 1),
              ("--first", args.first, 1), ("--oracle-trials", args.oracle_trials, 1),
              ("--schedule-trials", args.schedule_trials, 1), ("--workers", args.workers, 1),
              ("--max-widen", args.max_widen, 0)]
    for name, v, lo in checks:
        if v < lo:
            raise ConfigError(f"{name}={v} must be >= {lo}")
    if args.budget // args.per_trial < 1:
        raise ConfigError(f"--budget={args.budget} episodes is less than one trial of --per-trial={args.per_trial}")
    for name, v in (("--gain-decades", args.gain_decades), ("--sigma0", args.sigma0),
                    ("--oracle-sigma", args.oracle_sigma), ("--widen-step", args.widen_step),
                    ("--min-distance", args.min_distance)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{name}={v} must be a finite number > 0")
    if not 0.0 < args.coarse_fraction < 1.0:
        raise ConfigError(f"--coarse-fraction={args.coarse_fraction} must be in (0, 1)")
    bad = [law for law in args.laws if law not in LAWS]
    if bad:
        raise ConfigError(f"--laws: law={bad[0]!r} is not allowed; choose from {list(LAWS)}")
    return HeadroomSettings(
        budget=args.budget, per_trial=args.per_trial, gain_decades=args.gain_decades,
        coarse_fraction=args.coarse_fraction, restarts=args.restarts, min_distance=args.min_distance,
        sigma0=args.sigma0 if args.sigma0 is not None else args.gain_decades / 4.0, max_widen=args.max_widen,
        widen_step=args.widen_step, first=args.first, oracle_trials=args.oracle_trials,
        schedule_trials=args.schedule_trials, oracle_sigma=args.oracle_sigma, seed=args.seed,
        eval_seed=args.eval_seed, laws=tuple(dict.fromkeys(args.laws)), env_kwargs=_env_overrides(args.env_kwargs))


def build_parser() -> argparse.ArgumentParser:
    from tt_envs.scenarios import ROBOT_ENV_IDS

    p = argparse.ArgumentParser(prog="tt-headroom", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="compute cells (skips done ones unless --overwrite), then the map")
    r.add_argument("--robots", nargs="+", default=list(ROBOT_ENV_IDS))
    r.add_argument("--families", nargs="+", default=None, help="default: every family (those that apply)")
    r.add_argument("--laws", nargs="+", default=list(LAWS))
    r.add_argument("--budget", type=int, default=8192, help="best-constant episodes per law (default 8192, the "
                                                            "gains agents' training episodes)")
    r.add_argument("--per-trial", type=int, default=8, help="training scenarios per trial, M (default 8)")
    r.add_argument("--gain-decades", type=float, default=2.0, help="search box +-D decades (default 2)")
    r.add_argument("--coarse-fraction", type=float, default=0.25)
    r.add_argument("--restarts", type=int, default=3)
    r.add_argument("--min-distance", type=float, default=0.5, help="decades between restart starts (default 0.5)")
    r.add_argument("--sigma0", type=float, default=None, help="CMA-ES step of the restarts (default D/4)")
    r.add_argument("--max-widen", type=int, default=1, help="re-runs with a wider box when a gain sits on its edge")
    r.add_argument("--widen-step", type=float, default=1.0)
    r.add_argument("--first", type=int, default=10, help="oracle scenarios: the first N of the held-out set")
    r.add_argument("--oracle-trials", type=int, default=60, help="episodes per scenario, constant oracle")
    r.add_argument("--schedule-trials", type=int, default=120, help="episodes per scenario, schedule oracle")
    r.add_argument("--oracle-sigma", type=float, default=0.3, help="CMA-ES step of the oracles (decades)")
    r.add_argument("--seed", type=int, default=0, help="training scenario stream and samplers")
    r.add_argument("--eval-seed", type=int, default=0, help="held-out scenario i runs with seed EVAL_SEED + i")
    r.add_argument("--env-kwargs", nargs="+", action="extend", default=[], metavar="KEY=VALUE")
    r.add_argument("--workers", type=int, default=1, help="episode processes (default 1)")
    r.add_argument("--out", type=Path, default=DEFAULT_OUT)
    r.add_argument("--overwrite", action="store_true", help="recompute cells already done")
    r.add_argument("--quiet", action="store_true")
    rs = sub.add_parser("rescore", help="re-run the cells' recorded constants on their validation and held-out "
                                        "episodes under the current cost rule (the searches are kept)")
    rs.add_argument("--robots", nargs="+", default=None)
    rs.add_argument("--families", nargs="+", default=None)
    rs.add_argument("--workers", type=int, default=1, help="episode processes (default 1)")
    rs.add_argument("--out", type=Path, default=DEFAULT_OUT)
    rep = sub.add_parser("report", help="regenerate headroom.md and headroom.png from headroom.json (no simulation)")
    rep.add_argument("--out", type=Path, default=DEFAULT_OUT)
    a = sub.add_parser("agent", help="fill a cell's agent cost from a tt-eval held-out results.json")
    a.add_argument("--robot", required=True)
    a.add_argument("--family", default="stationary")
    a.add_argument("--results", type=Path, required=True, help="results/heldout-ROBOT/results.json (tt-eval)")
    a.add_argument("--method", default="trained")
    a.add_argument("--out", type=Path, default=DEFAULT_OUT)
    return p


def cmd_run(args: argparse.Namespace) -> int:
    import importlib.util

    settings = settings_from_args(args)
    if importlib.util.find_spec("cmaes") is None:
        raise ConfigError("the 'cmaes' package is missing (pip install cmaes, or the train extra)")
    cells = make_cells(args.robots, args.families or list(FAMILIES))
    if settings.first > min(len(c.heldout.scenarios) for c in cells):
        raise ConfigError(f"--first={settings.first} must be <= {min(len(c.heldout.scenarios) for c in cells)} "
                          "(the scenarios of the smallest held-out set)")
    _check_out_dir(args.out)
    _check_env_kwargs(cells, settings)
    from baselines.io import atomic_write_json

    runner = Runner(args.workers)
    try:
        for cell in cells:
            cp = cell_path(args.out, cell.robot, cell.family)
            if cp.is_file() and not args.overwrite:
                if not args.quiet:
                    print(f"tt-headroom: {cell.name}: done ({cp}); skipped (--overwrite recomputes)", file=sys.stderr)
                continue
            doc = run_cell(cell, settings, runner, quiet=args.quiet)
            atomic_write_json(cp, doc)
            write_map(args.out)
            print(f"tt-headroom: {cell.name}: best constant {doc['best_constant']:.4g} "
                  f"({LAW_SHORT[doc['best_constant_law']]}), first {settings.first}: {doc['best_constant_first']:.4g}, "
                  f"oracle constant {doc['oracle_constant']:.4g}, oracle schedule {doc['oracle_schedule']:.4g}, "
                  f"floor {doc['floor_first']:.4g}, headroom {_fmt(doc['headroom'], True)} "
                  f"({doc['wall_time_s']['total']:.0f} s) -> {cp}")
    finally:
        runner.close()
    write_map(args.out)
    return 0


def rescore_cell(doc: dict[str, Any], runner: Runner) -> dict[str, Any]:
    """Re-run a cell's recorded constants (both laws) on its validation and held-out episodes under the
    env's current cost rule, and update the numbers they feed (held-out and validation costs, the law
    choice, best_constant). The searches are not re-run: their gains stay. Episodes that finished must
    come out bit for bit as recorded; a cell whose law choice or oracle warm start would change is
    refused (it needs ``tt-headroom run --overwrite``)."""
    cell = make_cells([doc["robot"]], [doc["family"]])[0]
    known = {f.name for f in dataclasses.fields(HeadroomSettings)}
    raw = {k: v for k, v in doc["settings"].items() if k in known}
    settings = HeadroomSettings(**{**raw, "laws": tuple(raw.get("laws", LAWS))})
    laws: dict[str, LawSearch] = {}
    changed = 0
    for law, d in doc["laws"].items():
        names = list(d["log10_multipliers"])
        ls = LawSearch(law=law, gain_names=names, nominal_gains=d["nominal_gains"], gain_decades=d["gain_decades"],
                       log10_multipliers=[d["log10_multipliers"][n] for n in names], objective=d["training_objective"],
                       episodes=d["episodes"], episodes_all_attempts=d["episodes_all_attempts"],
                       attempts=d["attempts"], edge=d["edge"])
        validate_law(cell, settings, ls, runner)
        evaluate_heldout(cell, settings, ls, runner)
        for key, new, early in (("validation_costs", ls.validation_costs, ls.validation_early),
                                ("heldout_costs", ls.heldout_costs, ls.heldout_early)):
            for i, (a, b, e) in enumerate(zip(d[key], new, early, strict=True)):
                # An episode that finishes now must cost what was recorded (to summation order: the same
                # simulation); an early end is charged what the current rule charges.
                if not e and not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12):
                    raise ConfigError(f"{cell.name} {law}: {key}[{i}] finishes at {b!r} but was recorded as {a!r}: "
                                      "the episode itself changed, not the termination rule")
                changed += e
        laws[law] = ls
    best = min(laws.values(), key=lambda s: float(np.mean(s.validation_costs)))
    if best.law != doc["best_constant_law"]:
        raise ConfigError(f"{cell.name}: the law chosen on validation scenarios changes from "
                          f"{doc['best_constant_law']} to {best.law} under the current cost rule, and the oracles "
                          "were tuned around the old one: re-run the cell (tt-headroom run --overwrite)")
    for r in doc["scenarios"]:
        if not math.isclose(best.heldout_costs[r["index"]], r["best_constant"], rel_tol=1e-9):
            raise ConfigError(f"{cell.name}: oracle scenario {r['name']} started from a best-constant episode that "
                              "ended early; re-run the cell (tt-headroom run --overwrite)")
    for law, ls in laws.items():
        doc["laws"][law].update(heldout_mean=ls.heldout_mean, heldout_std=float(np.std(ls.heldout_costs)),
                                heldout_costs=ls.heldout_costs, heldout_penalised=ls.heldout_penalised,
                                heldout_ended_early=ls.heldout_early, validation_ended_early=ls.validation_early,
                                validation_mean=float(np.mean(ls.validation_costs)),
                                validation_costs=ls.validation_costs)
    doc.update(best_constant=best.heldout_mean, best_constant_std=float(np.std(best.heldout_costs)),
               best_law_by_heldout=min(laws.values(), key=lambda s: s.heldout_mean).law)
    doc["rescored"] = {"episodes_rerun": sum(len(ls.heldout_costs) + len(ls.validation_costs)
                                             for ls in laws.values()),
                       "early_ends_recharged": int(changed),
                       "why": "the held-out and validation episodes of the recorded constants re-run under the "
                              "current termination rule (tt-headroom rescore); the searches were not re-run"}
    return doc


def cmd_rescore(args: argparse.Namespace) -> int:
    from baselines.io import atomic_write_json

    if args.workers < 1:
        raise ConfigError(f"--workers={args.workers!r} must be >= 1")
    docs = read_cells(args.out)
    if not docs:
        raise ConfigError(f"--out={str(args.out)!r} has no cell files (cells/*.json)")
    docs = [d for d in docs if (not args.robots or d["robot"] in args.robots)
            and (not args.families or d["family"] in args.families)]
    runner = Runner(args.workers)
    try:
        for doc in docs:
            doc = rescore_cell(doc, runner)
            atomic_write_json(cell_path(args.out, doc["robot"], doc["family"]), doc)
            print(f"tt-headroom: {doc['robot']}-{doc['family']}: rescored, {doc['rescored']['early_ends_recharged']} "
                  f"early ends recharged; best constant {doc['best_constant']:.4g}")
    finally:
        runner.close()
    write_map(args.out)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command == "rescore":
            return cmd_rescore(args)
        if args.command == "report":
            rows = report(args.out)
            print(f"tt-headroom: {len(rows)} cells -> {args.out / 'headroom.md'}, {args.out / 'headroom.png'}")
            return 0
        from tt_envs.scenarios import ROBOT_ENV_IDS

        if args.robot not in ROBOT_ENV_IDS:
            raise ConfigError(f"--robot={args.robot!r} is not allowed; choose from {list(ROBOT_ENV_IDS)}")
        if args.family not in FAMILIES:
            raise ConfigError(f"--family={args.family!r} is not allowed; choose from {list(FAMILIES)}")
        doc = fill_agent(args.out, args.robot, args.family, args.results, args.method)
        print(f"tt-headroom: {args.robot}-{args.family}: agent {doc['agent']:.4g} (first {doc['first']}: "
              f"{doc['agent_first']:.4g})")
        return 0
    except ConfigError as exc:
        print(f"tt-headroom: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
