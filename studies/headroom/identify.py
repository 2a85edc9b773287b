"""``tt-headroom identify``: the identifiable oracle and the task-context constant of a done cell (issue 22, part 1).

The constant oracle (``oracle_constant``) tunes gains ON the held-out episode, so it also fits that
episode's noise realisation and its sensor bias, neither of which a controller can know. The
*identifiable oracle* removes both: per held-out scenario ``i`` of the first ``N`` (``--ident-first``),

* ``K`` replicas (``--replicas``): the scenario pinned (physics, task and family features), except that
  each replica has its own reset seed (hence its own sensor-noise sequence) and its ``sensor_bias``
  re-drawn uniformly from the env's randomisation range (``env.unwrapped.randomization["sensor_bias"]``
  of the cell's training env: ``DEFAULT_RANGES``, +-5 % of the nominal desired force). Replica seeds
  come from a stream of their own (``tt-tune``'s stream of ``--seed + REPLICA_STREAM``) minus every
  held-out draw and evaluation seed, the cell's training and validation seeds and the task-context
  scenario seeds; scenario ``i`` takes the block ``[i K, (i + 1) K)`` of the stream (skipping any
  excluded seeds), and the bias of a replica is ``default_rng([seed, BIAS_TAG]).uniform(lo, hi)``;
* CMA-ES over the best law's log10 multipliers (the cell's ``best_constant_law``, box ``gain_decades``),
  warm-started at (and including) the best constant, each trial the replicas' mean cost
  (``--oracle-trials`` trials, default the cell's own ``oracle_trials``; ``K`` episodes each);
* the tuned vector is then scored on the held-out episode itself (scenario pinned with its own bias,
  reset seed ``eval_seed + i``), exactly as ``best_constant`` is scored.

``identifiable_headroom = (bc_N - io_N) / bc_N`` with both means over the same first ``N`` scenarios.
The old ``oracle_constant`` is kept and, where the cell has fewer than ``N`` oracle rows, computed for the
missing scenarios by the same code path (``cells.oracle_constant_search``: same seeds, same budget);
rows already in the cell are reused (``--recompute-oracle`` redoes them).

The *task-context* constant (the decomposition: what the commanded task alone buys): ``M``
training scenarios (``--context-scenarios``; the first ``M`` seeds of the cell's training stream,
drawn by the cell's training env, so the first ``per_trial`` are the best constant's own) each get
an identifiable-oracle constant as above (``K`` replicas, ``--context-trials`` trials). A ridge
regression (``--context-ridge``, on standardised features; the intercept is not penalised) maps the
task features ``log10(desired_force), log10(trajectory_amplitude), log10(trajectory_period)`` of a
scenario to the log10 multipliers; its prediction, clipped per gain to the range of the tuned training
gains (no extrapolation past gains that were tuned) and to the box, is the scenario's constant.
It is scored on every held-out scenario (``task_context_all``) and on the first ``N``. No held-out
scenario enters the fit. For ``force_steps`` the features are the scenario's initial desired force
only (the later steps are not read at t = 0).

Everything is written into the cell file under the new key ``identification`` (existing keys
untouched), atomically, as soon as the cell is done; a cell that has it is skipped unless
``--overwrite``. ``tt-headroom identify-report`` (:func:`studies.headroom.learners.write_summary`) writes
``results/identification/summary.json`` and ``identification.md`` from the cell files (and the learners'
files) alone.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.config import ConfigError
from studies.headroom.cells import (
    LAW_SHORT,
    LAWS,
    Cell,
    HeadroomSettings,
    _progress,
    _scenario_items,
    eval_kwargs,
    make_cells,
    oracle_constant_search,
    train_kwargs,
    training_seeds,
    tune_single,
    validation_seeds,
)
from studies.headroom.episodes import EpisodeTask, Runner, kwargs_json
from studies.headroom.report import fmt
from studies.headroom.search import Objective, SearchState

#: Offset of the replica seed stream from ``--seed`` (a prime, apart from validation's 7919).
REPLICA_STREAM = 104729
#: Tag of the bias draw of a replica (``default_rng([seed, BIAS_TAG])``): "bias".
BIAS_TAG = 0x62696173
#: The commanded task's scenario keys the task-context map reads.
TASK_FEATURES = ("desired_force", "trajectory_amplitude", "trajectory_period")


@dataclass(frozen=True)
class IdentSettings:
    first: int  # N held-out scenarios
    replicas: int  # K replicas per tuned scenario
    oracle_trials: int  # CMA-ES trials (K episodes each) of the identifiable oracle
    context_scenarios: int  # M training scenarios of the task-context map
    context_trials: int
    context_ridge: float
    recompute_oracle: bool = False


def check_ident_settings(s: IdentSettings) -> None:
    """Refuse bad numbers before anything runs, naming the option."""
    for name, v in (("--ident-first", s.first), ("--replicas", s.replicas), ("--oracle-trials", s.oracle_trials),
                    ("--context-scenarios", s.context_scenarios), ("--context-trials", s.context_trials)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{name}={v!r} must be an integer >= 1")
    if not (math.isfinite(s.context_ridge) and s.context_ridge >= 0):
        raise ConfigError(f"--context-ridge={s.context_ridge!r} must be a finite number >= 0")


def cell_settings(doc: Mapping[str, Any]) -> HeadroomSettings:
    """The settings a cell was computed with (its file's ``settings``)."""
    known = {f.name for f in dataclasses.fields(HeadroomSettings)}
    raw = {k: v for k, v in doc["settings"].items() if k in known}
    return HeadroomSettings(**{**raw, "laws": tuple(raw.get("laws", LAWS))})


# ------------------------------------------------------------------ seeds and replicas
def context_seeds(cell: Cell, settings: HeadroomSettings, m: int) -> list[int]:
    """The first ``m`` seeds of the cell's training stream (held-out seeds skipped, as ``training_seeds``)."""
    return training_seeds(cell, dataclasses.replace(settings, per_trial=m))


def replica_seeds(cell: Cell, settings: HeadroomSettings, ident: IdentSettings) -> list[list[int]]:
    """``N + M`` blocks of ``K`` seeds: held-out scenario ``i`` takes block ``i``, training scenario ``m``
    block ``N + m``. Never a held-out draw or evaluation seed, a training, validation or context seed."""
    from agents.tune import training_seeds as stream

    bad = (cell.forbidden_seeds(settings.eval_seed) | set(training_seeds(cell, settings))
           | set(validation_seeds(cell, settings)) | set(context_seeds(cell, settings, ident.context_scenarios)))
    k, blocks = ident.replicas, ident.first + ident.context_scenarios
    seeds = [s for s in stream(settings.seed + REPLICA_STREAM, k * blocks + len(bad)) if s not in bad]
    seeds = list(dict.fromkeys(seeds))[:k * blocks]  # a repeat would make two replicas one
    if len(seeds) < k * blocks:
        raise ConfigError("the replica seed stream has too few distinct seeds (should not happen)")
    return [seeds[b * k:(b + 1) * k] for b in range(blocks)]


def bias_range(cell: Cell, settings: HeadroomSettings, law: str, decades: float) -> tuple[float, float]:
    """The sensor bias's randomisation range of the cell's training env (what training draws)."""
    import gymnasium as gym

    import tt_envs  # noqa: F401

    env = gym.make(cell.env_id, **train_kwargs(cell, settings, law, decades))
    try:
        lo, hi = env.unwrapped.randomization["sensor_bias"]
    finally:
        env.close()
    return float(lo), float(hi)


def replica_bias(seed: int, lo: float, hi: float) -> float:
    return float(np.random.default_rng([int(seed), BIAS_TAG]).uniform(lo, hi))


def replicas_of(scenario: Mapping[str, Any], seeds: Sequence[int], lo: float, hi: float
                ) -> list[tuple[int, tuple[tuple[str, Any], ...]]]:
    """(reset seed, pinned scenario items) per replica: the scenario with its bias re-drawn."""
    out = []
    for s in seeds:
        sc = {k: v for k, v in scenario.items() if k != "name"}
        sc["sensor_bias"] = replica_bias(s, lo, hi)
        out.append((int(s), tuple(sorted(sc.items()))))
    return out


def replica_objective(runner: Runner, reps: Sequence[tuple[int, Any]],
                      task: Callable[[np.ndarray, int, Any], Any], fn: Callable[[Any], Any] | None = None
                      ) -> Objective:
    """A trial's value: the replicas' mean cost; penalised if any replica ended early. ``task(x, seed,
    scenario)`` is the episode of point ``x`` on one replica, run by ``fn`` (``Runner.run``'s default: a
    constant episode)."""
    def objective(points: list[np.ndarray]) -> list[tuple[float, bool]]:
        res = runner.run([task(x, s, sc) for x in points for s, sc in reps], fn=fn)
        k = len(reps)
        return [(float(np.mean([r.cost for r in res[j * k:(j + 1) * k]])),
                 any(r.penalised for r in res[j * k:(j + 1) * k])) for j in range(len(points))]

    return objective


def _constant_task(cell: Cell, key: str) -> Callable[[np.ndarray, int, Any], EpisodeTask]:
    return lambda x, s, sc: EpisodeTask(cell.env_id, key, "constant", tuple(float(v) for v in x), s, sc, cell.family)


def _curve(state: SearchState) -> dict[str, list]:
    return {"episodes": [(j + 1) * state.per_trial for j in range(len(state.values))],
            "best": np.minimum.accumulate(state.values).tolist()}


# ------------------------------------------------------------------ task context
def task_features(scenario: Mapping[str, Any]) -> list[float]:
    return [math.log10(max(float(scenario[k]), 1e-12)) for k in TASK_FEATURES]


def fit_context(features: Sequence[Sequence[float]], targets: Sequence[Sequence[float]], ridge: float
                ) -> dict[str, Any]:
    """Ridge regression of log10 multipliers on standardised features (a constant feature is dropped: std 0)."""
    x = np.asarray(features, dtype=float)
    y = np.asarray(targets, dtype=float)
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std > 1e-12, std, np.inf)  # a feature that does not vary contributes 0
    z = (x - mean) / std
    y0 = y.mean(axis=0)
    coef = np.linalg.solve(z.T @ z + ridge * np.eye(z.shape[1]) + 1e-12 * np.eye(z.shape[1]), z.T @ (y - y0))
    return {"features": list(TASK_FEATURES), "mean": mean.tolist(),
            "std": [float(v) if math.isfinite(v) else None for v in std], "intercept": y0.tolist(),
            "coef": coef.tolist(), "ridge": float(ridge),
            # The prediction is clipped per gain to the tuned training gains' range: a linear map extrapolated
            # past them can leave the stable region (a tiny smoke fit on the platform tripped the force limit).
            "lo": y.min(axis=0).tolist(), "hi": y.max(axis=0).tolist()}


def predict_context(model: Mapping[str, Any], scenario: Mapping[str, Any], decades: float) -> list[float]:
    x = np.asarray(task_features(scenario))
    std = np.array([np.inf if v is None else v for v in model["std"]], dtype=float)
    z = (x - np.asarray(model["mean"])) / std
    m = np.asarray(model["intercept"]) + z @ np.asarray(model["coef"])
    m = np.clip(m, np.asarray(model["lo"]), np.asarray(model["hi"]))
    return np.clip(m, -decades, decades).tolist()


# ------------------------------------------------------------------ a cell
def identify_cell(doc: dict[str, Any], ident: IdentSettings, runner: Runner, *, quiet: bool = True
                  ) -> dict[str, Any]:
    """The cell's ``identification`` entry (the cell's other keys are not touched)."""
    import gymnasium as gym

    import tt_envs  # noqa: F401

    t0 = time.perf_counter()
    cell = make_cells([doc["robot"]], [doc["family"]])[0]
    settings = cell_settings(doc)
    n, k = ident.first, ident.replicas
    if n > len(cell.heldout.scenarios):
        raise ConfigError(f"--ident-first={n} must be <= {len(cell.heldout.scenarios)} (the cell's held-out set)")
    law = doc["best_constant_law"]
    ld = doc["laws"][law]
    names = list(ld["log10_multipliers"])
    x_best = [float(ld["log10_multipliers"][g]) for g in names]
    decades = float(ld["gain_decades"])
    key = kwargs_json(eval_kwargs(cell, settings, law, decades))
    lo, hi = bias_range(cell, settings, law, decades)
    blocks = replica_seeds(cell, settings, ident)
    ctx_seeds = context_seeds(cell, settings, ident.context_scenarios)
    old_rows = {r["index"]: r for r in doc.get("scenarios", [])}
    recompute = [i for i in range(n) if ident.recompute_oracle or i not in old_rows]
    oracle_settings = settings  # the old oracle exactly as `tt-headroom run` ran it (its trials and seeds)
    total = (n * ident.oracle_trials * k + len(recompute) * settings.oracle_trials
             + ident.context_scenarios * ident.context_trials * k + n + len(cell.heldout.scenarios))
    bar = _progress(total, f"{cell.name} identify {LAW_SHORT[law]}", quiet)
    episodes = 0
    rows: list[dict[str, Any]] = []
    try:
        # Held-out scenarios: the identifiable oracle (tuned on replicas, scored on the episode) and the old one.
        for i in range(n):
            reps = replicas_of(cell.heldout.scenarios[i], blocks[i], lo, hi)
            st = tune_single(replica_objective(runner, reps, _constant_task(cell, key)), np.array(x_best), decades,
                             ident.oracle_trials, settings.oracle_sigma, settings.seed + 1000 * i + 250, "cma", bar,
                             per_trial=k)
            x = st.xs[st.best_index]
            res = runner.run([EpisodeTask(cell.env_id, key, "constant", tuple(float(v) for v in x),
                                          settings.eval_seed + i, _scenario_items(cell, i))])[0]
            bar.update(1)
            episodes += st.episodes + 1
            if i in recompute:
                oc = oracle_constant_search(cell, oracle_settings, law, decades, x_best, i, runner, bar)
                episodes += oc.episodes
                oracle = {"oracle_constant": oc.best_value,
                          "oracle_constant_log10": [float(v) for v in oc.xs[oc.best_index]],
                          "oracle_constant_source": "identify"}
            else:
                r = old_rows[i]
                oracle = {"oracle_constant": r["oracle_constant"], "oracle_constant_log10": r["oracle_constant_log10"],
                          "oracle_constant_source": "cell"}
            rows.append({"index": i, "name": cell.heldout.scenarios[i]["name"], "seed": settings.eval_seed + i,
                         "best_constant": float(ld["heldout_costs"][i]), **oracle,
                         "identifiable_oracle": res.cost, "identifiable_oracle_ended_early": res.penalised,
                         "identifiable_oracle_log10": [float(v) for v in x],
                         "replica_objective": st.best_value, "replica_objective_best_constant": st.values[0],
                         "replica_seeds": [s for s, _ in reps],
                         "replica_biases": [dict(sc)["sensor_bias"] for _, sc in reps],
                         "heldout_bias": float(cell.heldout.scenarios[i]["sensor_bias"]),
                         "curve": _curve(st)})
        # Task context: per-scenario identifiable constants on M training scenarios, then the regression.
        env = gym.make(cell.env_id, **train_kwargs(cell, settings, law, decades))
        try:
            train_scen = []
            for s in ctx_seeds:
                env.reset(seed=s)
                train_scen.append(dict(env.unwrapped.scenario))
        finally:
            env.close()
        training = []
        for m, (s, sc) in enumerate(zip(ctx_seeds, train_scen, strict=True)):
            reps = replicas_of(sc, blocks[n + m], lo, hi)
            st = tune_single(replica_objective(runner, reps, _constant_task(cell, key)), np.array(x_best), decades,
                             ident.context_trials, settings.oracle_sigma, settings.seed + 1000 * m + 750, "cma", bar,
                             per_trial=k)
            episodes += st.episodes
            training.append({"seed": s, "task": {f: float(sc[f]) for f in TASK_FEATURES},
                             "log10": [float(v) for v in st.xs[st.best_index]], "objective": st.best_value,
                             "objective_best_constant": st.values[0], "replica_seeds": [r for r, _ in reps],
                             "replica_biases": [dict(c)["sensor_bias"] for _, c in reps]})
        model = fit_context([task_features(t["task"]) for t in training], [t["log10"] for t in training],
                            ident.context_ridge)
        preds = [predict_context(model, sc, decades) for sc in cell.heldout.scenarios]
        res_all = runner.run([EpisodeTask(cell.env_id, key, "constant", tuple(p), settings.eval_seed + i,
                                          _scenario_items(cell, i)) for i, p in enumerate(preds)])
        bar.update(len(preds))
        episodes += len(preds)
    finally:
        bar.close()
    for r in rows:  # the first N of the held-out scores (all of them are kept in task_context_map)
        r["task_context"] = res_all[r["index"]].cost
    mean = lambda key_: float(np.mean([r[key_] for r in rows]))  # noqa: E731
    bc, io = mean("best_constant"), mean("identifiable_oracle")
    wall = time.perf_counter() - t0
    return {
        "n_oracle": n, "replicas": k, "law": law, "gain_names": names, "gain_decades": decades,
        "best_constant": bc, "best_constant_all": float(ld["heldout_mean"]),
        "identifiable_oracle": io, "oracle_constant": mean("oracle_constant"),
        "task_context": mean("task_context"), "task_context_all": float(np.mean([r.cost for r in res_all])),
        "identifiable_headroom": (bc - io) / bc if bc > 0 else None,
        "scenarios": rows,
        "task_context_map": {"model": model, "training": training,
                             "heldout_log10": preds, "heldout_costs": [r.cost for r in res_all],
                             "heldout_ended_early": [r.penalised for r in res_all]},
        "bias_range": [lo, hi],
        "settings": {**dataclasses.asdict(ident), "oracle_sigma": settings.oracle_sigma, "seed": settings.seed,
                     "eval_seed": settings.eval_seed, "replica_stream": settings.seed + REPLICA_STREAM,
                     "bias_tag": BIAS_TAG, "context_seeds": ctx_seeds, "task_features": list(TASK_FEATURES),
                     "old_oracle_trials": settings.oracle_trials},
        "episodes": episodes, "wall_time_s": wall, "wall_time_per_episode_s": wall / max(episodes, 1),
        "definition": "identifiable oracle: per held-out scenario, CMA-ES on K replicas (fresh noise seed, sensor "
                      "bias re-drawn from its range), warm-started at the best constant, scored on the held-out "
                      "episode; task context: ridge map task -> log10 gains fitted on training scenarios' "
                      "identifiable constants (studies/headroom/identify.py)",
    }


# ------------------------------------------------------------------ report (cell files only)
SUMMARY_FIELDS = ("robot", "family", "n_oracle", "best_constant", "identifiable_oracle", "identifiable_headroom",
                  "oracle_constant", "task_context")


def _share(bc: float, x: float) -> float | None:
    return (bc - x) / bc if bc and math.isfinite(bc) and bc > 0 else None


def summary_row(doc: Mapping[str, Any]) -> dict[str, Any]:
    d = doc["identification"]
    rows = d["scenarios"]
    bc = d["best_constant"]
    wins = sum(r["identifiable_oracle"] < r["best_constant"] for r in rows)
    return {
        "robot": doc["robot"], "family": doc["family"], "n_oracle": d["n_oracle"], "replicas": d["replicas"],
        "law": d["law"], "best_constant": bc, "identifiable_oracle": d["identifiable_oracle"],
        "identifiable_headroom": d["identifiable_headroom"], "oracle_constant": d["oracle_constant"],
        "oracle_constant_headroom": _share(bc, d["oracle_constant"]), "task_context": d["task_context"],
        "task_context_headroom": _share(bc, d["task_context"]),
        "best_constant_all": d["best_constant_all"], "task_context_all": d["task_context_all"],
        "identifiable_oracle_wins": int(wins),
        "identifiable_oracle_ended_early": int(sum(r["identifiable_oracle_ended_early"] for r in rows)),
        "task_context_ended_early_all": int(sum(d["task_context_map"]["heldout_ended_early"])),
        "context_scenarios": d["settings"]["context_scenarios"],
        "oracle_constant_recomputed": [r["index"] for r in rows if r["oracle_constant_source"] == "identify"],
    }


def summary_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = ["# Identifiable oracle and task-context constant", "",
             "Held-out mean cost (-return) over the first N held-out scenarios of each cell (all 20 in the last "
             "two columns). identifiable oracle: one constant per scenario tuned on K replicas of it (fresh noise "
             "seed, sensor bias re-drawn from its range), scored on the held-out episode. oracle constant: tuned "
             "on the held-out episode itself. task context: gains from a ridge map of (desired force, amplitude, "
             "period) fitted on training scenarios. Shares are (best constant - x) / best constant. wins: "
             "scenarios where the identifiable oracle beats the best constant. Written by tt-headroom "
             "identify-report from results/headroom/cells/*.json (studies/headroom/identify.py).", "",
             "| robot | family | law | N | K | best constant | identifiable oracle | identifiable headroom | "
             "oracle constant | its share | task context | its share | wins | best constant (all) | "
             "task context (all) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['robot']} | {r['family']} | {LAW_SHORT.get(r['law'], r['law'])} | {r['n_oracle']} | "
                     f"{r['replicas']} | {fmt(r['best_constant'])} | {fmt(r['identifiable_oracle'])} | "
                     f"{fmt(r['identifiable_headroom'], True)} | {fmt(r['oracle_constant'])} | "
                     f"{fmt(r['oracle_constant_headroom'], True)} | {fmt(r['task_context'])} | "
                     f"{fmt(r['task_context_headroom'], True)} | {r['identifiable_oracle_wins']}/{r['n_oracle']} | "
                     f"{fmt(r['best_constant_all'])} | {fmt(r['task_context_all'])} |")
    lines.append("")
    return "\n".join(lines)
