"""``tt-oracle``: the per-scenario oracle, constant gains tuned on ONE held-out scenario at a time.

    tt-oracle --config configs/train/puma_gains.yaml --heldout puma --first 5 --trials 40
    tt-oracle ... --storage postgresql://tt@db:5432/tt --study-name oracle-puma     # on every machine

For each of the first ``N`` scenarios of a held-out set, a ``tt-tune`` search (same search space, sampler
and settings) whose objective is the cost of that scenario's held-out episode (the same episode
``tt-eval --suite heldout-ROBOT`` runs: the scenario pinned, seed ``--eval-seed + index``). The best cost
per scenario is what constant gains could reach if they knew the scenario: the headroom a gain-scheduling
policy can at most win over one constant vector. This tunes ON the test scenarios on purpose; it is an
upper bound for analysis, never a baseline to compare on the held-out set.

Each scenario is its own study, ``NAME.SCENARIO`` (e.g. ``oracle-puma.puma-h03``), in the same storage; every
worker walks the scenarios in order and joins each study until its budget of ``--trials`` is complete, so
the workers of all machines share each scenario's trials. The summary (``--out``, JSON) lists per scenario
the oracle's best cost and gains beside the paper's gains' cost; every worker writes it at the end.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError, cli_overrides, load_config
from agents.storage import add_worker_arguments


def scenario_settings(cfg: dict[str, Any], heldout: str, first: int, *, trials: int, sampler: str, seed: int,
                      eval_seed: int, config_path: str) -> list[Any]:
    """One ``TuneSettings`` per scenario (checks everything before any episode)."""
    from agents.config import load_heldout_set
    from agents.envs import heldout_env_kwargs
    from agents.tune import prepare_settings

    try:
        hs = load_heldout_set(heldout, cfg["env_id"])
    except ValueError as exc:  # ScenarioError: a ValueError naming the file
        raise ConfigError(str(exc)) from None
    if not 1 <= first <= len(hs.scenarios):
        raise ConfigError(f"--first={first} must be in 1..{len(hs.scenarios)} (the scenarios of {hs.name})")
    if trials < 1:
        raise ConfigError(f"--trials={trials} must be >= 1")
    kw = heldout_env_kwargs(cfg["env_id"], cfg["env_kwargs"], hs.env_kwargs)
    return [prepare_settings(cfg, budget=trials, per_trial=1, sampler_name=sampler, seed=seed, scenarios="fixed",
                             config_path=config_path, env_kwargs=kw,
                             scenario={"set": hs.name, "index": i, "name": hs.scenarios[i]["name"],
                                       "values": hs.options(i)["scenario"], "seed": eval_seed + i})
            for i in range(first)]


def study_name_of(prefix: str, settings: Any) -> str:
    return f"{prefix}.{settings.scenario['name']}"


def summarise(settings_list: list[Any], studies: list[Any], out: Path, *, storage_display: str | None) -> dict:
    """Write the oracle summary (atomic JSON): per scenario the best trial beside the paper's gains."""
    from agents.tune import EpisodeRunner, gains_document
    from baselines.io import atomic_write_json

    rows = []
    runner = EpisodeRunner(settings_list[0].env_id, settings_list[0].env_kwargs, 1)
    try:
        for st, study in zip(settings_list, studies, strict=True):
            doc = gains_document(st, study, storage_display=storage_display)
            # The paper's gains on the same episode (a = 0): the oracle's headroom is against them.
            nominal = runner.costs(np.zeros(len(st.gain_names), np.float32), [st.scenario["seed"]],
                                   {"scenario": dict(st.scenario["values"])})[0]
            rows.append({"index": st.scenario["index"], "name": st.scenario["name"], "study": study.study_name,
                         "oracle_cost": doc["objective"], "paper_cost": float(nominal),
                         "gains": doc["gains"], "log10_multipliers": doc["log10_multipliers"],
                         "best_trial": doc["best_trial"], "n_trials": doc["n_trials"], "seed": st.scenario["seed"],
                         "scenario": st.scenario["values"]})
    finally:
        runner.close()
    first = settings_list[0]
    summary = {"heldout": first.scenario["set"], "robot": first.robot, "env_id": first.env_id,
               "controller": first.controller, "env_kwargs": first.env_kwargs, "config": first.config,
               "sampler": first.sampler, "trials_per_scenario": first.n_trials, "storage": storage_display,
               "mean_oracle_cost": float(np.mean([r["oracle_cost"] for r in rows])),
               "mean_paper_cost": float(np.mean([r["paper_cost"] for r in rows])), "scenarios": rows}
    atomic_write_json(out, summary)
    return summary


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tt-oracle", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--config", type=Path, required=True, help="a gains training config (its env and gain space)")
    p.add_argument("--heldout", required=True, help="held-out set: a robot name or a YAML path")
    p.add_argument("--first", type=int, required=True, metavar="N", help="tune the first N scenarios")
    p.add_argument("--trials", type=int, required=True, help="trials (one episode each) per scenario")
    p.add_argument("--sampler", choices=("cmaes", "tpe"), default=None, help="default: the config's tune.sampler")
    p.add_argument("--seed", type=int, default=None, help="sampler seed of a one-process run (default: config's)")
    p.add_argument("--eval-seed", type=int, default=0, help="scenario i's episode is seeded EVAL_SEED + i "
                                                            "(tt-eval's held-out seeding; default 0)")
    p.add_argument("--workers", type=int, default=1, help="episode processes (one episode per trial: keep 1)")
    p.add_argument("--env-kwargs", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="override the config's env keywords (the held-out set's own keywords still win)")
    p.add_argument("--out", type=Path, default=None, help="summary JSON (default: runs/oracle/ROBOT.json)")
    p.add_argument("--quiet", action="store_true")
    s = p.add_argument_group("shared studies")
    s.add_argument("--storage", default=None, metavar="URL", help="as tt-tune --storage")
    s.add_argument("--study-name", default=None, metavar="PREFIX", help="scenario studies are PREFIX.SCENARIO")
    s.add_argument("--study-workers", type=int, default=1, metavar="N", help="local worker processes")
    add_worker_arguments(s)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    from agents.storage import counts, create_or_join, run_local_workers
    from agents.tune import TuneSettings, enqueue_nominal, open_study_storage, run_search

    try:
        if args.study_workers < 1:
            raise ConfigError(f"--study-workers={args.study_workers} must be >= 1")
        if args.storage is None and (args.study_workers > 1 or args.study_name is not None):
            raise ConfigError("--study-workers > 1 and --study-name need --storage URL")
        if args.workers < 1:
            raise ConfigError(f"--workers={args.workers} must be >= 1")
        cfg = load_config(args.config, cli_overrides((), args.env_kwargs))
        seed = cfg["seed"] if args.seed is None else args.seed
        settings_list = scenario_settings(cfg, args.heldout, args.first, trials=args.trials,
                                          sampler=args.sampler or cfg["tune"].get("sampler", "cmaes"), seed=seed,
                                          eval_seed=args.eval_seed, config_path=str(args.config))
        out = args.out or Path("runs") / "oracle" / f"{settings_list[0].robot}.json"
        storage, display = None, None
        if args.storage is not None:
            spec, storage = open_study_storage(args)
            display = str(spec)
        studies = []
        if storage is not None and args.study_workers > 1:
            for st in settings_list:  # create or check every study once, before any worker starts
                studies.append(create_or_join(storage, study_name_of(args.study_name, st), st.to_dict(),
                                              ignore=TuneSettings.NOT_COMPARED,
                                              on_create=lambda s, st=st: enqueue_nominal(st, s))[0])
            total = sum(st.n_trials for st in settings_list)
            run_local_workers("studies.oracle", argv, args.study_workers, total=total, quiet=args.quiet,
                              done=lambda: sum(min(counts(s).complete, st.n_trials)
                                               for s, st in zip(studies, settings_list, strict=True)),
                              desc=f"tt-oracle {settings_list[0].robot}")
        else:
            sampler_seed = None
            if storage is not None:
                sampler_seed = int(np.random.SeedSequence([seed, os.getpid(), time.time_ns()]).generate_state(1)[0])
            for st in settings_list:
                name = study_name_of(args.study_name or "tt-oracle", st)
                studies.append(run_search(st, storage=storage, study_name=name, workers=args.workers,
                                          quiet=args.quiet, local_index=args.worker_index, sampler_seed=sampler_seed,
                                          desc=f"tt-oracle {st.scenario['name']}"))
        short = [s.study_name for s, st in zip(studies, settings_list, strict=True) if counts(s).complete < st.n_trials]
        if short:
            print(f"tt-oracle: studies {short} are not complete; run the same command again to continue",
                  file=sys.stderr)
            return 1
        if args.no_export:
            return 0
        summary = summarise(settings_list, studies, out, storage_display=display)
    except ConfigError as exc:
        print(f"tt-oracle: {exc}", file=sys.stderr)
        return 2
    print(f"tt-oracle: {len(summary['scenarios'])} scenarios of {summary['heldout']} x "
          f"{summary['trials_per_scenario']} trials: mean cost oracle {summary['mean_oracle_cost']:.4g}, "
          f"paper gains {summary['mean_paper_cost']:.4g} -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
