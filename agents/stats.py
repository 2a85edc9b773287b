"""Interval estimates shared by the reports (scheduling agents, learning curves)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def bootstrap(table: np.ndarray, n: int = 10_000, seed: int = 0,
              statistic: Callable[[np.ndarray, np.ndarray], float] | None = None) -> tuple[float, float]:
    """95 % interval of the mean of a (seeds x scenarios) table, resampling scenarios and seeds.

    ``statistic(rows, cols)``, when given, is computed on each resample instead of the table's mean (for
    a statistic that also reads other per-scenario data at the same ``cols``)."""
    table = np.asarray(table, dtype=float)
    if table.ndim != 2 or table.size == 0:
        raise ValueError(f"bootstrap needs a non-empty (seeds x scenarios) table, got shape {table.shape}")
    rng = np.random.default_rng(seed)
    s, m = table.shape
    means = np.empty(n)
    for i in range(n):
        rows = rng.integers(0, s, s)
        cols = rng.integers(0, m, m)
        means[i] = table[np.ix_(rows, cols)].mean() if statistic is None else statistic(rows, cols)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return float(lo), float(hi)
