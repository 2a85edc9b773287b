"""``tt-headroom``'s command line: run, rescore, identify, learn, identify-report, agent and report (the
definitions: :mod:`studies.headroom`, :mod:`studies.headroom.identify`, :mod:`studies.headroom.learners`)."""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError
from studies.headroom.cells import (
    LAW_SHORT,
    LAWS,
    Cell,
    HeadroomSettings,
    LawSearch,
    base_kwargs,
    episode_length,
    evaluate_heldout,
    make_cells,
    run_cell,
    validate_law,
)
from studies.headroom.episodes import Runner
from studies.headroom.report import cell_path, fill_agent, fmt, read_cells, report, write_map
from tt_envs.families import FAMILIES

DEFAULT_OUT = Path("results/headroom")


# ------------------------------------------------------------------ CLI
def _check_out_dir(out: Path, sub: str = "cells") -> None:
    try:
        (out / sub).mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out / sub, prefix=".probe.")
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
                gym.make(cell.env_id, **base_kwargs(cell, settings, law, settings.gain_decades)).close()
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
    idf = sub.add_parser("identify", help="the identifiable oracle and the task-context constant of cells already "
                                          "run (their best constants read from the cell files; no re-search)")
    idf.add_argument("--robots", nargs="+", default=None, help="default: every robot with a cell file")
    idf.add_argument("--families", nargs="+", default=None, help="default: every family with a cell file")
    idf.add_argument("--ident-first", type=int, default=10, help="held-out scenarios, the first N (default 10)")
    idf.add_argument("--replicas", type=int, default=3, help="replicas per tuned scenario, K (default 3)")
    idf.add_argument("--oracle-trials", type=int, default=None,
                     help="CMA-ES trials per held-out scenario, K episodes each (default: the cell's oracle_trials)")
    idf.add_argument("--context-scenarios", type=int, default=16,
                     help="training scenarios of the task-context map, M (default 16)")
    idf.add_argument("--context-trials", type=int, default=None,
                     help="CMA-ES trials per training scenario (default: the cell's oracle_trials)")
    idf.add_argument("--context-ridge", type=float, default=1.0, help="ridge penalty of the task-context map")
    idf.add_argument("--recompute-oracle", action="store_true",
                     help="recompute the old oracle constant on every one of the N (default: only the missing)")
    idf.add_argument("--workers", type=int, default=1, help="episode processes (default 1)")
    idf.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the headroom map's folder (its cells/)")
    idf.add_argument("--overwrite", action="store_true", help="recompute cells that have an identification entry")
    idf.add_argument("--quiet", action="store_true")
    ir = sub.add_parser("identify-report", help="results/identification/summary.json and identification.md from "
                                                "the cell files (no simulation)")
    ir.add_argument("--cells", type=Path, default=DEFAULT_OUT, help="the headroom map's folder (its cells/)")
    ir.add_argument("--out", type=Path, default=Path("results/identification"))
    ln = sub.add_parser("learn", help="learners that identify the scenario at T_id, then switch gains once "
                                      "(SysID + lookup, contextual CMA-ES, PPO teacher and student), with "
                                      "budget-matched constants")
    ln.add_argument("--robots", nargs="+", default=None, help="default: every robot with an identified cell")
    ln.add_argument("--families", nargs="+", default=None, help="default: every family with an identified cell")
    ln.add_argument("--min-headroom", type=float, default=0.10,
                    help="cells whose identifiable headroom is at least this (default 0.10)")
    ln.add_argument("--t-id", type=float, default=1.0, help="seconds of best constant before the switch (default 1)")
    ln.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="learner seeds (default 0 1 2)")
    ln.add_argument("--learners", nargs="+", default=["sysid", "contextual"],
                    help="sysid, contextual, teacher_student (default sysid contextual)")
    ln.add_argument("--label-scenarios", type=int, default=100, help="sysid: training scenarios labelled (100)")
    ln.add_argument("--label-replicas", type=int, default=2, help="sysid: replicas per label (2)")
    ln.add_argument("--label-trials", type=int, default=8, help="sysid: CMA-ES trials per label (8)")
    ln.add_argument("--pool", type=int, default=200, help="contextual: training scenarios to draw batches from")
    ln.add_argument("--batch", type=int, default=8, help="contextual: scenarios per generation (8)")
    ln.add_argument("--generations", type=int, default=12, help="contextual: CMA-ES generations (12)")
    ln.add_argument("--sigma", type=float, default=0.1, help="contextual: CMA-ES step (0.1)")
    ln.add_argument("--teacher-episodes", type=int, default=None,
                    help="teacher_student: PPO episodes (default: the sysid budget minus --student-scenarios)")
    ln.add_argument("--teacher-rollout", type=int, default=100, help="teacher_student: episodes per PPO update (100)")
    ln.add_argument("--teacher-span", type=float, default=0.5,
                    help="teacher_student: decades of gain either side of the best constant (0.5)")
    ln.add_argument("--student-scenarios", type=int, default=200,
                    help="teacher_student: training scenarios probed and labelled by the teacher (200)")
    ln.add_argument("--no-budget-matched", action="store_true", help="skip the budget-matched constants")
    ln.add_argument("--workers", type=int, default=1, help="episode processes (default 1)")
    ln.add_argument("--cells", type=Path, default=DEFAULT_OUT, help="the headroom map's folder (its cells/)")
    ln.add_argument("--out", type=Path, default=Path("results/identification"))
    ln.add_argument("--quiet", action="store_true")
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
                  f"floor {doc['floor_first']:.4g}, headroom {fmt(doc['headroom'], True)} "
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
    from studies.headroom.identify import cell_settings

    cell = make_cells([doc["robot"]], [doc["family"]])[0]
    settings = cell_settings(doc)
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


def cmd_identify(args: argparse.Namespace) -> int:
    import importlib.util
    import json

    from baselines.io import atomic_write_json
    from studies.headroom.identify import IdentSettings, check_ident_settings, identify_cell

    if importlib.util.find_spec("cmaes") is None:
        raise ConfigError("the 'cmaes' package is missing (pip install cmaes, or the train extra)")
    if args.workers < 1:
        raise ConfigError(f"--workers={args.workers!r} must be >= 1")
    from tt_envs.scenarios import ROBOT_ENV_IDS

    explicit = args.robots is not None or args.families is not None
    cells = make_cells(args.robots or list(ROBOT_ENV_IDS), args.families or list(FAMILIES))
    todo: list[tuple[Path, dict[str, Any]]] = []
    for cell in cells:
        cp = cell_path(args.out, cell.robot, cell.family)
        if not cp.is_file():
            if explicit:  # asked for by name: a missing cell is an error, not a silent skip
                raise ConfigError(f"no cell {cell.name} in {args.out / 'cells'}: run tt-headroom run for it first")
            continue
        try:
            doc = json.loads(cp.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{cp}: not a readable cell file ({exc})") from None
        todo.append((cp, doc))
    if not todo:
        raise ConfigError(f"no cell file in {args.out / 'cells'}: run tt-headroom run first")
    # Every cell's settings checked before the first episode (a bad N for one cell refuses the whole run).
    plans = []
    for cp, doc in todo:
        own = int(doc["settings"]["oracle_trials"])
        ident = IdentSettings(first=args.ident_first, replicas=args.replicas,
                              oracle_trials=args.oracle_trials if args.oracle_trials is not None else own,
                              context_scenarios=args.context_scenarios,
                              context_trials=args.context_trials if args.context_trials is not None else own,
                              context_ridge=args.context_ridge, recompute_oracle=args.recompute_oracle)
        check_ident_settings(ident)
        if ident.first > int(doc["n_heldout"]):
            raise ConfigError(f"--ident-first={ident.first} must be <= {doc['n_heldout']} (the held-out scenarios "
                              f"of {doc['robot']}-{doc['family']})")
        plans.append((cp, doc, ident))
    _check_out_dir(args.out)
    runner = Runner(args.workers)
    try:
        for cp, doc, ident in plans:
            name = f"{doc['robot']}-{doc['family']}"
            if "identification" in doc and not args.overwrite:
                if not args.quiet:
                    print(f"tt-headroom: {name}: identification done ({cp}); skipped (--overwrite recomputes)",
                          file=sys.stderr)
                continue
            entry = identify_cell(doc, ident, runner, quiet=args.quiet)
            # Re-read the file just before writing, so that a column another command filled meanwhile
            # (tt-headroom agent) is kept; only the new key is replaced.
            fresh = json.loads(cp.read_text())
            fresh["identification"] = entry
            atomic_write_json(cp, fresh)
            print(f"tt-headroom: {name}: first {ident.first}: best constant {entry['best_constant']:.4g}, "
                  f"identifiable oracle {entry['identifiable_oracle']:.4g} "
                  f"({fmt(entry['identifiable_headroom'], True)}), oracle constant {entry['oracle_constant']:.4g}, "
                  f"task context {entry['task_context']:.4g} ({entry['episodes']} episodes, "
                  f"{entry['wall_time_s']:.0f} s) -> {cp}")
    finally:
        runner.close()
    return 0


def cmd_learn(args: argparse.Namespace) -> int:
    import dataclasses
    import importlib.util
    import json

    from studies.headroom.identify import cell_settings
    from studies.headroom.learners import LearnSettings, check_learn_settings, learn_cell, sysid_episodes

    need = ["cmaes"] + (["torch", "stable_baselines3"] if "teacher_student" in args.learners else [])
    missing = [m for m in need if importlib.util.find_spec(m) is None]
    if missing:
        raise ConfigError(f"the packages {missing} are missing (pip install the train extra)")
    if isinstance(args.workers, bool) or args.workers < 1:
        raise ConfigError(f"--workers={args.workers!r} must be >= 1")
    if not (math.isfinite(args.min_headroom) and args.min_headroom < 1):
        raise ConfigError(f"--min-headroom={args.min_headroom!r} must be a number < 1")
    ls = LearnSettings(t_id=args.t_id, seeds=tuple(args.seeds), learners=tuple(args.learners),
                       label_scenarios=args.label_scenarios, label_replicas=args.label_replicas,
                       label_trials=args.label_trials, pool=args.pool, batch=args.batch,
                       generations=args.generations, sigma=args.sigma, budget_matched=not args.no_budget_matched,
                       teacher_rollout=args.teacher_rollout, teacher_span=args.teacher_span,
                       student_scenarios=args.student_scenarios)
    # Unless given, matched to sysid's budget, so that the two share the budget-matched constant.
    ls = dataclasses.replace(ls, teacher_episodes=sysid_episodes(ls) - ls.student_scenarios
                             if args.teacher_episodes is None else args.teacher_episodes)
    check_learn_settings(ls)
    from tt_envs.scenarios import ROBOT_ENV_IDS

    explicit = args.robots is not None or args.families is not None
    todo = []
    for cell in make_cells(args.robots or list(ROBOT_ENV_IDS), args.families or list(FAMILIES)):
        cp = cell_path(args.cells, cell.robot, cell.family)
        if not cp.is_file():
            if explicit:
                raise ConfigError(f"no cell {cell.name} in {args.cells / 'cells'}: run tt-headroom run for it first")
            continue
        try:
            doc = json.loads(cp.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{cp}: not a readable cell file ({exc})") from None
        if "identification" not in doc:
            if explicit:
                raise ConfigError(f"{cp} has no identification entry: run tt-headroom identify for it first")
            continue
        hr = doc["identification"]["identifiable_headroom"]
        if hr is None or hr < args.min_headroom:
            if not args.quiet:
                print(f"tt-headroom: {cell.name}: identifiable headroom {fmt(hr, True)} < --min-headroom "
                      f"{args.min_headroom:g}; skipped", file=sys.stderr)
            continue
        length = episode_length(cell.env_id, base_kwargs(cell, cell_settings(doc), doc["best_constant_law"], 1.0))
        if not float(args.t_id) < length:
            raise ConfigError(f"--t-id={args.t_id!r} must be shorter than {cell.name}'s episode ({length:g} s)")
        todo.append(doc)
    if not todo:
        raise ConfigError(f"no identified cell in {args.cells / 'cells'} has identifiable headroom >= "
                          f"{args.min_headroom:g}")
    _check_out_dir(args.out, "learners")
    runner = Runner(args.workers)
    try:
        for doc in todo:
            learn_cell(doc, ls, runner, args.out, quiet=args.quiet)
    finally:
        runner.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command == "rescore":
            return cmd_rescore(args)
        if args.command == "identify":
            return cmd_identify(args)
        if args.command == "learn":
            return cmd_learn(args)
        if args.command == "identify-report":
            from studies.headroom.learners import write_summary

            rows = write_summary(args.cells, args.out)
            if not rows:
                print(f"tt-headroom: no cell in {args.cells / 'cells'} has an identification entry yet (tt-headroom "
                      "identify); nothing written", file=sys.stderr)
                return 0
            print(f"tt-headroom: {len(rows)} cells -> {args.out / 'summary.json'}, {args.out / 'identification.md'}")
            return 0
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
