"""The searches' records and steps: best-so-far curves, a Latin hypercube, CMA-ES restarts, distinct starts."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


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


def evaluate_points(state: SearchState, objective: Objective, points: list[np.ndarray], curve: Curve,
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
        evaluate_points(state, objective, points, curve, bar)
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


