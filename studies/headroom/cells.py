"""A headroom cell's stages: its settings, the best constant per law, the oracles and the floor, and the cell."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from agents.config import ConfigError
from studies.headroom.episodes import FEATURES, EpisodeTask, Runner, kwargs_json, randomize_value
from studies.headroom.search import (
    Curve,
    Objective,
    SearchState,
    cma_run,
    distinct_starts,
    evaluate_points,
    latin_hypercube,
)
from tt_envs.families import FAMILIES, offered
from tt_envs.scenarios import heldout_name

LAWS = ("hybrid", "target_tracking")
LAW_SHORT = {"hybrid": "HC", "target_tracking": "TT"}
#: A gain this close (decades) to the box's edge counts as "on the edge".
EDGE_DECADES = 0.1
#: The schedule oracle's agent step (s).
SCHEDULE_AGENT_DT = 0.02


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
            raise ConfigError(f"--families: family={f!r} has no schedule feature in studies.headroom.episodes.FEATURES "
                              f"(known: {list(FEATURES)})")
    cells = []
    for r in robots:
        for f in fams:
            if f not in offered(r):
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


def base_kwargs(cell: Cell, settings: HeadroomSettings, law: str, decades: float) -> dict[str, Any]:
    kw = dict(cell.heldout.env_kwargs)
    kw.update(settings.env_kwargs)
    kw.update(controller=law, action_mode="gains", gain_decades=float(decades))
    kw.pop("randomize", None)
    return kw


def episode_length(env_id: str, kwargs: Mapping[str, Any]) -> float:
    from agents.envs import env_properties

    return env_properties(env_id, kwargs)["episode_length"]


def train_kwargs(cell: Cell, settings: HeadroomSettings, law: str, decades: float) -> dict[str, Any]:
    kw = base_kwargs(cell, settings, law, decades)
    kw["agent_dt"] = episode_length(cell.env_id, kw)  # one decision per episode
    kw["randomize"] = randomize_value(cell.family)
    return kw


def eval_kwargs(cell: Cell, settings: HeadroomSettings, law: str, decades: float, *, schedule: bool = False
                ) -> dict[str, Any]:
    kw = base_kwargs(cell, settings, law, decades)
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
        evaluate_points(state, objective, points, coarse, bar)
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
                stage: str, bar: Any = None, per_trial: int = 1) -> SearchState:
    """Warm start ``x0`` evaluated first, then CMA-ES (restarted from the best when it converges);
    ``per_trial``: episodes behind each trial (the progress bar's and the curves' episode counts)."""
    state = SearchState(per_trial=per_trial)
    warm = Curve("warm_start")
    state.curves.append(warm)
    evaluate_points(state, objective, [x0], warm, bar)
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

    kw = {**base_kwargs(cell, settings, law, decades), "inner_loop": "python"}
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


def oracle_constant_search(cell: Cell, settings: HeadroomSettings, law: str, decades: float,
                           start: Sequence[float], i: int, runner: Runner, bar: Any = None) -> SearchState:
    """The constant oracle of held-out scenario ``i``: CMA-ES on its own held-out episode, warm-started at
    ``start`` (the best constant); one code path for ``tt-headroom run`` and ``tt-headroom identify``."""
    const_key = kwargs_json(eval_kwargs(cell, settings, law, decades))
    objective = _single_episode_objective(runner, cell, const_key, "constant", settings.eval_seed + i,
                                          _scenario_items(cell, i))
    return tune_single(objective, np.array(start, dtype=float), decades, settings.oracle_trials,
                       settings.oracle_sigma, settings.seed + 1000 * i, "cma", bar)


def oracle_rows(cell: Cell, settings: HeadroomSettings, ls: LawSearch, runner: Runner, *, quiet: bool
                ) -> list[OracleRow]:
    decades = ls.gain_decades
    n = len(ls.gain_names)
    spec = FEATURES[cell.family]
    sched_key = kwargs_json(eval_kwargs(cell, settings, ls.law, decades, schedule=True))
    rows = []
    total = settings.first * (settings.oracle_trials + settings.schedule_trials)
    bar = _progress(total, f"{cell.name} oracles {LAW_SHORT[ls.law]}", quiet)
    try:
        for i in range(settings.first):
            seed = settings.eval_seed + i
            scen = _scenario_items(cell, i)
            oc = oracle_constant_search(cell, settings, ls.law, decades, ls.log10_multipliers, i, runner, bar)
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
        "floor_definition": "t0 row (exact) + |sensor_bias| force error on the remaining rows (see studies/headroom)",
    }


