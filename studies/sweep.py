"""``tt-sweep``: train one config over several seeds through a shared study; each seed is a trial any worker takes.

    tt-sweep --config configs/train/puma_gains.yaml --seeds 0 1 2 --storage postgresql://tt@db:5432/tt \\
             --study-name puma-gains-seeds --runs-dir /shared/runs/puma_gains_seeds     # on every machine

The study is created with one WAITING trial per seed (parameter ``seed``, enqueued); a worker pops one,
runs ``tt-train`` for it into ``RUNS_DIR/seedS`` (the config with ``seed = S``), and completes the trial with
the run's final held-out mean cost; the trial's user attrs record the run dir (``run_dir``, absolute, and
``worker``: host:pid) and the run's timesteps, episodes and wall time. A worker never samples new seeds:
it stops when every seed's trial is complete. A worker that dies mid-run has its trial failed by the
heartbeat and retried by the next worker; the retry resumes the run from its last checkpoint when the run
dir is on a file system the workers share (else it starts the run again), and reuses a finished run's
``train_summary.json``. The summary (``--out``, JSON, default ``RUNS_DIR/sweep.json``) lists every seed
and the held-out cost's mean and standard deviation over seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError, cli_overrides, load_config
from agents.storage import add_worker_arguments

#: Settings two sweep workers may differ in (paths of this machine).
NOT_COMPARED = ("config_path", "runs_dir")


def sweep_settings(cfg: dict[str, Any], seeds: list[int], *, config_path: str, runs_dir: Path) -> dict[str, Any]:
    if not seeds:
        raise ConfigError("--seeds needs at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds {seeds} repeats a seed")
    if cfg["eval"] is None:
        raise ConfigError("tt-sweep compares the seeds' runs on the held-out set: the config needs eval.heldout "
                          "(eval: {heldout: ROBOT, eval_freq: N})")
    return {"kind": "tt-sweep", "config": {k: v for k, v in cfg.items() if k != "seed"}, "seeds": sorted(seeds),
            "config_path": config_path, "runs_dir": str(runs_dir)}


def run_dir_of(runs_dir: Path, seed: int) -> Path:
    return runs_dir / f"seed{seed}"


def make_objective(cfg: dict[str, Any], seeds: list[int], runs_dir: Path):
    """``trial -> final held-out mean cost`` of the run of the trial's seed (trained, resumed or reused)."""
    from agents.checkpoints import latest_checkpoint
    from agents.storage import mid_trial
    from agents.train import train

    def objective(trial: Any) -> float:
        seed = trial.suggest_int("seed", min(seeds), max(seeds))  # the enqueued (or retried) trial's seed
        mid_trial(trial)
        out = run_dir_of(runs_dir, seed)
        trial.set_user_attr("run_dir", str(out.resolve()))
        run_cfg = {**cfg, "seed": int(seed)}
        summary_file = out / "train_summary.json"
        summary = None
        if summary_file.is_file():  # a retry of a trial whose run had finished
            done = json.loads(summary_file.read_text())
            if done.get("seed") == seed and done.get("timesteps", 0) >= cfg["total_timesteps"]:
                summary = done
        if summary is None:
            resume = latest_checkpoint(out / "checkpoints") is not None
            summary = train(run_cfg, out, resume=resume, overwrite=not resume, quiet=True)
        for key in ("timesteps", "episodes", "wall_time_s"):
            trial.set_user_attr(key, summary.get(key))
        return float(summary["final_heldout_mean_cost"])

    return objective


def summarise(study: Any, settings: dict[str, Any], out: Path, *, storage_display: str | None) -> dict[str, Any]:
    """Write the sweep summary (atomic JSON) from the study: every seed's trial and the held-out statistics."""
    from optuna.trial import TrialState

    from baselines.io import atomic_write_json

    rows = []
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        if "seed" not in t.params or t.user_attrs.get("surplus"):
            continue
        rows.append({"seed": int(t.params["seed"]), "trial": t.number, "state": t.state.name,
                     "heldout_mean_cost": t.value if t.state == TrialState.COMPLETE else None,
                     "run_dir": t.user_attrs.get("run_dir"), "worker": t.user_attrs.get("worker"),
                     "timesteps": t.user_attrs.get("timesteps"), "wall_time_s": t.user_attrs.get("wall_time_s"),
                     "retry_of": t.system_attrs.get("retry_history")})
    costs = [r["heldout_mean_cost"] for r in rows if r["state"] == "COMPLETE"]
    summary = {"study": study.study_name, "storage": storage_display, "config": settings["config_path"],
               "name": settings["config"]["name"], "seeds": settings["seeds"], "n_complete": len(costs),
               "heldout_mean_cost_mean": float(np.mean(costs)) if costs else None,
               "heldout_mean_cost_std": float(np.std(costs, ddof=1)) if len(costs) > 1 else None,
               "runs": rows}
    atomic_write_json(out, summary)
    return summary


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tt-sweep", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--config", type=Path, required=True, help="training config YAML")
    p.add_argument("--seeds", type=int, nargs="+", required=True, help="one training run per seed")
    p.add_argument("--runs-dir", type=Path, default=None, help="run dirs RUNS_DIR/seedS (default: runs/sweeps/NAME; "
                                                                "shared by the machines if possible)")
    p.add_argument("--timesteps", type=int, default=None, help="override total_timesteps")
    p.add_argument("--n-envs", type=int, default=None, help="override n_envs")
    p.add_argument("--env-kwargs", nargs="+", action="extend", default=[], metavar="KEY=VALUE")
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE", dest="sets",
                   help="override any config key, dotted")
    p.add_argument("--out", type=Path, default=None, help="summary JSON (default: RUNS_DIR/sweep.json)")
    p.add_argument("--quiet", action="store_true")
    s = p.add_argument_group("shared study")
    s.add_argument("--storage", required=True, metavar="URL", help="as tt-tune --storage")
    s.add_argument("--study-name", required=True, metavar="NAME")
    s.add_argument("--study-workers", type=int, default=1, metavar="N", help="local worker processes (each trains "
                                                                              "one seed at a time)")
    add_worker_arguments(s)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    from agents.storage import counts, create_or_join, run_local_workers, run_worker
    from agents.tune import open_study_storage

    try:
        if args.study_workers < 1:
            raise ConfigError(f"--study-workers={args.study_workers} must be >= 1")
        cfg = load_config(args.config, cli_overrides(args.sets, args.env_kwargs, total_timesteps=args.timesteps,
                                                     n_envs=args.n_envs))
        runs_dir = args.runs_dir or Path("runs") / "sweeps" / cfg["name"]
        settings = sweep_settings(cfg, list(args.seeds), config_path=str(args.config), runs_dir=runs_dir)
        spec, storage = open_study_storage(args)

        def enqueue_seeds(study: Any) -> None:
            for seed in settings["seeds"]:
                study.enqueue_trial({"seed": seed})

        study, _ = create_or_join(storage, args.study_name, settings, on_create=enqueue_seeds, ignore=NOT_COMPARED)
        n = len(settings["seeds"])
        if args.study_workers > 1:
            run_local_workers("studies.sweep", argv, args.study_workers, total=n, done=lambda: counts(study).complete,
                              desc=f"tt-sweep {cfg['name']}", quiet=args.quiet)
        else:
            from tqdm import tqdm

            bar = tqdm(total=n, desc=f"tt-sweep {cfg['name']}", unit="seed", disable=args.quiet, dynamic_ncols=True)
            try:
                run_worker(study, make_objective(cfg, settings["seeds"], runs_dir), budget=n, enqueued_only=True,
                           poll_s=1.0, local_index=args.worker_index,
                           on_trial=lambda s, _r: (setattr(bar, "n", min(counts(s).complete, n)), bar.refresh()))
            finally:
                bar.close()
        c = counts(study)
        if c.complete < n:
            print(f"tt-sweep: study {args.study_name!r} has {c.complete} of {n} seeds complete ({c.failed} trials "
                  "failed); run the same command again to continue", file=sys.stderr)
            return 1
        if args.no_export:
            return 0
        out = args.out or runs_dir / "sweep.json"
        summary = summarise(study, settings, out, storage_display=str(spec))
    except ConfigError as exc:
        print(f"tt-sweep: {exc}", file=sys.stderr)
        return 2
    print(f"tt-sweep: {summary['n_complete']} seeds of {summary['name']}: held-out mean cost "
          f"{summary['heldout_mean_cost_mean']:.4g}" +
          (f" +- {summary['heldout_mean_cost_std']:.3g}" if summary["heldout_mean_cost_std"] is not None else "") +
          f" -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
