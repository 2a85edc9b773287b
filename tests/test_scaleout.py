"""Scale-out: tt-tune workers sharing one study on a real PostgreSQL server (started here, see tests/pgserver.py)
and on a journal file; a worker SIGKILLed in the middle of a trial; the budget kept exactly; retries; export;
resume; and the errors (bad URL, server down, a study with other settings) before any episode."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from pgserver import PostgresUnavailable, TempPostgres, free_port  # tests/ is on sys.path under pytest

from agents import tune as tune_mod
from agents.storage import SETTINGS_ATTR, open_storage, parse_storage
from agents.tune import load_gains, main, trials_path

REPO = Path(__file__).resolve().parents[1]
PUMA = REPO / "configs" / "train" / "puma_gains.yaml"
BUDGET = 6  # trials of one episode each
# Short episodes on the Python inner loop (the compiled one costs seconds to load in every new process).
SHORT = ["--episodes-per-trial", "1", "--env-kwargs", "episode_length=0.3", "inner_loop=python", "--workers", "1",
         "--quiet"]
FAST_HEARTBEAT = ["--heartbeat-interval", "1", "--grace-period", "2"]


@pytest.fixture(scope="session")
def pg_url():
    """A real PostgreSQL server for the session: FAILS in CI if it cannot start, skips elsewhere."""
    server = None
    try:
        server = TempPostgres()
        url = server.start()
    except (PostgresUnavailable, OSError, subprocess.SubprocessError) as exc:
        if server is not None:
            server.stop()
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the PostgreSQL tests, but the server did not start: {exc}")
        pytest.skip(f"no PostgreSQL server here (and CI is unset): {exc}")
    yield url
    server.stop()


def tune_argv(storage: str, study: str, out: Path, *extra: str, budget: int = BUDGET) -> list[str]:
    return ["--config", str(PUMA), "--episodes", str(budget), *SHORT, "--storage", storage, "--study-name", study,
            "--out", str(out), *FAST_HEARTBEAT, *extra]


def spawn(argv: list[str], **env: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "agents.tune", *argv], cwd=REPO, env={**os.environ, **env},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for(path: Path, procs: list[subprocess.Popen], timeout: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout
    while not path.exists():
        for p in procs:
            if p.poll() is not None:
                pytest.fail(f"a worker ended before the hook ({p.returncode}): {p.stdout.read()}")
        assert time.monotonic() < deadline, "no trial reached the test hook"
        time.sleep(0.1)
    return json.loads(path.read_text())


def load(storage: str, study: str):
    import optuna

    return optuna.load_study(study_name=study, storage=open_storage(storage, heartbeat_interval=1, grace_period=2))


def check_killed_study(storage: str, study_name: str, killed: int, out: Path) -> None:
    """Exactly the budget COMPLETE, the killed trial FAIL and retried once (COMPLETE), export = best trial."""
    from optuna.trial import TrialState

    study = load(storage, study_name)
    trials = study.get_trials()
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len(complete) == BUDGET
    assert trials[killed].state == TrialState.FAIL
    retries = [t for t in trials if t.system_attrs.get("failed_trial") == killed]
    assert len(retries) == 1 and retries[0].system_attrs["retry_history"] == [killed]
    assert retries[0].state == TrialState.COMPLETE and retries[0].params == trials[killed].params
    assert not [t for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    best = min(complete, key=lambda t: t.value)
    doc = load_gains(out)
    settings = study.user_attrs[SETTINGS_ATTR]
    expected = {n: settings["nominal_gains"][n] * 10.0 ** best.params[f"log10_{n}"] for n in settings["gain_names"]}
    assert doc["gains"] == pytest.approx(expected, rel=1e-12)
    assert doc["objective"] == best.value and doc["best_trial"] == best.number and doc["n_trials"] == BUDGET
    history = json.loads(trials_path(out).read_text())
    assert [t["number"] for t in history["trials"]] == [t.number for t in complete]
    assert history["study"]["trial_states"]["FAIL"] >= 1


def test_postgres_two_machines_one_killed_mid_trial(pg_url, tmp_path):
    """Two independent tt-tune processes (as on two machines); one is SIGKILLed inside its second trial."""
    out_a, out_b, hang = tmp_path / "a.yaml", tmp_path / "b.yaml", tmp_path / "hang.json"
    a = spawn(tune_argv(pg_url, "kill-pg", out_a, "--sampler", "tpe"), TT_STUDY_TEST_HANG_FILE=str(hang),
              TT_STUDY_TEST_TRIAL_SLEEP="0.3")
    b = spawn(tune_argv(pg_url, "kill-pg", out_b, "--sampler", "tpe"), TT_STUDY_TEST_GATE_FILE=str(hang),
              TT_STUDY_TEST_TRIAL_SLEEP="0.3")
    try:
        info = wait_for(hang, [a, b])
        assert info["pid"] == a.pid
        a.send_signal(signal.SIGKILL)
        assert a.wait(timeout=30) == -signal.SIGKILL
        out, _ = b.communicate(timeout=120)
        assert b.returncode == 0, out
    finally:
        for p in (a, b):
            if p.poll() is None:
                p.kill()
            p.wait()
            p.stdout.close()
    check_killed_study(pg_url, "kill-pg", info["trial"], out_b)
    assert load(pg_url, "kill-pg").get_trials()[0].user_attrs.get("nominal")  # TPE starts at the paper's gains
    # A worker started later finds the budget complete: it runs nothing and exports the same gains.
    late, n_trials = tmp_path / "late.yaml", len(load(pg_url, "kill-pg").get_trials())
    assert main(tune_argv(pg_url, "kill-pg", late, "--sampler", "tpe")) == 0
    assert load_gains(late)["gains"] == load_gains(out_b)["gains"]
    assert len(load(pg_url, "kill-pg").get_trials()) == n_trials


def test_journal_study_workers_one_killed_mid_trial(tmp_path):
    """``--study-workers 2`` on a journal file: local worker 0 is SIGKILLed inside its second trial."""
    journal = f"journal:{tmp_path / 'study.journal'}"
    out, hang = tmp_path / "g.yaml", tmp_path / "hang.json"
    parent = spawn(tune_argv(journal, "kill-journal", out, "--sampler", "cmaes", "--study-workers", "2"),
                   TT_STUDY_TEST_HANG_FILE=str(hang), TT_STUDY_TEST_HANG_WORKER="0", TT_STUDY_TEST_GATE_FILE=str(hang),
                   TT_STUDY_TEST_TRIAL_SLEEP="0.3")
    try:
        info = wait_for(hang, [parent])
        assert info["pid"] != parent.pid
        os.kill(info["pid"], signal.SIGKILL)
        text, _ = parent.communicate(timeout=120)
    finally:
        if parent.poll() is None:
            parent.kill()
        parent.wait()
        parent.stdout.close()
    assert parent.returncode == 0, text
    assert "study worker 0 was killed by signal 9" in text
    check_killed_study(journal, "kill-journal", info["trial"], out)


def test_resume_after_every_worker_stopped_and_export_any_time(tmp_path, monkeypatch, capsys):
    journal = f"journal:{tmp_path / 's.journal'}"
    out = tmp_path / "g.yaml"
    monkeypatch.setenv("TT_STUDY_TEST_STOP_AFTER", "2")  # the worker stops after two trials (as if interrupted)
    assert main(tune_argv(journal, "resume", out, "--sampler", "cmaes")) == 1
    assert "has 2 of 6 COMPLETE trials" in capsys.readouterr().err and not out.exists()
    partial = tmp_path / "partial.yaml"
    assert main(["--export", "--storage", journal, "--study-name", "resume", "--out", str(partial)]) == 0
    doc = load_gains(partial)
    assert doc["n_trials"] == 2 and "partial: 2 of 6" in doc["source"]
    monkeypatch.delenv("TT_STUDY_TEST_STOP_AFTER")
    assert main(tune_argv(journal, "resume", out, "--sampler", "cmaes")) == 0
    study = load(journal, "resume")
    assert [t.number for t in study.get_trials()] == list(range(BUDGET))
    assert len({t.user_attrs["worker"] for t in study.get_trials()}) == 1  # in-process: one pid both times
    assert load_gains(out)["n_trials"] == BUDGET


@pytest.fixture
def no_episodes(monkeypatch):
    """Any episode run fails the test: errors must come before the first one."""
    def refuse(*a, **k):
        raise AssertionError("an episode runner was started before the error")

    monkeypatch.setattr(tune_mod, "EpisodeRunner", refuse)


@pytest.mark.parametrize("url, match", [
    ("mysql://u@localhost/db", "scheme 'mysql' is not supported"),
    ("postgresql://u@localhost:port/db", "not a valid PostgreSQL URL"),
    ("postgresql://u:secret@localhost:5432", "names no database"),
    ("sqlite:///tune.db", "SQLite must not be shared"),
    ("tune.db", "neither a URL nor a journal file"),
    ("journal:", "names no file"),
])
def test_bad_storage_urls_exit_2_naming_the_problem(tmp_path, capsys, no_episodes, url, match):
    assert main(tune_argv(url, "x", tmp_path / "g.yaml")) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "secret" not in err


def test_server_down_exits_2_in_one_line(tmp_path, capsys, no_episodes):
    url = f"postgresql://tt:pw@127.0.0.1:{free_port()}/nobody_listens"
    t0 = time.monotonic()
    assert main(tune_argv(url, "x", tmp_path / "g.yaml")) == 2
    err = capsys.readouterr().err
    assert "cannot connect to the PostgreSQL server" in err and f"127.0.0.1:{url.split(':')[3]}" in err
    assert err.count("\n") == 1 and ":pw@" not in err and time.monotonic() - t0 < 15


def test_joining_with_other_settings_exits_2_naming_them(pg_url, tmp_path, capsys, monkeypatch):
    assert main(tune_argv(pg_url, "settings", tmp_path / "g.yaml", "--sampler", "tpe", budget=2)) == 0
    capsys.readouterr()
    monkeypatch.setattr(tune_mod, "EpisodeRunner", lambda *a, **k: pytest.fail("ran episodes"))
    argv = tune_argv(pg_url, "settings", tmp_path / "g.yaml", "--sampler", "cmaes", budget=2)
    argv[argv.index("episode_length=0.3")] = "episode_length=0.4"
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "study 'settings' was created with other settings" in err
    assert "sampler: study has 'tpe', this worker 'cmaes'" in err
    assert "env_kwargs.episode_length: study has 0.3, this worker 0.4" in err
    assert main(tune_argv(pg_url, "settings", tmp_path / "g.yaml", "--sampler", "tpe", budget=3)) == 2
    assert "n_trials: study has 2, this worker 3" in capsys.readouterr().err


def test_cli_requests_that_need_a_storage(tmp_path, capsys):
    assert main(["--config", str(PUMA), "--episodes", "2", "--study-workers", "2"]) == 2
    assert "need --storage" in capsys.readouterr().err
    assert main(["--export", "--out", str(tmp_path / "g.yaml")]) == 2
    assert "--export reads a shared study" in capsys.readouterr().err
    assert main(["--export", "--storage", f"journal:{tmp_path / 'j.journal'}", "--study-name", "none"]) == 2
    assert "no study 'none'" in capsys.readouterr().err
    assert main(["--config", str(PUMA), "--episodes", "2", "--episodes-per-trial", "1", "--storage",
                 f"journal:{tmp_path / 'j.journal'}"]) == 2
    assert "needs --study-name" in capsys.readouterr().err


def test_storage_url_forms():
    assert parse_storage("postgresql://u:p@h:5433/db").target == "postgresql+psycopg://u:p@h:5433/db"
    assert parse_storage("postgres://u:p@h/db").display == "postgresql://u:***@h/db"
    assert parse_storage("postgresql+psycopg://u@h/db").kind == "postgresql"
    assert parse_storage("runs/study.journal").kind == parse_storage("journal:/tmp/x").kind == "journal"
    assert parse_storage("study.log").target == "study.log"


def short_heldout(tmp_path: Path, n: int = 2) -> Path:
    """The first ``n`` PUMA held-out scenarios with short episodes on the Python loop (tests only)."""
    from tt_envs.scenarios import load_heldout

    hs = load_heldout("puma")
    doc = {"heldout": "puma-short", "env_id": hs.env_id,
           "env_kwargs": {**hs.env_kwargs, "episode_length": 0.3, "inner_loop": "python"},
           "scenarios": hs.scenarios[:n]}
    path = tmp_path / "puma-short.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_oracle_tunes_each_scenario_in_its_own_study(pg_url, tmp_path):
    from studies.oracle import main as oracle_main

    heldout, out = short_heldout(tmp_path), tmp_path / "oracle.json"
    argv = ["--config", str(PUMA), "--heldout", str(heldout), "--first", "2", "--trials", "3", "--sampler", "tpe",
            "--storage", pg_url, "--study-name", "oracle", "--out", str(out), "--quiet", *FAST_HEARTBEAT]
    assert oracle_main(argv) == 0
    summary = json.loads(out.read_text())
    assert [r["name"] for r in summary["scenarios"]] == ["puma-h00", "puma-h01"]
    for row in summary["scenarios"]:
        study = load(pg_url, f"oracle.{row['name']}")
        values = [t.value for t in study.get_trials()]
        assert len(values) == 3 and row["oracle_cost"] == min(values) <= row["paper_cost"]
        # TPE's first trial is the paper's gains on the very episode the summary re-runs for paper_cost
        assert values[0] == pytest.approx(row["paper_cost"], rel=1e-9)
        assert study.user_attrs[SETTINGS_ATTR]["scenario"]["index"] == row["index"]
    assert summary["scenarios"][0]["scenario"] != summary["scenarios"][1]["scenario"]


def test_sweep_trains_each_seed_as_a_trial_and_records_its_run_dir(pg_url, tmp_path, capsys):
    from studies.sweep import main as sweep_main

    runs, heldout = tmp_path / "runs", short_heldout(tmp_path)
    argv = ["--config", str(PUMA), "--seeds", "0", "1", "--runs-dir", str(runs), "--timesteps", "64", "--n-envs", "1",
            "--env-kwargs", "episode_length=0.3", "inner_loop=python", "--set", f"eval.heldout={heldout}",
            "vec_env=dummy", "eval.eval_freq=64", "hyperparameters.n_steps=32", "hyperparameters.batch_size=32",
            "checkpoint_freq=0",
            "--storage", pg_url, "--study-name", "sweep", "--quiet", *FAST_HEARTBEAT]
    assert sweep_main(argv) == 0
    summary = json.loads((runs / "sweep.json").read_text())
    assert sorted(r["seed"] for r in summary["runs"]) == [0, 1] and summary["n_complete"] == 2
    for r in summary["runs"]:
        run_dir = Path(r["run_dir"])
        run = json.loads((run_dir / "train_summary.json").read_text())
        assert run_dir == (runs / f"seed{r['seed']}").resolve() and (run_dir / "model.zip").is_file()
        assert run["seed"] == r["seed"] and r["heldout_mean_cost"] == run["final_heldout_mean_cost"]
    assert len(load(pg_url, "sweep").get_trials()) == 2  # no sampled trials beside the enqueued seeds
    assert sweep_main(argv) == 0  # rejoining a finished sweep trains nothing
    assert len(load(pg_url, "sweep").get_trials()) == 2
    capsys.readouterr()
    assert sweep_main([*argv[:3], "2", *argv[3:]]) == 2
    assert "seeds: study has [0, 1], this worker [0, 1, 2]" in capsys.readouterr().err


@pytest.mark.parametrize("other_ends", ["COMPLETE", "FAIL"])
def test_worker_waits_while_the_budget_is_taken_by_a_running_trial(other_ends):
    """Budget 2, one trial COMPLETE and one RUNNING in 'another worker': this worker creates no trial while
    that one may still complete; if it completes, the worker stops with exactly 2, if it fails, the worker
    runs the missing trial."""
    import threading

    import optuna

    from agents.storage import run_worker

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study()
    study.tell(study.ask(), 1.0)
    other = study.ask()
    reports = []
    worker = threading.Thread(target=lambda: reports.append(run_worker(study, lambda t: 0.5, budget=2, poll_s=0.02)))
    worker.start()
    time.sleep(0.3)
    assert worker.is_alive() and len(study.trials) == 2
    if other_ends == "COMPLETE":
        study.tell(other, 2.0)
    else:
        study.tell(other, state=optuna.trial.TrialState.FAIL)
    worker.join(10)
    assert not worker.is_alive()
    states = [t.state.name for t in study.trials]
    assert states.count("COMPLETE") == 2
    assert reports[0].completed == (0 if other_ends == "COMPLETE" else 1) and reports[0].surplus == 0


def test_a_trial_failed_by_another_worker_is_dropped_not_counted():
    """A worker too slow to beat (its trial failed as stale by another) drops its result; the budget is
    then met by a new trial, so the dropped one never counts."""
    import optuna

    from agents.storage import run_worker

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study()
    calls = []

    def objective(trial):
        calls.append(trial.number)
        if len(calls) == 1:  # what another worker's fail_stale_trials does to this trial meanwhile
            study._storage.set_trial_state_values(trial._trial_id, optuna.trial.TrialState.FAIL)
        return 1.0

    with pytest.warns(UserWarning, match="dropped"):
        report = run_worker(study, objective, budget=1)
    assert [t.state.name for t in study.trials] == ["FAIL", "COMPLETE"]
    assert report.dropped == 1 and report.completed == 1 and calls == [0, 1]
