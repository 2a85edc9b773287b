"""Scale-out figures for the README: trials per minute of one tt-tune study with 1 and 2 workers, and the
storage's overhead per trial.

    python scripts/bench_scaleout.py                      # starts a throw-away PostgreSQL server (tests/pgserver.py)
    python scripts/bench_scaleout.py --storage postgresql://tt@db:5432/tt --trials 60

1. Overhead: the worker loop tt-tune uses (agents.storage.run_worker: admission, heartbeat, retries) on an
   empty objective (five suggested floats, value 0; random sampler, so no sampler cost), ``--empty-trials``
   trials, on an in-memory study, on PostgreSQL and on a journal file: ms per trial, and the difference to
   in-memory (what the database costs each trial).
2. Throughput: ``tt-tune --study-workers K`` (K = 1, 2, alternated ``--repeats`` times) on the PUMA gains
   config, ``--episodes-per-trial`` full 15 s episodes per trial, one episode process per worker, ``--trials``
   trials on a new PostgreSQL study each; trials per minute from the study's own timestamps, in steady state
   (from the moment every worker finished its first trial, which loads the compiled inner loop, to the last
   completion).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))


def empty_trials(storage, name: str, n: int) -> float:
    """Seconds per trial of the worker loop with an empty objective."""
    import optuna

    from agents.storage import create_or_join, run_worker

    study, _ = create_or_join(storage, name, {"kind": "bench"}, sampler=optuna.samplers.RandomSampler(seed=0))

    def objective(trial) -> float:
        for i in range(5):
            trial.suggest_float(f"x{i}", -1.0, 1.0)
        return 0.0

    t0 = time.perf_counter()
    run_worker(study, objective, budget=n)
    return (time.perf_counter() - t0) / n


def throughput(url: str, k: int, trials: int, per_trial: int) -> dict:
    """Run tt-tune with K local study workers on a fresh study; trials/min from the trials' timestamps."""
    import optuna

    from agents.storage import open_storage

    name = f"bench-{k}w-{os.getpid()}-{time.time_ns()}"
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "agents.tune", "--config", str(REPO / "configs/train/puma_gains.yaml"),
               "--episodes", str(trials * per_trial), "--episodes-per-trial", str(per_trial), "--workers", "1",
               "--study-workers", str(k), "--storage", url, "--study-name", name, "--out", f"{tmp}/g.yaml", "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=REPO, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
    study = optuna.load_study(study_name=name, storage=open_storage(url))
    done = [t for t in study.get_trials() if t.state == optuna.trial.TrialState.COMPLETE]
    # Steady state: from the moment every worker has finished its first trial (which loads the compiled
    # inner loop, seconds) to the last completion; the trials started in that window.
    workers = {t.user_attrs["worker"] for t in done}
    t0 = max(min(t.datetime_complete for t in done if t.user_attrs["worker"] == w) for w in workers)
    steady = [t for t in done if t.datetime_start >= t0]
    span = (max(t.datetime_complete for t in steady) - t0).total_seconds()
    return {"workers": k, "load_avg_1min": os.getloadavg()[0], "trials": len(done), "steady_trials": len(steady),
            "span_s": span, "trials_per_min": 60.0 * len(steady) / span, "wall_s_with_startup": wall}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--storage", default=None, help="postgresql://... (default: start a throw-away server)")
    p.add_argument("--empty-trials", type=int, default=100)
    p.add_argument("--trials", type=int, default=60, help="trials per throughput run")
    p.add_argument("--episodes-per-trial", type=int, default=8, help="tt-tune's default M")
    p.add_argument("--repeats", type=int, default=2, help="runs of 1 then 2 workers, alternated (a shared machine's "
                                                          "load drifts); the ratio is the median of the pairs'")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = p.parse_args()

    import optuna

    from agents.storage import open_storage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    server = None
    url = args.storage
    if url is None:
        from pgserver import TempPostgres

        server = TempPostgres()
        url = server.start()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            n = args.empty_trials
            per = {"in-memory": empty_trials(optuna.storages.InMemoryStorage(), "empty", n),
                   "postgresql": empty_trials(open_storage(url), f"empty-{time.time_ns()}", n),
                   "journal": empty_trials(open_storage(f"journal:{tmp}/bench.journal"), "empty", n)}
        rows = [throughput(url, k, args.trials, args.episodes_per_trial) for _ in range(args.repeats) for k in (1, 2)]
    finally:
        if server is not None:
            server.stop()
    ms = {k: 1e3 * v for k, v in per.items()}
    result = {"cpu_count": os.cpu_count(), "load_avg_1min": os.getloadavg()[0], "empty_trials": args.empty_trials,
              "ms_per_empty_trial": ms,
              "db_overhead_ms_per_trial": {k: ms[k] - ms["in-memory"] for k in ("postgresql", "journal")},
              "throughput": rows,
              "ratio_2_to_1": statistics.median(rows[i + 1]["trials_per_min"] / rows[i]["trials_per_min"]
                                                for i in range(0, len(rows), 2)),
              "episodes_per_trial": args.episodes_per_trial}
    print(f"empty objective, {n} trials (ms/trial): " + ", ".join(f"{k} {v:.1f}" for k, v in ms.items()))
    print("database overhead per trial (ms, vs in-memory): " +
          ", ".join(f"{k} {v:.1f}" for k, v in result["db_overhead_ms_per_trial"].items()))
    for r in rows:
        print(f"tt-tune PUMA, {args.episodes_per_trial} x 15 s episodes/trial, {r['workers']} worker(s) on "
              f"PostgreSQL: {r['trials_per_min']:.1f} trials/min ({r['steady_trials']} steady-state trials in "
              f"{r['span_s']:.1f} s; load average {r['load_avg_1min']:.2f})")
    print(f"ratio 2 workers / 1 worker (median of {args.repeats} pairs): {result['ratio_2_to_1']:.2f} "
          f"(cpu_count {result['cpu_count']})")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
