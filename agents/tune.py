"""``tt-tune``: black-box search of constant controller gains (Optuna CMA-ES or TPE), the baseline
a user would try before training an agent.

    tt-tune --config configs/train/puma_gains.yaml --episodes 8192 --out runs/tuned/puma.yaml
    tt-tune --config configs/train/puma_gains.yaml --budget-from runs/puma_gains/train_summary.json

The search space is the env's ``action_gains`` as log10 multipliers ``m`` in
``[-gain_decades, +gain_decades]`` around the nominal (paper) gains, ``K = K0 * 10**m``: the same set
a ``"gains"``-mode agent reaches with a constant action ``a = m / gain_decades``, which is how each
trial runs (``agent_dt = episode_length``: one decision per episode). A trial's objective is the mean
``cost`` (= -return: combined normalised error plus, for an early end, its penalty and remaining
cost) over ``M`` episodes on randomised
*training* scenarios (``randomize`` from the config; seeds drawn from ``--seed``, never the held-out
set). ``--scenarios fixed`` (default) gives every trial the same ``M`` scenarios (common random
numbers: trials compare on equal terms, the search can settle); ``fresh`` gives each trial new ones
(every simulated episode a new scenario, as the agent gets). The budget is in simulated episodes:
``budget // M`` trials, so it compares one to one with a training run's ``episodes``.

Writes the gains YAML (``load_gains`` reads it; ``tt-eval --gains`` uses it) atomically, and the
trial history as JSON beside it (``FILE.trials.json``).

Scale-out (docs/guides/scale-out.md; ``agents/storage.py``): with ``--storage URL --study-name NAME`` the search
is a shared Optuna study that every ``tt-tune`` given the same two joins, on any machine, until the
study holds the budget's number of COMPLETE trials; ``--study-workers N`` starts N such workers here
(each runs whole trials; ``--workers`` are the episode processes inside one trial):

    tt-tune --config C.yaml --episodes 8192 --storage postgresql://tt@db:5432/tt --study-name puma \
            --study-workers 2 --workers 1                     # the same command on every machine
    tt-tune --export --storage postgresql://tt@db:5432/tt --study-name puma --out runs/tuned/puma.yaml
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError, cli_overrides, load_config, yaml_dump
from agents.envs import env_properties, without_randomize
from agents.storage import add_worker_arguments
from tt_envs.wrappers import EnvFactory

DEFAULT_EPISODES_PER_TRIAL = 8

# ------------------------------------------------------------ episode workers
_WORKER_ENV: Any = None


def _init_worker(env_id: str, env_kwargs: dict[str, Any]) -> None:
    global _WORKER_ENV
    _WORKER_ENV = EnvFactory(env_id, env_kwargs)()


def run_episode(env: Any, action: np.ndarray, seed: int, options: dict[str, Any] | None = None) -> float:
    """One episode holding ``action`` (reset with ``options``: a pinned scenario); returns its cost
    (``episode_metrics["cost"]``, else -return)."""
    env.reset(seed=int(seed), options=options)
    total = 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if terminated or truncated:
            return float(info.get("episode_metrics", {}).get("cost", -total))


def _worker_episode(task: tuple[np.ndarray, int, dict[str, Any] | None]) -> float:
    return run_episode(_WORKER_ENV, task[0], task[1], task[2])


class EpisodeRunner:
    """Runs batches of (action, seed) episodes, in this process or in a pool of worker processes."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], workers: int):
        self.workers = workers
        if workers > 1:
            import multiprocessing as mp

            ctx = mp.get_context("forkserver")
            self.pool = ctx.Pool(workers, initializer=_init_worker, initargs=(env_id, env_kwargs))
            self.env = None
        else:
            self.pool = None
            self.env = EnvFactory(env_id, env_kwargs)()

    def costs(self, action: np.ndarray, seeds: Sequence[int], options: dict[str, Any] | None = None
              ) -> list[float]:
        tasks = [(action, int(s), options) for s in seeds]
        if self.pool is not None:
            return list(self.pool.map(_worker_episode, tasks, chunksize=max(1, len(tasks) // self.workers)))
        return [run_episode(self.env, *t) for t in tasks]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
        if self.env is not None:
            self.env.close()


# ------------------------------------------------------------------ helpers
def robot_of(env_id: str) -> str:
    from tt_envs.scenarios import ROBOT_ENV_IDS

    for robot, eid in ROBOT_ENV_IDS.items():
        if eid == env_id:
            return robot
    raise ConfigError(f"env_id={env_id!r} is not one of the robots' envs {sorted(ROBOT_ENV_IDS.values())}")


def training_seeds(seed: int, n: int) -> list[int]:
    """``n`` scenario seeds of the tuning stream of ``seed`` (a stream of its own, distinct from the
    training workers' ``seed + i``; held-out scenarios are fixed values, never seeds)."""
    rng = np.random.default_rng([int(seed), 0x7475_6E65])  # "tune"
    return [int(s) for s in rng.integers(1_000_000, 2**31 - 1, size=n)]


# ------------------------------------------------------------------ search
@dataclass(frozen=True)
class TuneSettings:
    """Everything that defines a search; stored on the study (``agents.storage.SETTINGS_ATTR``) so that every
    worker that joins it searches the same thing (a worker with other settings is refused)."""

    robot: str
    env_id: str
    controller: str
    env_kwargs: dict[str, Any]  # action_mode gains, agent_dt = episode_length; randomize as the config's
    gain_names: list[str]
    nominal_gains: dict[str, float]
    gain_decades: float
    episodes_per_trial: int
    scenarios: str  # "fixed" or "fresh"
    seed: int  # of the scenario stream (training_seeds), and of the sampler in a one-process search
    sampler: str  # the one used ("cmaes" or "tpe")
    n_trials: int  # the study's budget in COMPLETE trials
    config: str  # where the settings came from (not compared: other machines may keep it elsewhere)
    sampler_requested: str = ""  # not compared
    scenario: dict[str, Any] | None = None  # tt-oracle: {"set", "index", "name", "values", "seed"}
    kind: str = "tt-tune"

    #: Keys two workers may differ in.
    NOT_COMPARED = ("config", "sampler_requested")

    @property
    def params(self) -> list[str]:
        return [f"log10_{n}" for n in self.gain_names]

    @property
    def budget_episodes(self) -> int:
        return self.n_trials * self.episodes_per_trial

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> TuneSettings:
        if d.get("kind") != "tt-tune":
            raise ConfigError(f"{where} is a {d.get('kind')!r} study, not a tt-tune one")
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


def prepare_settings(cfg: dict[str, Any], *, budget: int, per_trial: int, sampler_name: str, seed: int,
                     scenarios: str = "fixed", config_path: str | None = None,
                     env_kwargs: Mapping[str, Any] | None = None, scenario: dict[str, Any] | None = None
                     ) -> TuneSettings:
    """Check a search request and resolve it (env built once, nothing simulated); raises ConfigError."""
    env_id = cfg["env_id"]
    kwargs = dict(cfg["env_kwargs"] if env_kwargs is None else env_kwargs)
    if kwargs.get("action_mode", "gains") != "gains":
        raise ConfigError(f"tt-tune searches constant gains: the config's env_kwargs.action_mode must be 'gains', "
                          f"got {kwargs['action_mode']!r}")
    if scenarios not in ("fixed", "fresh"):
        raise ConfigError(f"--scenarios={scenarios!r} must be 'fixed' or 'fresh'")
    kwargs["action_mode"] = "gains"
    props = env_properties(env_id, kwargs)
    kwargs["agent_dt"] = props["episode_length"]  # one decision per episode
    n_trials = budget // per_trial
    if n_trials < 1:
        raise ConfigError(f"budget of {budget} episodes is less than one trial of {per_trial} episodes")
    return TuneSettings(
        robot=robot_of(env_id), env_id=env_id, controller=props["controller"], env_kwargs=kwargs,
        gain_names=list(props["action_gains"]), nominal_gains=dict(props["nominal_gains"]),
        gain_decades=float(props["gain_decades"]), episodes_per_trial=int(per_trial), scenarios=scenarios,
        seed=int(seed), sampler=sampler_used(sampler_name), n_trials=int(n_trials),
        config=str(config_path or cfg["name"]), sampler_requested=sampler_name, scenario=scenario)


def sampler_used(name: str) -> str:
    """The sampler a request gets: CMA-ES needs the ``cmaes`` package; without it, TPE (with a warning)."""
    if name not in ("cmaes", "tpe"):
        raise ConfigError(f"--sampler={name!r} must be 'cmaes' or 'tpe'")
    if name == "cmaes" and importlib.util.find_spec("cmaes") is None:
        warnings.warn("tt-tune: the 'cmaes' package is not installed (pip install cmaes); using TPE instead",
                      stacklevel=2)
        return "tpe"
    return name


def make_sampler(used: str, seed: int):
    import optuna

    if used == "cmaes":
        # Optuna's defaults start at the centre of the box, m = 0 (the paper's gains), with sigma
        # a sixth of its width (gain_decades / 3); they are what we want (x0, sigma0 are deprecated).
        # In a shared study the sampler rebuilds the CMA state from the storage's trials on every
        # ask, so workers on other machines continue one search.
        return optuna.samplers.CmaEsSampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True)


def choose_sampler(name: str, seed: int):
    """(sampler, name actually used). CMA-ES needs the ``cmaes`` package; without it, TPE."""
    used = sampler_used(name)
    return make_sampler(used, seed), used


def trial_seeds(settings: TuneSettings, trial: Any) -> list[int]:
    """The scenario seeds of a trial: the same ``M`` for every trial (fixed), or the ``M`` of its slot in
    the stream (fresh; a retried trial keeps its original's slot, so it evaluates the same episodes)."""
    m = settings.episodes_per_trial
    if settings.scenario is not None:
        return [int(settings.scenario["seed"])] * m
    if settings.scenarios == "fixed":
        return training_seeds(settings.seed, m)
    from agents.storage import system_attrs

    slot = int(system_attrs(trial).get("failed_trial", trial.number))
    return training_seeds(settings.seed, (slot + 1) * m)[slot * m:]


def make_objective(settings: TuneSettings, runner: EpisodeRunner):
    """``trial -> mean cost`` of its gains over its scenario seeds (costs and seeds kept as user attrs)."""
    decades = settings.gain_decades
    options = None if settings.scenario is None else {"scenario": dict(settings.scenario["values"])}

    def objective(trial: Any) -> float:
        from agents.storage import mid_trial

        m = np.array([trial.suggest_float(p, -decades, decades) for p in settings.params])
        mid_trial(trial)
        action = (m / decades).astype(np.float32)
        seeds = trial_seeds(settings, trial)
        costs = runner.costs(action, seeds, options)
        value = float(np.mean(costs))
        trial.set_user_attr("costs", [float(c) for c in costs])
        trial.set_user_attr("seeds", seeds)
        return value if math.isfinite(value) else 1e12

    return objective


def enqueue_nominal(settings: TuneSettings, study: Any) -> None:
    """TPE's first point is the paper's gains (CMA-ES starts at them anyway); run once, by the creator."""
    if settings.sampler == "tpe":
        study.enqueue_trial({p: 0.0 for p in settings.params}, user_attrs={"nominal": True})


def run_search(settings: TuneSettings, *, storage: Any = None, study_name: str = "tt-tune", workers: int = 1,
               quiet: bool = False, local_index: int | None = None, sampler_seed: int | None = None,
               desc: str | None = None) -> Any:
    """Create or join the study and work on it until it holds ``settings.n_trials`` COMPLETE trials.

    ``storage=None`` is an in-memory study (one process, today's tt-tune). Returns the study. Every check
    (settings against the study's) happens before the first episode.
    """
    import optuna
    from tqdm import tqdm

    from agents.storage import counts, create_or_join, run_worker

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if storage is None:
        storage = optuna.storages.InMemoryStorage()
    if sampler_seed is None:
        sampler_seed = settings.seed
    sampler = make_sampler(settings.sampler, sampler_seed)

    study, _ = create_or_join(storage, study_name, settings.to_dict(), sampler=sampler,
                              on_create=lambda s: enqueue_nominal(settings, s), ignore=TuneSettings.NOT_COMPARED)
    runner = EpisodeRunner(settings.env_id, settings.env_kwargs, workers)
    bar = tqdm(total=settings.n_trials, desc=desc or f"tt-tune {settings.robot}", unit="trial", disable=quiet,
               dynamic_ncols=True, mininterval=0.2 if sys.stderr.isatty() else 10.0)

    def on_trial(study: Any, _report: Any) -> None:
        if quiet:
            return  # each update reads the study: a few database round trips
        bar.n = min(counts(study).complete, settings.n_trials)
        try:
            bar.set_postfix(best=f"{study.best_value:.4g}", refresh=False)
        except ValueError:  # no COMPLETE trial yet
            pass
        bar.refresh()

    try:
        on_trial(study, None)
        run_worker(study, make_objective(settings, runner), budget=settings.n_trials, local_index=local_index,
                   on_trial=on_trial)
    finally:
        bar.close()
        runner.close()
    return study


def trial_record(settings: TuneSettings, t: Any) -> dict[str, Any]:
    """One COMPLETE trial as the trials JSON lists it."""
    m = {n: float(t.params[p]) for n, p in zip(settings.gain_names, settings.params, strict=True)}
    rec = {"number": t.number, "log10_multipliers": m,
           "gains": {n: settings.nominal_gains[n] * 10.0 ** m[n] for n in settings.gain_names},
           "objective": float(t.value), "costs": t.user_attrs.get("costs"), "seeds": t.user_attrs.get("seeds")}
    if "worker" in t.user_attrs:
        rec["worker"] = t.user_attrs["worker"]
    if "failed_trial" in t.system_attrs:
        rec["retry_of"] = t.system_attrs["retry_history"]
    return rec


def gains_document(settings: TuneSettings, study: Any, *, storage_display: str | None = None) -> dict[str, Any]:
    """The gains YAML's mapping from the study's best COMPLETE trial (what ``load_gains`` reads)."""
    from optuna.trial import TrialState

    done = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    if not done:
        raise ConfigError(f"study {study.study_name!r} has no COMPLETE trial yet: nothing to export")
    best = min(done, key=lambda t: (t.value, t.number))
    rec = trial_record(settings, best)
    n = len(done)
    partial = "" if n >= settings.n_trials else f", partial: {n} of {settings.n_trials} trials"
    where = settings.config
    if settings.scenario is not None:
        where = f"held-out scenario {settings.scenario['name']} of {settings.scenario['set']} ({where})"
    study_part = f", study {study.study_name} on {storage_display}" if storage_display else ""
    starts = [t.datetime_start for t in study.get_trials(deepcopy=False) if t.datetime_start is not None]
    ends = [t.datetime_complete for t in done if t.datetime_complete is not None]
    doc: dict[str, Any] = {
        "robot": settings.robot, "env_id": settings.env_id, "controller": settings.controller,
        "gains": {k: float(v) for k, v in rec["gains"].items()},
        "env_kwargs": without_randomize(settings.env_kwargs),
        "source": f"tt-tune ({settings.sampler}, {n} trials x {settings.episodes_per_trial} training episodes, "
                  f"{settings.scenarios} scenarios, seed {settings.seed}{partial}) on {where}{study_part}",
        "budget_episodes": n * settings.episodes_per_trial,
        "objective": float(best.value),
        "sampler": settings.sampler, "seed": int(settings.seed),
        "sampler_requested": settings.sampler_requested or settings.sampler,
        "log10_multipliers": rec["log10_multipliers"],
        "gain_decades": settings.gain_decades,
        "episodes_per_trial": settings.episodes_per_trial, "n_trials": n, "scenarios": settings.scenarios,
        "config": settings.config, "best_trial": int(best.number),
        "wall_time_s": (max(ends) - min(starts)).total_seconds() if ends and starts else 0.0,
    }
    # The law's gains the search does not address (e.g. c1, c2 for "position") stay nominal: say so,
    # so that the gains file is explicitly partial (agents/gains.py refuses a silently partial one).
    law_gains = env_properties(settings.env_id, settings.env_kwargs)["law_gains"]
    left = [g for g in law_gains if g not in doc["gains"]]
    if left:
        doc["nominal"] = left
    nominal = [t for t in done if t.user_attrs.get("nominal")]
    if nominal:
        doc["objective_nominal"] = float(nominal[0].value)
    return doc


def export_gains(settings: TuneSettings, study: Any, out: Path, *, storage_display: str | None = None
                 ) -> dict[str, Any]:
    """Write ``out`` (gains YAML) and its ``.trials.json`` atomically from the study; returns the gains doc."""
    from optuna.trial import TrialState

    from baselines.io import atomic_write_json, atomic_write_text

    doc = gains_document(settings, study, storage_display=storage_display)
    all_trials = study.get_trials(deepcopy=False)
    done = sorted((t for t in all_trials if t.state == TrialState.COMPLETE), key=lambda t: t.number)
    header = ("# Constant gains found by tt-tune (agents/tune.py); gains are absolute, passed as the env's gains=.\n"
              "# objective: mean cost (-return) of the best trial on its training scenarios, not the held-out set.\n")
    atomic_write_text(out, header + yaml_dump(doc))
    states = {s.name: sum(t.state == s for t in all_trials) for s in TrialState}
    atomic_write_json(trials_path(out), {"gains_file": out.name, "sampler": settings.sampler, "seed": settings.seed,
                                         "episodes_per_trial": settings.episodes_per_trial,
                                         "scenarios": settings.scenarios, "param_names": settings.gain_names,
                                         "nominal_gains": settings.nominal_gains,
                                         "study": {"name": study.study_name, "storage": storage_display,
                                                   "trial_states": states},
                                         "trials": [trial_record(settings, t) for t in done]})
    return doc


def tune(cfg: dict[str, Any], *, budget: int, per_trial: int, sampler_name: str, seed: int, out: Path,
         workers: int = 1, scenarios: str = "fixed", quiet: bool = False, config_path: str | None = None
         ) -> dict[str, Any]:
    """Run a one-process search (in-memory study) and write ``out`` (gains YAML) and ``out``'s
    ``.trials.json``; returns the gains doc."""
    settings = prepare_settings(cfg, budget=budget, per_trial=per_trial, sampler_name=sampler_name, seed=seed,
                                scenarios=scenarios, config_path=config_path)
    study = run_search(settings, workers=workers, quiet=quiet)
    return export_gains(settings, study, out)


def trials_path(out: Path) -> Path:
    return out.with_name(out.stem + ".trials.json")


# ------------------------------------------------------------------ gains file
def load_gains(path: str | Path, *, check_env: bool = True) -> dict[str, Any]:
    """Read and validate a gains YAML (what ``tt-tune`` writes): :func:`agents.gains.load_gains`, the
    one reader (complete or explicitly partial files, file and line in every error)."""
    from agents.gains import load_gains as read

    return read(path, check_env=check_env)


# ------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tt-tune", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--config", type=Path, default=None, help="a training config (configs/train/NAME.yaml), "
                                                             "action_mode gains (required except with --export)")
    p.add_argument("--episodes", type=int, default=None, help="budget in simulated episodes")
    p.add_argument("--budget-from", type=Path, default=None, metavar="SUMMARY",
                   help="take the budget from a run's train_summary.json ('episodes')")
    p.add_argument("--episodes-per-trial", type=int, default=None, help=f"M (default: the config's tune."
                                                                        f"episodes_per_trial or "
                                                                        f"{DEFAULT_EPISODES_PER_TRIAL})")
    p.add_argument("--sampler", choices=("cmaes", "tpe"), default=None, help="default: config's tune.sampler or "
                                                                             "cmaes")
    p.add_argument("--scenarios", choices=("fixed", "fresh"), default=None,
                   help="same M training scenarios every trial (default) or new ones per trial")
    p.add_argument("--seed", type=int, default=None, help="default: the config's seed")
    p.add_argument("--workers", type=int, default=None, help="episode worker processes of each trial (default: the "
                                                             "config's n_envs; 1 with --study-workers > 1)")
    p.add_argument("--env-kwargs", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="override env keywords")
    p.add_argument("--out", type=Path, default=None, help="gains YAML (default: runs/tuned/ROBOT.yaml)")
    p.add_argument("--quiet", action="store_true")
    s = p.add_argument_group("shared study (scale-out; see docs/guides/scale-out.md)")
    s.add_argument("--storage", default=None, metavar="URL",
                   help="postgresql://USER@HOST:PORT/DB (many hosts) or journal:PATH (one host): every tt-tune "
                        "given the same --storage and --study-name joins one study and its budget")
    s.add_argument("--study-name", default=None, metavar="NAME", help="the study to create or join")
    s.add_argument("--study-workers", type=int, default=1, metavar="N",
                   help="start N local worker processes on the study (each runs whole trials; --workers are the "
                        "episode processes inside one trial)")
    s.add_argument("--export", action="store_true",
                   help="only write --out from the study's best trial so far (no --config needed), then exit")
    add_worker_arguments(s)
    return p


def _budget(args: argparse.Namespace, cfg: dict[str, Any]) -> int:
    if args.episodes is not None:
        budget = args.episodes
    elif args.budget_from is not None:
        import json

        try:
            budget = int(json.loads(Path(args.budget_from).read_text())["episodes"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"--budget-from {args.budget_from}: cannot read 'episodes' ({exc})") from None
    elif "budget_episodes" in cfg["tune"]:
        budget = cfg["tune"]["budget_episodes"]
    else:
        raise ConfigError("no budget: give --episodes N, --budget-from RUN/train_summary.json, or "
                          "tune.budget_episodes in the config")
    if budget < 1:
        raise ConfigError(f"budget={budget} episodes must be >= 1")
    return budget


def open_study_storage(args: argparse.Namespace):
    import optuna

    from agents.storage import StorageError, open_storage, parse_storage

    optuna.logging.set_verbosity(optuna.logging.WARNING)

    if args.study_name is None:
        raise StorageError("--storage needs --study-name NAME (the study every worker joins)")
    spec = parse_storage(args.storage)
    return spec, open_storage(spec, heartbeat_interval=args.heartbeat_interval, grace_period=args.grace_period,
                              max_retry=args.max_retry)


def _export_only(args: argparse.Namespace) -> int:
    from agents.storage import StorageError, load_existing, wait_for_settings

    if args.storage is None:
        raise StorageError("--export reads a shared study: give --storage URL and --study-name NAME")
    spec, storage = open_study_storage(args)
    study = load_existing(storage, args.study_name)
    settings = TuneSettings.from_dict(wait_for_settings(study, 0.0), f"study {args.study_name!r}")
    out = args.out or Path("runs") / "tuned" / f"{settings.robot}.yaml"
    doc = export_gains(settings, study, out, storage_display=str(spec))
    print(f"tt-tune: study {args.study_name!r}: best of {doc['n_trials']} COMPLETE trials (of "
          f"{settings.n_trials}), objective {doc['objective']:.4g} -> {out}")
    print(yaml_dump({"gains": doc["gains"]}), end="")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    from agents.storage import counts, run_local_workers

    try:
        if args.export:
            return _export_only(args)
        if args.config is None:
            raise ConfigError("--config is required (except with --export)")
        if args.study_workers < 1:
            raise ConfigError(f"--study-workers={args.study_workers} must be >= 1")
        if args.storage is None and (args.study_workers > 1 or args.study_name is not None):
            raise ConfigError("--study-workers > 1 and --study-name need --storage URL (a study that processes "
                              "share: postgresql://... or journal:PATH)")
        cfg = load_config(args.config, cli_overrides((), args.env_kwargs))
        budget = _budget(args, cfg)
        per_trial = args.episodes_per_trial or cfg["tune"].get("episodes_per_trial", DEFAULT_EPISODES_PER_TRIAL)
        if per_trial < 1:
            raise ConfigError(f"--episodes-per-trial={per_trial} must be >= 1")
        workers = args.workers or (cfg["n_envs"] if args.study_workers == 1 else 1)
        if workers < 1:
            raise ConfigError(f"--workers={workers} must be >= 1")
        seed = cfg["seed"] if args.seed is None else args.seed
        settings = prepare_settings(cfg, budget=budget, per_trial=per_trial,
                                    sampler_name=args.sampler or cfg["tune"].get("sampler", "cmaes"), seed=seed,
                                    scenarios=args.scenarios or cfg["tune"].get("scenarios", "fixed"),
                                    config_path=str(args.config))
        out = args.out or Path("runs") / "tuned" / f"{settings.robot}.yaml"
        if args.storage is None:
            study = run_search(settings, workers=workers, quiet=args.quiet)
            doc = export_gains(settings, study, out)
        else:
            spec, storage = open_study_storage(args)
            if args.study_workers > 1:
                from agents.storage import create_or_join

                # Create or check the study here, so a bad request fails once, before any worker starts.
                study, _ = create_or_join(storage, args.study_name, settings.to_dict(),
                                          ignore=TuneSettings.NOT_COMPARED,
                                          on_create=lambda s: enqueue_nominal(settings, s))
                # --workers goes explicitly: a child (one study worker) would default to the config's n_envs.
                run_local_workers("agents.tune", [*argv, "--workers", str(workers)], args.study_workers,
                                  total=settings.n_trials,
                                  done=lambda: counts(study).complete, desc=f"tt-tune {settings.robot}",
                                  quiet=args.quiet)
            else:
                # Workers on one study draw different points: the sampler's seed is this process's own.
                sampler_seed = int(np.random.SeedSequence([seed, os.getpid(), time.time_ns()]).generate_state(1)[0])
                study = run_search(settings, storage=storage, study_name=args.study_name, workers=workers,
                                   quiet=args.quiet, local_index=args.worker_index, sampler_seed=sampler_seed)
            c = counts(study)
            if c.complete < settings.n_trials:
                print(f"tt-tune: study {args.study_name!r} has {c.complete} of {settings.n_trials} COMPLETE trials; "
                      "run the same command again to continue it", file=sys.stderr)
                return 1
            if args.no_export:
                return 0
            doc = export_gains(settings, study, out, storage_display=str(spec))
    except ConfigError as exc:
        print(f"tt-tune: {exc}", file=sys.stderr)
        return 2
    print(f"tt-tune: {doc['n_trials']} trials x {doc['episodes_per_trial']} episodes ({doc['sampler']}): best "
          f"objective {doc['objective']:.4g} -> {out}")
    print(yaml_dump({"gains": doc["gains"]}), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
