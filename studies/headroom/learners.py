"""``tt-headroom learn``: learners that identify the scenario, then hold gains chosen for it (issue 22, part 2).

Every learner here has one shape, so that its first action is the cell's own and only its choice differs:

1. for the first agent step (``T_id``, ``--t-id``, default 1 s) it holds the cell's best constant, the
   gains every held-out comparison starts from (the first action is the constant: safe by construction);
2. at ``T_id`` it reads a feature vector ``phi`` of what the controller saw in that step (:data:`FEATURES`:
   the commanded task from the ``task`` block, the online stiffness estimate and contact fraction from the
   ``adapt`` block, the step's force and position error integrals and its peak normal force from ``info``);
3. it switches once to gains ``g(phi)`` (log10 multipliers, clipped to the gains its training saw) and
   holds them to the end of the episode.

The learners differ in ``g``:

* ``sysid`` (SysID + lookup): ``M`` (``--label-scenarios``, >= 100) *training* scenarios each get an oracle
  label, the ``g`` that minimises the mean cost of ``--label-replicas`` replicas of the scenario (fresh noise
  seed, sensor bias re-drawn: :func:`studies.headroom.identify.replicas_of`), found by CMA-ES warm-started
  at the best constant (``--label-trials`` trials). ``phi`` of each training scenario comes from its own
  first step. ``g`` is a nearest-neighbour average or a ridge regression of the labels on the standardised
  features, whichever has the lower leave-one-out error on the labels (choices from the training labels only);
* ``contextual`` (a contextual gain policy tuned black-box): ``g(phi) = b + W z(phi)`` with ``z`` the
  features standardised over a pool of training scenarios; ``(W, b)`` by CMA-ES started at
  ``W = 0, b = best constant`` (the constant itself is the first candidate), each generation scored on a
  fresh batch of ``--batch`` training scenarios (all candidates of a generation on the same batch);
* ``teacher_student`` (RMA-style: :mod:`studies.headroom.teacher`): an SB3 PPO teacher sees the privileged
  scenario parameters and picks, once per episode, gains within ``--teacher-span`` decades of the best
  constant (``--teacher-episodes`` training scenarios, one episode each); a student MLP regresses the
  teacher's gains on ``phi`` of ``--student-scenarios`` further training scenarios (probes), or the
  labels' mean where the MLP does not predict held-back labels better.

The *budget-matched constant* is the cell's best constant re-searched (same law, same box, the cell's
search: Latin hypercube then CMA-ES restarts) with the learner's whole episode count, oracle labels and
feature probes included; the extra budget goes into more training scenarios per trial (the cell's 128
trials are kept), which is where a constant tuned on 6 scenarios is weakest. The search depends on the cell
and the episode count alone, so a learner with another's count shares that learner's constant (its entry
says ``shared_from``): teacher_student's default budget is sysid's.

Seeds: a learner seed draws its own training scenarios (a stream of ``--seed + LEARNER_STREAM + 1000 *
seed``) minus every held-out draw and evaluation seed; held-out scenarios are only scored, never seen in
any choice. Results go to ``results/identification/learners/CELL.json``, one entry per (learner, seed),
written atomically as each finishes (a rerun skips what is there).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from agents.config import ConfigError
from studies.headroom.cells import (
    LAW_SHORT,
    _progress,
    evaluate_heldout,
    search_constant,
    search_summary,
    tune_single,
)
from studies.headroom.episodes import Runner
from studies.headroom.identify import (
    replica_objective,
    replicas_of,
    summary_markdown,
    summary_row,
)
from studies.headroom.report import fmt
from studies.headroom.switch import (
    FEATURES,
    CellContext,
    GainMap,
    LearnSettings,
    SwitchTask,
    _standardise,
    run_switch,
    sysid_episodes,
)

#: Offset of the label replicas' seed stream (per learner seed).
LABEL_REPLICA_STREAM = 15485863
LEARNERS = ("sysid", "contextual", "teacher_student")
#: Learners whose entries hold per-scenario gain labels (``labels``, ``training_phi``), the figure's first.
LABELLED = ("sysid", "teacher_student")


def check_learn_settings(s: LearnSettings) -> None:
    for name, v in (("--label-scenarios", s.label_scenarios), ("--label-replicas", s.label_replicas),
                    ("--label-trials", s.label_trials), ("--pool", s.pool), ("--batch", s.batch),
                    ("--generations", s.generations)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{name}={v!r} must be an integer >= 1")
    if s.label_scenarios < 2:
        raise ConfigError(f"--label-scenarios={s.label_scenarios} must be >= 2 (a lookup needs neighbours)")
    if s.batch > s.pool:
        raise ConfigError(f"--batch={s.batch} must be <= --pool={s.pool}")
    if not (math.isfinite(s.t_id) and s.t_id > 0):
        raise ConfigError(f"--t-id={s.t_id!r} must be a number of seconds > 0")
    if not (math.isfinite(s.sigma) and s.sigma > 0):
        raise ConfigError(f"--sigma={s.sigma!r} must be a number > 0")
    bad = [x for x in s.learners if x not in LEARNERS]
    if bad or not s.learners:
        raise ConfigError(f"--learners={list(s.learners)!r}: allowed {list(LEARNERS)}")
    if not s.seeds or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in s.seeds):
        raise ConfigError(f"--seeds={list(s.seeds)!r} must be integers >= 0")
    if "teacher_student" in s.learners:
        # Checked only when the learner runs: the default --teacher-episodes follows sysid's budget, which a
        # tiny sysid run can push below zero.
        for name, v, least in (("--teacher-episodes", s.teacher_episodes, 1),
                               ("--teacher-rollout", s.teacher_rollout, 2),
                               ("--student-scenarios", s.student_scenarios, 4)):
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ConfigError(f"{name}={v!r} must be an integer >= {least}"
                                  + (" (default: the sysid budget minus --student-scenarios)"
                                     if name == "--teacher-episodes" else ""))
        if s.teacher_episodes % s.teacher_rollout:
            raise ConfigError(f"--teacher-episodes={s.teacher_episodes} must be a multiple of --teacher-rollout="
                              f"{s.teacher_rollout} (PPO updates on whole rollouts)")
        if not (isinstance(s.teacher_span, (int, float)) and math.isfinite(s.teacher_span) and s.teacher_span > 0):
            raise ConfigError(f"--teacher-span={s.teacher_span!r} must be a number of decades > 0")



# ------------------------------------------------------------------ (a) SysID + lookup
def _loo_knn(z: np.ndarray, y: np.ndarray, k: int) -> float:
    d = np.linalg.norm(z[:, None, :] - z[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    near = np.argsort(d, axis=1, kind="stable")[:, :k]
    return float(np.mean((y[near].mean(axis=1) - y) ** 2))


def _loo_ridge(z: np.ndarray, y: np.ndarray, lam: float) -> tuple[float, np.ndarray, np.ndarray]:
    a = np.hstack([z, np.ones((len(z), 1))])
    pen = lam * np.eye(a.shape[1])
    pen[-1, -1] = 0.0  # the intercept is not penalised
    h = a @ np.linalg.solve(a.T @ a + pen, a.T)
    coef = np.linalg.solve(a.T @ a + pen, a.T @ y)
    resid = (y - h @ y) / (1.0 - np.diag(h))[:, None]  # exact leave-one-out residuals of a linear smoother
    return float(np.mean(resid ** 2)), coef[:-1].T, coef[-1]


def fit_lookup(phis: np.ndarray, labels: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[GainMap, dict]:
    mean, std = _standardise(phis)
    z = (phis - mean) / std
    cands: list[tuple[float, str, Any]] = []
    for k in (1, 3, 5, 8, 13, 21):
        if k < len(z):
            cands.append((_loo_knn(z, labels, k), f"knn k={k}", k))
    for lam in (0.1, 1.0, 10.0, 100.0, 1000.0):
        err, w, b = _loo_ridge(z, labels, lam)
        cands.append((err, f"ridge lambda={lam:g}", (w, b)))
    # The constant (the labels' mean) as a candidate: a lookup that cannot beat it should not pretend to.
    cands.append((float(np.mean((labels - labels.mean(axis=0)) ** 2) * len(z) / max(len(z) - 1, 1)), "mean", None))
    err, name, par = min(cands, key=lambda c: c[0])
    common = dict(lo=tuple(lo.tolist()), hi=tuple(hi.tolist()), mean=tuple(mean.tolist()), std=tuple(std.tolist()),
                  zlo=tuple(z.min(axis=0).tolist()), zhi=tuple(z.max(axis=0).tolist()))
    if name.startswith("knn"):
        g = GainMap("knn", b=tuple(labels.mean(axis=0).tolist()), train_z=tuple(z.ravel().tolist()),
                    train_y=tuple(labels.ravel().tolist()), k=int(par), **common)
    elif name.startswith("ridge"):
        w, b = par
        g = GainMap("linear", b=tuple(np.asarray(b).tolist()), w=tuple(np.asarray(w).ravel().tolist()), **common)
    else:
        g = GainMap("linear", b=tuple(labels.mean(axis=0).tolist()), w=(0.0,) * (labels.shape[1] * z.shape[1]),
                    **common)
    return g, {"chosen": name, "loo_mse": err, "candidates": {c[1]: c[0] for c in cands}}


def learn_sysid(ctx: CellContext, ls: LearnSettings, seed: int, runner: Runner, bar: Any) -> dict[str, Any]:
    from agents.tune import training_seeds as stream

    m, k = ls.label_scenarios, ls.label_replicas
    seeds = ctx.training_stream(seed, m)
    scen = ctx.scenarios_of(seeds)
    probes = runner.run(ctx.train_tasks(seeds, scen, None), fn=run_switch)
    bar.update(len(probes))
    phis = np.array([p.phi for p in probes])
    bad = ctx.cell.forbidden_seeds(ctx.settings.eval_seed) | set(seeds)
    rep_seeds = [s for s in stream(ctx.settings.seed + LABEL_REPLICA_STREAM + 1000 * seed, m * k + len(bad))
                 if s not in bad][:m * k]
    lo_b, hi_b = ctx.bias
    labels, label_info = [], []
    episodes = len(probes)
    for j, sc in enumerate(scen):
        reps = replicas_of(sc, rep_seeds[j * k:(j + 1) * k], lo_b, hi_b)

        def task(x: np.ndarray, s: int, r: Any) -> SwitchTask:
            return SwitchTask(ctx.cell.env_id, ctx.key, tuple(ctx.x_best),
                              GainMap.constant(x, ctx.decades), s, r)

        st = tune_single(replica_objective(runner, reps, task, fn=run_switch), np.array(ctx.x_best), ctx.decades,
                         ls.label_trials, ctx.settings.oracle_sigma, ctx.settings.seed + 7 * seed + 1000 * j + 333,
                         "cma", bar, per_trial=k)
        episodes += st.episodes
        labels.append(st.xs[st.best_index])
        label_info.append({"seed": int(seeds[j]), "objective": st.best_value, "objective_best_constant": st.values[0]})
    labels_a = np.array(labels)
    gmap, choice = fit_lookup(phis, labels_a, labels_a.min(axis=0), labels_a.max(axis=0))
    return {"gmap": gmap, "episodes": episodes, "fit": choice, "training_seeds": [int(s) for s in seeds],
            "labels": labels_a.tolist(), "training_phi": phis.tolist(), "label_objectives": label_info}


# ------------------------------------------------------------------ (b) contextual linear policy, CMA-ES
def learn_contextual(ctx: CellContext, ls: LearnSettings, seed: int, runner: Runner, bar: Any) -> dict[str, Any]:
    from cmaes import CMA

    seeds = ctx.training_stream(seed, ls.pool, offset=ls.label_scenarios)  # disjoint from sysid's labels
    scen = ctx.scenarios_of(seeds)
    probes = runner.run(ctx.train_tasks(seeds, scen, None), fn=run_switch)
    bar.update(len(probes))
    phis = np.array([p.phi for p in probes])
    mean, std = _standardise(phis)
    n, f = len(ctx.names), phis.shape[1]
    lo, hi = np.full(n, -ctx.decades), np.full(n, ctx.decades)

    zs = (phis - mean) / std

    def gmap_of(theta: np.ndarray) -> GainMap:
        return GainMap("linear", b=tuple(theta[:n].tolist()), w=tuple(theta[n:].tolist()), lo=tuple(lo.tolist()),
                       hi=tuple(hi.tolist()), mean=tuple(mean.tolist()), std=tuple(std.tolist()),
                       zlo=tuple(zs.min(axis=0).tolist()), zhi=tuple(zs.max(axis=0).tolist()))

    theta0 = np.concatenate([ctx.x_best, np.zeros(n * f)])
    bounds = np.array([[-ctx.decades, ctx.decades]] * n + [[-2.0 * ctx.decades, 2.0 * ctx.decades]] * (n * f))
    opt = CMA(mean=theta0, sigma=ls.sigma, bounds=bounds, seed=int(ctx.settings.seed + 31 * seed + 17))
    rng = np.random.default_rng([ctx.settings.seed, seed, 0x63747874])  # "ctxt"
    episodes = len(probes)
    history = []
    best_theta, best_val = theta0, math.inf
    for g in range(ls.generations):
        idx = rng.choice(len(seeds), size=ls.batch, replace=False)
        cands = [theta0.copy()] if g == 0 else []  # the constant itself competes in the first generation
        cands += [opt.ask() for _ in range(opt.population_size)]
        tasks = [t for th in cands for t in ctx.train_tasks([seeds[i] for i in idx], [scen[i] for i in idx],
                                                           gmap_of(th))]
        res = runner.run(tasks, fn=run_switch)
        episodes += len(res)
        bar.update(len(res))
        vals = [float(np.mean([r.cost for r in res[j * ls.batch:(j + 1) * ls.batch]])) for j in range(len(cands))]
        told = list(zip(cands, vals, strict=True))[1:] if g == 0 else list(zip(cands, vals, strict=True))
        opt.tell([(th, v) for th, v in told])
        history.append({"generation": g, "episodes": episodes, "best": min(vals), "mean": float(np.mean(vals))})
        j = int(np.argmin(vals))
        if vals[j] < best_val:  # noisy (each generation its own batch); the final pick is the CMA mean below
            best_val, best_theta = vals[j], cands[j]
    # The policy returned is the distribution's mean (the average of good candidates, less fitted to one batch
    # than the single best draw).
    theta = np.clip(opt.mean, bounds[:, 0], bounds[:, 1])
    return {"gmap": gmap_of(theta), "episodes": episodes, "theta": theta.tolist(), "history": history,
            "pool_seeds": [int(s) for s in seeds], "best_batch_theta": np.asarray(best_theta).tolist()}


# ------------------------------------------------------------------ budget-matched constant
def budget_matched(ctx: CellContext, episodes: int, runner: Runner, quiet: bool) -> dict[str, Any]:
    """The cell's best-constant search with ``episodes`` episodes: its trials kept, more scenarios per trial."""
    per_trial = max(ctx.settings.per_trial, episodes // int(ctx.settings.trials))
    trials = max(1, episodes // per_trial)  # a budget below the cell's own gets fewer trials, not more
    s = dataclasses.replace(ctx.settings, per_trial=per_trial, budget=per_trial * trials)
    state, names, nominal = search_constant(ctx.cell, s, ctx.law, ctx.decades, runner, quiet=quiet,
                                            carry=[ctx.x_best])
    summ = search_summary(state, ctx.decades, names)

    # evaluate_heldout reads law, gain_decades and log10_multipliers and sets the held-out fields.
    ls = SimpleNamespace(law=ctx.law, gain_decades=ctx.decades, log10_multipliers=summ["best_log10_multipliers"])
    evaluate_heldout(ctx.cell, s, ls, runner)
    return {"episodes": state.episodes,
            "per_trial": per_trial, "trials": trials, "log10_multipliers": summ["best_log10_multipliers"],
            "training_objective": summ["best_objective"], "heldout_costs": list(ls.heldout_costs),
            "heldout_ended_early": [bool(v) for v in ls.heldout_early], "edge": summ["edge"]}


# ------------------------------------------------------------------ a cell
def _learner(name: str) -> Any:
    if name == "teacher_student":
        from studies.headroom.teacher import learn_teacher_student  # torch and SB3 only when it runs

        return learn_teacher_student
    return {"sysid": learn_sysid, "contextual": learn_contextual}[name]


def _episodes(runs: Mapping[str, Any]) -> int | None:
    """A learner's episode count (its largest over seeds), None before it has run."""
    return int(max(r["episodes"] for r in runs.values())) if runs else None


def learner_path(out: Path, cell_name: str) -> Path:
    return out / "learners" / f"{cell_name}.json"


def learn_cell(doc: dict[str, Any], ls: LearnSettings, runner: Runner, out: Path, *, quiet: bool = True
               ) -> dict[str, Any]:
    """Every (learner, seed) of a cell not yet in its file, then the budget-matched constants; the file is
    rewritten atomically after each."""
    from baselines.io import atomic_write_json

    ctx = CellContext.of(doc, ls.t_id)
    path = learner_path(out, ctx.cell.name)
    rec: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else {}
    want = {"robot": doc["robot"], "family": doc["family"], "law": ctx.law, "gain_names": ctx.names,
            "best_constant_log10": ctx.x_best.tolist(), "t_id": ls.t_id}
    if rec and any(rec.get(k) != v for k, v in want.items()):
        raise ConfigError(f"{path}: was computed with other settings ({ {k: rec.get(k) for k in want} }); "
                          "remove it or use another --out")
    rec.update(want)
    rec.setdefault("features", [n for n, _ in FEATURES])
    rec.setdefault("learners", {})
    nh = len(ctx.cell.heldout.scenarios)
    if "best_constant_switch_env" not in rec:
        # The best constant in the learners' env (agent step T_id), so that the safety count and the all-20
        # means compare like with like. Since 0.4 the protective stop acts at the physics step, so an early
        # end costs the same here as in the cell's one-decision scoring (before, it was charged less there).
        fixed = GainMap.constant(ctx.x_best, ctx.decades)
        res = runner.run(ctx.heldout_tasks(fixed), fn=run_switch)
        rec["best_constant_switch_env"] = {"heldout_costs": [r.cost for r in res],
                                           "heldout_ended_early": [r.penalised for r in res]}
        atomic_write_json(path, rec)
    for name in ls.learners:
        for seed in ls.seeds:
            runs = rec["learners"].setdefault(name, {})
            if str(seed) in runs:
                continue
            t0 = time.perf_counter()
            total = {"sysid": sysid_episodes(ls), "contextual": ls.pool + ls.generations * ls.batch * 16,
                     "teacher_student": ls.teacher_episodes + ls.student_scenarios}[name] + nh
            bar = _progress(total, f"{ctx.cell.name} {name} seed {seed}", quiet)
            try:
                fit = _learner(name)(ctx, ls, seed, runner, bar)
                res = runner.run(ctx.heldout_tasks(fit["gmap"]), fn=run_switch)
                bar.update(len(res))
            finally:
                bar.close()
            gmap = fit.pop("gmap")
            runs[str(seed)] = {
                "episodes": fit["episodes"], "heldout_costs": [r.cost for r in res],
                "heldout_ended_early": [r.penalised for r in res], "heldout_phi": [list(r.phi) for r in res],
                "heldout_x1": [list(r.x1) for r in res], "gain_map": dataclasses.asdict(gmap),
                "wall_time_s": time.perf_counter() - t0, **fit,
                "settings": dataclasses.asdict(ls) | {"seed": seed}}
            atomic_write_json(path, rec)
            if not quiet:
                print(f"tt-headroom: {ctx.cell.name} {name} seed {seed}: held-out mean "
                      f"{np.mean([r.cost for r in res]):.4g} ({fit['episodes']} episodes)")
    if ls.budget_matched:
        bm = rec.setdefault("budget_matched", {})
        for name in ls.learners:
            runs = rec["learners"].get(name, {})
            if not runs or name in bm:
                continue
            eps = _episodes(runs)
            # The search is a function of the cell and the episode count alone, so another learner's constant
            # with the same count is the one this search would find: shared, not re-run.
            same = [o for o, b in sorted(bm.items())
                    if "shared_from" not in b and _episodes(rec["learners"].get(o, {})) == eps]
            entry = {**bm[same[0]], "shared_from": same[0]} if same else budget_matched(ctx, eps, runner, quiet)
            bm[name] = entry
            atomic_write_json(path, rec)
            if not quiet:
                print(f"tt-headroom: {ctx.cell.name} budget-matched constant for {name} ({eps} episodes, "
                      f"{LAW_SHORT[ctx.law]}" + (f", shared with {same[0]}" if same else "")
                      + f"): held-out mean {np.mean(entry['heldout_costs']):.4g}")
    return rec


# ------------------------------------------------------------------ numbers for the report
def bootstrap_rel_change(learner: np.ndarray, base: np.ndarray, n_boot: int = 10000, seed: int = 0
                         ) -> tuple[float, float]:
    """95 % interval of ``(mean learner - mean base) / mean base`` resampling scenarios and seeds.

    ``learner``: seeds x scenarios, ``base``: scenarios (the same episodes). Each draw resamples the
    seeds (rows) and, independently, the scenarios (columns, with the base alongside)."""
    from agents.stats import bootstrap

    learner, base = np.asarray(learner, dtype=float), np.asarray(base, dtype=float)

    def rel(rows: np.ndarray, cols: np.ndarray) -> float:
        bb = base[cols].mean()
        return float((learner[np.ix_(rows, cols)].mean() - bb) / bb)

    return bootstrap(learner, n_boot, seed, statistic=rel)


def learner_rows(doc: Mapping[str, Any], rec: Mapping[str, Any]) -> tuple[dict[str, Any], float | None]:
    """The ``learners`` entry of a summary row (issue 22's schema) and the budget-matched constant's mean
    over the first N (the largest-budget learner's), from a cell file and its learner file."""
    d = doc["identification"]
    n = int(d["n_oracle"])
    law = d["law"]
    own = rec.get("best_constant_switch_env")  # the same constant, scored at the learners' agent step
    bc_all_costs = np.asarray(own["heldout_costs"] if own else doc["laws"][law]["heldout_costs"], dtype=float)
    bc_early = [bool(v) for v in (own["heldout_ended_early"] if own else
                                  doc["laws"][law].get("heldout_ended_early", [False] * len(bc_all_costs)))]
    bc, io = float(d["best_constant"]), float(d["identifiable_oracle"])
    target = bc - 0.5 * (bc - io)
    out: dict[str, Any] = {}
    bm_all = rec.get("budget_matched", {})
    for name, runs in sorted(rec.get("learners", {}).items()):
        seeds = sorted(runs, key=int)
        costs = np.array([runs[s]["heldout_costs"] for s in seeds], dtype=float)  # seeds x all held-out
        first = costs[:, :n]
        mean = float(first.mean())
        lo, hi = bootstrap_rel_change(first, bc_all_costs[:n])
        per_scen = first.mean(axis=0)
        early = [int(sum(runs[s]["heldout_ended_early"])) for s in seeds]
        entry: dict[str, Any] = {
            "seeds": [{"seed": int(s), "mean": float(first[j].mean()), "mean_all": float(costs[j].mean()),
                       "episodes": int(runs[s]["episodes"]), "ended_early_all": early[j],
                       "fit": runs[s].get("fit", {}).get("chosen")} for j, s in enumerate(seeds)],
            "mean": mean, "mean_all": float(costs.mean()),
            "rel_change": (mean - bc) / bc, "rel_change_ci95": [lo, hi],
            "share_of_headroom": (bc - mean) / (bc - io) if bc - io > 0 else None,
            "takes_half": bool(mean <= target and hi < 0), "target": target,
            "shortfall": max(0.0, mean - target),
            "wins": int(sum(per_scen < bc_all_costs[:n] - 1e-9)), "n": n,
            "episodes": int(max(runs[s]["episodes"] for s in seeds)),
            "ended_early_all_max": max(early), "best_constant_ended_early_all": int(sum(bc_early)),
            "best_constant_all_switch_env": float(bc_all_costs.mean()),
            "safe": bool(max(early) <= sum(bc_early)),
        }
        bm = bm_all.get(name)
        if bm is not None:
            bmc = np.asarray(bm["heldout_costs"], dtype=float)
            entry["budget_matched_constant"] = float(bmc[:n].mean())
            entry["budget_matched_constant_all"] = float(bmc.mean())
            entry["budget_matched_episodes"] = int(bm["episodes"])
            entry["rel_change_vs_budget_matched_ci95"] = list(bootstrap_rel_change(first, bmc[:n]))
            entry["beats_budget_matched"] = bool(entry["rel_change_vs_budget_matched_ci95"][1] < 0)
            if "shared_from" in bm:
                entry["budget_matched_shared_from"] = bm["shared_from"]
        if all("teacher" in runs[s] for s in seeds):
            # The privileged teacher on the same held-out episodes (scored, never chosen on): the student's
            # result against what the teacher it copies reaches.
            tc = np.array([runs[s]["teacher"]["heldout_costs"] for s in seeds], dtype=float)
            entry["teacher_mean"] = float(tc[:, :n].mean())
            entry["teacher_rel_change"] = (entry["teacher_mean"] - bc) / bc
            entry["student_chosen"] = [runs[s]["fit"]["chosen"] for s in seeds]
        out[name] = entry
    bm_mean = None
    if bm_all:
        top = max(bm_all.values(), key=lambda b: b["episodes"])
        bm_mean = float(np.mean(top["heldout_costs"][:n]))
    return out, bm_mean


def learners_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = ["## Learners that identify, then switch once", "",
             "Each learner holds the best constant for the first T_id, reads features of that step (the task block, "
             "the adapt block's stiffness estimate and contact fraction, the step's error integrals and peak force) "
             "and switches once to gains chosen for them (studies/headroom/learners.py). Means over the same first "
             "N held-out scenarios as the table above, over 3 seeds; the interval is a 95 % bootstrap over "
             "scenarios x seeds of the change relative to the best constant. target: best constant - 0.5 x "
             "(best constant - identifiable oracle). budget-matched: the best constant re-searched with the "
             "learner's episodes (labels and probes included). ended early: most held-out episodes (of all 20) "
             "any seed ended at the force limit or diverged, against the best constant's on the same episodes.", "",
             "headroom over the budget-matched constant: (budget-matched - identifiable oracle) / budget-matched, "
             "what is left for identification once the constant gets a learner's budget.", "",
             "| robot | family | learner | mean | change vs best constant [95 % CI] | share of headroom | target | "
             "takes half | short by | wins | episodes/seed | budget-matched constant | beats it [CI] | "
             "ended early (learner / constant) | mean (all) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for name, e in r.get("learners", {}).items():
            lo, hi = e["rel_change_ci95"]
            bm = e.get("budget_matched_constant")
            bci = e.get("rel_change_vs_budget_matched_ci95")
            lines.append(
                f"| {r['robot']} | {r['family']} | {name} | {fmt(e['mean'])} | {100 * e['rel_change']:+.1f} % "
                f"[{100 * lo:+.1f}, {100 * hi:+.1f}] | {fmt(e['share_of_headroom'], True)} | {fmt(e['target'])} | "
                f"{'yes' if e['takes_half'] else 'no'} | {fmt(e['shortfall'])} | {e['wins']}/{e['n']} | "
                f"{e['episodes']} | {fmt(bm)} | "
                + ("-" if bci is None else f"{'yes' if e['beats_budget_matched'] else 'no'} "
                   f"[{100 * bci[0]:+.1f}, {100 * bci[1]:+.1f}] %")
                + f" | {e['ended_early_all_max']} / {e['best_constant_ended_early_all']} | {fmt(e['mean_all'])} |")
    lines.append("")
    ts = [(r, r["learners"]["teacher_student"]) for r in rows if "teacher_mean" in r.get("learners", {}).get(
        "teacher_student", {})]
    if ts:
        lines += ["teacher_student's teacher: the PPO teacher's own gains (chosen on the privileged scenario "
                  "parameters) on the same held-out episodes, scored only; the student copies it from the features. "
                  "student: the model the validation split chose per seed.", "",
                  "| robot | family | mean (student) | teacher | teacher's change vs best constant | "
                  "student model per seed |",
                  "|---|---|---|---|---|---|"]
        for r, e in ts:
            lines.append(f"| {r['robot']} | {r['family']} | {fmt(e['mean'])} | {fmt(e['teacher_mean'])} | "
                         f"{100 * e['teacher_rel_change']:+.1f} % | {', '.join(e['student_chosen'])} |")
        lines.append("")
    return "\n".join(lines)


def plot_gains(out: Path, docs: Sequence[Mapping[str, Any]]) -> Path | None:
    """One panel per cell with learners: the gain whose labels vary most against the feature most correlated
    with it; training labels (grey: sysid's oracle labels, else the teacher's), the held-out gains each learner
    switched to (seed 0), the best constant (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.io import atomic_write_bytes

    panels = []
    for doc in docs:
        lp = learner_path(out, f"{doc['robot']}-{doc['family']}")
        if not lp.is_file():
            continue
        rec = json.loads(lp.read_text())
        src = next((n for n in LABELLED if rec.get("learners", {}).get(n)), None)
        if src is None:
            continue
        runs = rec["learners"][src]
        first = runs[sorted(runs, key=int)[0]]
        labels, phis = np.asarray(first["labels"]), np.asarray(first["training_phi"])
        g = int(np.argmax(labels.var(axis=0)))
        corr = [abs(np.corrcoef(phis[:, f], labels[:, g])[0, 1]) if phis[:, f].std() > 1e-12 else 0.0
                for f in range(phis.shape[1])]
        f = int(np.nanargmax(corr))
        panels.append((doc, rec, src, g, f))
    if not panels:
        return None
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
    for ax, (doc, rec, src, g, f) in zip(axes[0], panels, strict=True):
        runs = rec["learners"]
        first = runs[src][sorted(runs[src], key=int)[0]]
        ax.scatter(np.asarray(first["training_phi"])[:, f], np.asarray(first["labels"])[:, g], s=10, c="0.7",
                   label=f"training labels ({src}, seed 0)")
        for name, color in zip(LEARNERS, ("C0", "C1", "C2"), strict=True):
            if name not in runs:
                continue
            r = runs[name][sorted(runs[name], key=int)[0]]
            pts = [(p[f], x[g]) for p, x in zip(r["heldout_phi"], r["heldout_x1"], strict=True) if x]
            if pts:
                ax.scatter(*zip(*pts, strict=True), s=18, c=color, label=f"{name}: held-out switch (seed 0)")
        ax.axhline(rec["best_constant_log10"][g], ls="--", c="k", lw=1, label="best constant")
        ax.set_xlabel(rec["features"][f])
        ax.set_ylabel(f"log10 {rec['gain_names'][g]} / nominal")
        ax.set_title(f"{doc['robot']} {doc['family']}")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    path = out / "gains.png"
    atomic_write_bytes(path, buf.getvalue())
    return path


# ------------------------------------------------------------------ identify-report (cell and learner files only)
def write_summary(cells_dir: Path, out: Path) -> list[dict[str, Any]]:
    """``tt-headroom identify-report``: ``summary.json``, ``identification.md`` (and ``gains.png`` once a cell has
    learners) from the cell files that have an ``identification`` entry and their learner files; none written
    (and ``[]`` returned) while no cell has one."""
    from baselines.io import atomic_write_json, atomic_write_text

    paths = sorted((cells_dir / "cells").glob("*.json"))
    if not paths:  # a wrong --cells folder is an error; a map not yet identified is not (make eval runs this)
        raise ConfigError(f"--cells={str(cells_dir)!r} has no cell files (cells/*.json)")
    docs = []
    for p in paths:
        try:
            doc = json.loads(p.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{p}: not a readable cell file ({exc})") from None
        if "identification" in doc:
            docs.append(doc)
    if not docs:
        return []
    rows: list[dict[str, Any]] = []
    for d in docs:
        row = summary_row(d)
        lp = learner_path(out, f"{d['robot']}-{d['family']}")
        row["budget_matched_constant"], row["learners"] = None, {}
        if lp.is_file():
            try:
                rec = json.loads(lp.read_text())
            except (OSError, ValueError) as exc:
                raise ConfigError(f"{lp}: not a readable learner file ({exc})") from None
            row["learners"], row["budget_matched_constant"] = learner_rows(d, rec)
        bm = row["budget_matched_constant"]
        # What is left for identification once the constant is searched with a learner's budget.
        row["headroom_over_budget_matched"] = (bm - row["identifiable_oracle"]) / bm if bm else None
        rows.append(row)
    atomic_write_json(out / "summary.json", rows)
    md = summary_markdown(rows)
    if any(r["learners"] for r in rows):
        md += "\n" + learners_markdown(rows)
        plot_gains(out, docs)
    atomic_write_text(out / "identification.md", md)
    return rows
