"""Shared Optuna studies: storage URLs, heartbeats, and a worker loop that keeps the study's trial budget.

``tt-tune``, ``tt-oracle`` and ``tt-sweep`` run their trials through one Optuna study that any number of
processes, on any machines, join by giving the same ``--storage URL --study-name NAME``:

- ``postgresql://USER[:PASSWORD]@HOST[:PORT]/DATABASE`` (also ``postgres://`` and
  ``postgresql+psycopg://``): Optuna's RDB storage on a PostgreSQL server, for workers on many machines.
  A plain ``postgresql://`` URL is given to SQLAlchemy as ``postgresql+psycopg://`` (psycopg 3, the
  driver the ``train`` extra installs).
- ``journal:PATH``, or a bare ``PATH`` ending in ``.journal`` or ``.log``: Optuna's journal storage in one
  file, for the processes of one host (the heartbeat added to it compares wall-clock times written by
  different processes, which only one host's processes share exactly).
- SQLite is refused: Optuna's docs say it must not be shared by parallel workers.

Why a worker loop of our own around ``study.optimize(n_trials=1)``: the budget is the study's (a number
of COMPLETE trials), not one process's, and several workers must together stop at exactly that number.
Optuna's ``MaxTrialsCallback`` only stops a worker *after* a trial, so two workers finishing at once
overshoot. Here a trial is *admitted* only if fewer than ``budget`` live trials (COMPLETE, RUNNING or
WAITING) have a lower number; trial numbers are handed out atomically by the storage, so the lowest
numbers win and no more than ``budget`` trials can complete. A trial that is not admitted waits (its
heartbeat keeps running) until the trials ahead of it finish, or is PRUNED (``user_attrs["surplus"]``)
once the budget is reached or a retried trial is waiting for a worker.

Dead workers: with a heartbeat (``heartbeat_interval`` s), a RUNNING trial whose last heartbeat is older
than ``grace_period`` s is marked FAIL by whichever worker looks next (Optuna's ``fail_stale_trials``,
run before every trial and while waiting) and re-queued as a WAITING copy with the same parameters by
``RetryHeartbeatStaleTrialCallback`` (Optuna >= 4.9's name for ``RetryFailedTrialCallback``), which records
``failed_trial`` and ``retry_history`` in the copy's system attrs. A worker that was only slow and comes
back finds its trial FAIL: its result is dropped (the retry counts instead), so no trial counts twice.
Optuna's journal storage has no heartbeat; :class:`HeartbeatJournalStorage` adds one (a system attr
holding the host's wall clock: the journal is one host's, so its workers share one clock).
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.config import ConfigError
from tt_envs import validation as val

#: Study user attr holding the settings every joining worker must share.
SETTINGS_ATTR = "tt_settings"
#: Journal storage: trial system attr with the time (``time.time()``) of the trial's last heartbeat.
HEARTBEAT_ATTR = "tt:heartbeat"
DEFAULT_HEARTBEAT_S = 10
DEFAULT_GRACE_S = 30
DEFAULT_MAX_RETRY = 3


def add_worker_arguments(group: Any) -> None:
    """The options every shared-study worker takes (tt-tune, tt-oracle, tt-sweep), on an argparse group."""
    import argparse

    group.add_argument("--heartbeat-interval", type=int, default=DEFAULT_HEARTBEAT_S, metavar="S",
                       help=f"seconds between a running trial's heartbeats (default {DEFAULT_HEARTBEAT_S})")
    group.add_argument("--grace-period", type=int, default=DEFAULT_GRACE_S, metavar="S",
                       help=f"a running trial without heartbeat for S seconds is failed and retried (default "
                            f"{DEFAULT_GRACE_S})")
    group.add_argument("--max-retry", type=int, default=DEFAULT_MAX_RETRY, metavar="N",
                       help=f"retries of one trial whose workers died (default {DEFAULT_MAX_RETRY})")
    # Set by --study-workers for its children only.
    group.add_argument("--worker-index", type=int, default=None, help=argparse.SUPPRESS)
    group.add_argument("--no-export", action="store_true", help=argparse.SUPPRESS)
POSTGRES_SCHEMES = ("postgresql", "postgres", "postgresql+psycopg")
JOURNAL_SUFFIXES = (".journal", ".log")
STORAGE_SYNTAX = ("postgresql://USER[:PASSWORD]@HOST[:PORT]/DATABASE, journal:PATH, or a PATH ending in "
                  ".journal or .log")

# Test hooks (environment variables, read by run_worker only; never set outside the tests):
#  TT_STUDY_TEST_HANG_FILE=PATH   after TT_STUDY_TEST_HANG_AFTER (default 1) admitted trials of this process,
#                                 write {"pid", "trial"} to PATH and sleep inside the next trial until killed;
#  TT_STUDY_TEST_HANG_WORKER=I    ... only in local study worker I (--study-workers);
#  TT_STUDY_TEST_GATE_FILE=PATH   every trial of a process that does not hang waits until PATH exists (so the
#                                 other workers cannot finish the budget before the hang: a deterministic test);
#  TT_STUDY_TEST_TRIAL_SLEEP=S    sleep S seconds in every admitted trial (so trials of two workers overlap);
#  TT_STUDY_TEST_STOP_AFTER=N     return after N completed trials of this process (a worker that was stopped).
HOOK_HANG_FILE = "TT_STUDY_TEST_HANG_FILE"
HOOK_HANG_AFTER = "TT_STUDY_TEST_HANG_AFTER"
HOOK_HANG_WORKER = "TT_STUDY_TEST_HANG_WORKER"
HOOK_TRIAL_SLEEP = "TT_STUDY_TEST_TRIAL_SLEEP"
HOOK_GATE_FILE = "TT_STUDY_TEST_GATE_FILE"
HOOK_STOP_AFTER = "TT_STUDY_TEST_STOP_AFTER"


class StorageError(ConfigError):
    """A storage URL is malformed, its server cannot be reached, or a study does not match (CLI exit 2)."""


@dataclass(frozen=True)
class StorageSpec:
    """A parsed ``--storage`` value."""

    kind: str  # "postgresql" or "journal"
    target: str  # the SQLAlchemy URL (postgresql+psycopg://...) or the journal file's path
    display: str  # for messages and files: the password masked

    def __str__(self) -> str:
        return self.display


def parse_storage(text: str) -> StorageSpec:
    """Parse a ``--storage`` value (see the module docstring); raises :class:`StorageError` naming it."""
    if not isinstance(text, str) or not text.strip():
        raise StorageError(f"--storage {text!r} is empty; give {STORAGE_SYNTAX}")
    text = text.strip()
    if text.startswith("journal:"):
        path = text[len("journal:"):]
        if path.startswith("//"):
            path = path[2:]
        if not path:
            raise StorageError(f"--storage {text!r} names no file; give journal:PATH")
        return StorageSpec("journal", str(Path(path).expanduser()), f"journal:{path}")
    if "://" not in text:
        if text.endswith(JOURNAL_SUFFIXES):
            return StorageSpec("journal", str(Path(text).expanduser()), f"journal:{text}")
        raise StorageError(f"--storage {text!r} is neither a URL nor a journal file; give {STORAGE_SYNTAX}")
    scheme, rest = text.split("://", 1)
    if scheme.startswith("sqlite"):
        raise StorageError(f"--storage {text!r}: SQLite must not be shared by parallel workers (Optuna's docs); "
                           "use journal:PATH for the workers of one host or postgresql://... for several hosts")
    if scheme not in POSTGRES_SCHEMES:
        raise StorageError(f"--storage {text!r}: scheme {scheme!r} is not supported; give {STORAGE_SYNTAX}")
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        url = make_url("postgresql+psycopg://" + rest)
        _ = url.port  # a non-numeric port raises here
    except (ArgumentError, ValueError) as exc:
        raise StorageError(f"--storage {_mask(text)}: not a valid PostgreSQL URL ({exc}); give "
                           "postgresql://USER[:PASSWORD]@HOST[:PORT]/DATABASE") from None
    if not url.database:
        raise StorageError(f"--storage {_mask(text)} names no database; give "
                           "postgresql://USER[:PASSWORD]@HOST[:PORT]/DATABASE")
    return StorageSpec("postgresql", url.render_as_string(hide_password=False),
                       url.render_as_string(hide_password=True).replace("postgresql+psycopg://", "postgresql://"))


def _mask(text: str) -> str:
    """``text`` with a URL's password replaced by ***."""
    if "://" in text and "@" in text.split("://", 1)[1]:
        scheme, rest = text.split("://", 1)
        cred, at, host = rest.rpartition("@")
        if ":" in cred:
            cred = cred.split(":", 1)[0] + ":***"
        return f"{scheme}://{cred}{at}{host}"
    return text


def _first_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


def _heartbeat_classes():
    """Optuna >= 4.9 names (RetryFailedTrialCallback and failed_trial_callback are deprecated there)."""
    import optuna

    retry = getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None)
    if retry is not None:
        return retry, "heartbeat_stale_trial_callback"
    return optuna.storages.RetryFailedTrialCallback, "failed_trial_callback"


def open_storage(spec: StorageSpec | str, *, heartbeat_interval: int = DEFAULT_HEARTBEAT_S,
                 grace_period: int | None = DEFAULT_GRACE_S, max_retry: int | None = DEFAULT_MAX_RETRY):
    """An Optuna storage with heartbeat and retries of stale trials; connects now, so a server that is
    down fails here (:class:`StorageError`, one line) and not in the middle of a search."""
    import optuna

    if isinstance(spec, str):
        spec = parse_storage(spec)
    if not (val.is_integer(heartbeat_interval) and heartbeat_interval >= 1):
        raise StorageError(f"--heartbeat-interval={heartbeat_interval!r} must be an integer >= 1 (seconds)")
    if grace_period is not None and not (val.is_integer(grace_period) and grace_period > heartbeat_interval):
        raise StorageError(f"--grace-period={grace_period!r} must be an integer > the heartbeat interval "
                           f"({heartbeat_interval} s)")
    if max_retry is not None and not (val.is_integer(max_retry) and max_retry >= 0):
        raise StorageError(f"--max-retry={max_retry!r} must be an integer >= 0")
    retry_cls, cb_keyword = _heartbeat_classes()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        callback = retry_cls(max_retry=max_retry)
        if spec.kind == "journal":
            return _open_journal(spec, heartbeat_interval, grace_period, callback)
        if _find_spec("psycopg") is None:
            raise StorageError(f"--storage {spec}: the PostgreSQL driver psycopg 3 is not installed "
                               "(pip install 'psycopg[binary]'; it is in the train extra)")
        return _open_postgres(spec, heartbeat_interval, grace_period, callback, cb_keyword)


#: pg_advisory_lock key held while Optuna creates or checks its tables: two workers starting at once on an
#: empty database would otherwise both run CREATE TABLE (a UniqueViolation for the second).
SCHEMA_LOCK_KEY = 0x7474_7475_6E65  # "tttune"


def _open_postgres(spec: StorageSpec, heartbeat_interval: int, grace_period: int | None, callback, cb_keyword: str):
    import optuna
    import psycopg
    import sqlalchemy.exc

    try:
        lock = psycopg.connect(spec.target.replace("postgresql+psycopg://", "postgresql://", 1), connect_timeout=10,
                               autocommit=True)
    except psycopg.Error as exc:
        raise StorageError(f"cannot connect to the PostgreSQL server of --storage {spec}: {_first_line(exc)}") from None
    try:
        lock.execute("SELECT pg_advisory_lock(%s)", (SCHEMA_LOCK_KEY,))
        return optuna.storages.RDBStorage(
            spec.target, heartbeat_interval=heartbeat_interval, grace_period=grace_period,
            # pre-ping: a pooled connection the server dropped is replaced instead of failing a trial
            engine_kwargs={"pool_pre_ping": True, "connect_args": {"connect_timeout": 10}},
            **{cb_keyword: callback})
    except sqlalchemy.exc.OperationalError as exc:
        raise StorageError(f"cannot connect to the PostgreSQL server of --storage {spec}: "
                           f"{_first_line(exc.orig or exc)}") from None
    except sqlalchemy.exc.SQLAlchemyError as exc:
        raise StorageError(f"--storage {spec}: {_first_line(exc)}") from None
    finally:
        lock.close()  # ends the session, which releases the advisory lock


def _find_spec(name: str):
    import importlib.util

    return importlib.util.find_spec(name)


def _open_journal(spec: StorageSpec, heartbeat_interval: int, grace_period: int | None, callback):
    path = Path(spec.target)
    if path.is_dir():
        raise StorageError(f"--storage {spec}: {path} is a directory; give the journal file's path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a"):
            pass
    except OSError as exc:
        raise StorageError(f"--storage {spec}: cannot open {path} ({exc.strerror})") from None
    from optuna.storages.journal import JournalFileBackend

    return HeartbeatJournalStorage(JournalFileBackend(str(path)), heartbeat_interval=heartbeat_interval,
                                   grace_period=grace_period, stale_trial_callback=callback)


def _journal_heartbeat_class():
    from optuna.exceptions import UpdateFinishedTrialError
    from optuna.storages import JournalStorage
    from optuna.storages._heartbeat import BaseHeartbeat
    from optuna.trial import TrialState

    class _HeartbeatJournalStorage(JournalStorage, BaseHeartbeat):
        """Optuna's journal storage with a heartbeat: ``HEARTBEAT_ATTR`` in the trial's system attrs."""

        def __init__(self, backend, *, heartbeat_interval: int, grace_period: int | None, stale_trial_callback):
            super().__init__(backend)
            self._tt_heartbeat_interval = heartbeat_interval
            self._tt_grace_period = grace_period if grace_period is not None else 2 * heartbeat_interval
            self._tt_stale_callback = stale_trial_callback

        def record_heartbeat(self, trial_id: int) -> None:
            try:
                self.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, time.time())
            except UpdateFinishedTrialError:
                pass  # another worker already failed this trial as stale; its retry has the work

        def _get_stale_trial_ids(self, study_id: int) -> list[int]:
            now = time.time()
            stale = []
            for t in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
                beat = t.system_attrs.get(HEARTBEAT_ATTR)
                if beat is None:
                    continue  # as RDBStorage: a trial without any heartbeat yet is never stale
                # A retried trial inherits its original's attrs; it is alive from its own start on.
                if t.datetime_start is not None:
                    beat = max(float(beat), t.datetime_start.timestamp())
                if now - beat > self._tt_grace_period:
                    stale.append(t._trial_id)
            return stale

        def get_heartbeat_interval(self) -> int | None:
            return self._tt_heartbeat_interval

        def get_heartbeat_stale_trial_callback(self):
            return self._tt_stale_callback

        def get_failed_trial_callback(self):  # Optuna < 4.9 calls this one
            return self._tt_stale_callback

    return _HeartbeatJournalStorage


def HeartbeatJournalStorage(backend, **kwargs):  # noqa: N802 - a class factory (optuna is imported lazily)
    """Optuna's ``JournalStorage`` with a heartbeat (Optuna's own has none); see the module docstring."""
    return _journal_heartbeat_class()(backend, **kwargs)


# ------------------------------------------------------------------ studies
def jsonable(obj: Any) -> Any:
    """``obj`` as it comes back from a storage's JSON (tuples become lists, keys strings)."""
    return json.loads(json.dumps(obj))


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, Mapping) and obj:
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: obj}


def settings_mismatch(stored: Mapping[str, Any], mine: Mapping[str, Any], ignore: tuple[str, ...] = ()) -> list[str]:
    """``KEY: study has A, this worker B`` for every setting (dotted key) that differs."""
    a, b = _flatten(jsonable(stored)), _flatten(jsonable(mine))
    keys = sorted(k for k in set(a) | set(b) if k.split(".")[0] not in ignore and a.get(k, "<unset>") !=
                  b.get(k, "<unset>"))
    return [f"{k}: study has {a.get(k, '<unset>')!r}, this worker {b.get(k, '<unset>')!r}" for k in keys]


def create_or_join(storage, study_name: str, settings: Mapping[str, Any], *, sampler=None,
                   direction: str = "minimize", on_create: Callable[[Any], None] | None = None,
                   ignore: tuple[str, ...] = (), wait_s: float = 60.0) -> tuple[Any, bool]:
    """Create study ``study_name`` with ``settings`` (a user attr) or join it; returns (study, created).

    Creation is race-free: ``create_study`` fails with ``DuplicatedStudyError`` for all but one of several
    workers starting at once. The creator runs ``on_create`` (enqueued trials) and *then* writes the
    settings, so a joiner that sees the settings also sees the queue. A joiner whose settings differ (other
    than the keys in ``ignore``) gets a :class:`StorageError` naming each difference.
    """
    import optuna

    if not isinstance(study_name, str) or not study_name.strip():
        raise StorageError(f"--study-name {study_name!r} must be a non-empty name")
    try:
        study = optuna.create_study(storage=storage, study_name=study_name, sampler=sampler, direction=direction,
                                    load_if_exists=False)
        created = True
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=study_name, storage=storage, sampler=sampler)
        created = False
    if created:
        if on_create is not None:
            on_create(study)
        study.set_user_attr(SETTINGS_ATTR, jsonable(dict(settings)))
        return study, True
    stored = wait_for_settings(study, wait_s)
    diff = settings_mismatch(stored, settings, ignore)
    if diff:
        raise StorageError(f"study {study_name!r} was created with other settings: " + "; ".join(diff) +
                           " (join it with the same settings, or choose another --study-name)")
    return study, False


def wait_for_settings(study, wait_s: float = 60.0) -> dict[str, Any]:
    """The study's settings attr, waiting up to ``wait_s`` for a creator that has not written it yet."""
    deadline = time.monotonic() + wait_s
    while True:
        attrs = study.user_attrs
        if SETTINGS_ATTR in attrs:
            return attrs[SETTINGS_ATTR]
        if time.monotonic() > deadline:
            raise StorageError(f"study {study.study_name!r} has no {SETTINGS_ATTR!r} attr after {wait_s:.0f} s: it "
                               "was not made by tt-tune/tt-oracle/tt-sweep, or its creator died while creating it "
                               "(delete it: optuna delete-study --storage URL --study-name NAME)")
        time.sleep(0.2)


def load_existing(storage, study_name: str):
    """An existing study (no sampler needed: for exports and summaries); StorageError if there is none."""
    import optuna

    try:
        return optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        names = [s.study_name for s in optuna.get_all_study_summaries(storage, include_best_trial=False)]
        raise StorageError(f"no study {study_name!r} in this storage; it has {sorted(names)}") from None


# ------------------------------------------------------------------ worker loop
@dataclass
class StudyCounts:
    """Trials of a study by state, at one moment."""

    complete: int
    running: int
    waiting: int
    failed: int
    pruned: int


def counts(study) -> StudyCounts:
    from optuna.trial import TrialState

    c = {s: 0 for s in TrialState}
    for t in study.get_trials(deepcopy=False):
        c[t.state] += 1
    return StudyCounts(c[TrialState.COMPLETE], c[TrialState.RUNNING], c[TrialState.WAITING], c[TrialState.FAIL],
                       c[TrialState.PRUNED])


@dataclass
class _TestHooks:
    """The test hooks' settings in this process (see the environment variables above)."""

    hang_file: str | None = None
    gate_file: str | None = None
    hang_after: int = 1
    trial_sleep: float = 0.0
    stop_after: int = 0
    admitted: int = 0

    def configure(self, local_index: int | None) -> None:
        self.hang_file = os.environ.get(HOOK_HANG_FILE) or None
        worker = os.environ.get(HOOK_HANG_WORKER)
        if self.hang_file and worker is not None and (local_index is None or str(local_index) != worker):
            self.hang_file = None
        self.gate_file = None if self.hang_file else os.environ.get(HOOK_GATE_FILE) or None
        self.hang_after = int(os.environ.get(HOOK_HANG_AFTER, "1"))
        self.trial_sleep = float(os.environ.get(HOOK_TRIAL_SLEEP, "0"))
        self.stop_after = int(os.environ.get(HOOK_STOP_AFTER, "0"))
        self.admitted = 0


_HOOKS = _TestHooks()


def mid_trial(trial) -> None:
    """Objectives call this once their parameters are drawn (the middle of a trial): the test hooks act here."""
    if _HOOKS.hang_file and _HOOKS.admitted > _HOOKS.hang_after:
        tmp = Path(_HOOKS.hang_file).with_suffix(".tmp")
        tmp.write_text(json.dumps({"pid": os.getpid(), "trial": trial.number}))
        os.replace(tmp, _HOOKS.hang_file)
        while True:  # until killed: a worker that dies in the middle of a trial
            time.sleep(60)
    while _HOOKS.gate_file and not os.path.exists(_HOOKS.gate_file):
        time.sleep(0.05)
    if _HOOKS.trial_sleep:
        time.sleep(_HOOKS.trial_sleep)


@dataclass
class WorkerReport:
    """What one worker process did in a study."""

    admitted: int = 0  # trials this worker ran the objective of
    completed: int = 0  # ... that ended COMPLETE
    surplus: int = 0  # trials pruned because the budget was full or a retry was waiting
    dropped: int = 0  # trials another worker failed as stale while this one still ran them
    stopped_by_hook: bool = False


def system_attrs(trial) -> dict[str, Any]:
    """A live trial's system attrs (Optuna 5's ``Trial`` no longer has them as a property)."""
    return trial.storage.get_trial_system_attrs(trial._trial_id)


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _fail_stale(study) -> None:
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def run_worker(study, objective: Callable[[Any], float], *, budget: int, poll_s: float = 0.5,
               enqueued_only: bool = False, local_index: int | None = None,
               on_trial: Callable[[Any, WorkerReport], None] | None = None) -> WorkerReport:
    """Run trials of ``study`` until it has ``budget`` COMPLETE trials (counted over all workers).

    ``enqueued_only``: the study's trials are all enqueued at creation (one per seed or scenario): this
    worker never samples new ones, and stops when none is waiting or running. ``local_index`` is the
    ``--study-workers`` index of this process (test hooks only). ``on_trial`` is called after each trial.
    """
    import optuna
    from optuna.trial import TrialState

    report = WorkerReport()
    live_states = (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
    _HOOKS.configure(local_index)
    me = worker_id()

    def surplus(trial, why: str):
        trial.set_user_attr("surplus", why)
        report.surplus += 1
        raise optuna.TrialPruned(why)

    def admit(trial) -> None:
        """Return when this trial may run; raise TrialPruned when it must not (see the module docstring)."""
        sa = system_attrs(trial)
        if enqueued_only and "fixed_params" not in sa and "failed_trial" not in sa:
            surplus(trial, "not an enqueued trial (every one is taken)")
        while True:
            trials = study.get_trials(deepcopy=False)
            if sum(t.state == TrialState.COMPLETE for t in trials) >= budget:
                surplus(trial, "the study's budget is complete")
            ahead = sum(t.number < trial.number and t.state in live_states for t in trials)
            if ahead < budget:
                return
            if any(t.state == TrialState.WAITING for t in trials):
                surplus(trial, "yields to a retried trial waiting for a worker")
            time.sleep(poll_s)
            _fail_stale(study)

    current: dict[str, Any] = {}

    def wrapped(trial) -> float:
        current["trial_id"] = trial._trial_id
        admit(trial)
        trial.set_user_attr("worker", me)
        report.admitted += 1
        _HOOKS.admitted = report.admitted
        value = objective(trial)
        current["finite"] = isinstance(value, (int, float)) and math.isfinite(value)
        return value

    while True:
        # Wait, without creating trials, while the budget is taken by live trials (some may still die).
        # (study.optimize looks for stale trials itself before each trial: here only after waiting.)
        waited = False
        while True:
            if waited:
                _fail_stale(study)
            waited = True
            c = counts(study)
            if c.complete >= budget:
                return report
            if c.waiting:
                break
            if enqueued_only:
                if not c.running:
                    warnings.warn(f"study {study.study_name!r}: only {c.complete} of {budget} trials completed and "
                                  f"none is left to run ({c.failed} failed for good)", stacklevel=2)
                    return report
            elif c.complete + c.running < budget:
                break
            time.sleep(poll_s)
        current.clear()
        try:
            study.optimize(wrapped, n_trials=1, catch=(), gc_after_trial=False, show_progress_bar=False)
        except (optuna.exceptions.UpdateFinishedTrialError, AssertionError) as exc:
            # This worker was too slow to beat: another one failed its trial as stale (and re-queued it).
            # Optuna's tell raises UpdateFinishedTrialError, which its own clean-up (Optuna 5) turns into
            # "AssertionError: Should not reach." when the objective itself had succeeded.
            tid = current.get("trial_id")
            if tid is None or study._storage.get_trial(tid).state != TrialState.FAIL or (
                    isinstance(exc, AssertionError) and "Should not reach" not in str(exc)):
                raise
            current.clear()
            report.dropped += 1
            warnings.warn("a trial of this worker was failed by another worker's heartbeat check; its result is "
                          "dropped (its retry counts instead): raise --grace-period", stacklevel=2)
        finished = bool(current.get("finite"))  # its objective returned a number and its tell went through
        report.completed += finished
        if on_trial is not None:
            on_trial(study, report)
        if _HOOKS.stop_after and finished and report.completed >= _HOOKS.stop_after:
            report.stopped_by_hook = True
            return report


# ------------------------------------------------------------------ local workers
def run_local_workers(module: str, argv: list[str], n: int, *, total: int, done: Callable[[], int], desc: str,
                      quiet: bool = False) -> list[int]:
    """``--study-workers N``: start ``n`` processes ``python -m module ARGV --study-workers 1 --worker-index I
    --no-export --quiet`` on one study, show the study's progress (``done()`` of ``total``) until they all
    end, and say which ended badly. Returns their exit codes. A worker that dies leaves its trial to the
    others (heartbeat, retry); the parent then exports or summarises."""
    import subprocess
    import sys

    from tqdm import tqdm

    procs = [subprocess.Popen([sys.executable, "-m", module, *argv, "--study-workers", "1", "--worker-index", str(i),
                               "--no-export", "--quiet"]) for i in range(n)]
    bar = tqdm(total=total, desc=f"{desc} x{n}", unit="trial", disable=quiet, dynamic_ncols=True,
               mininterval=0.5 if sys.stderr.isatty() else 10.0)
    try:
        while any(p.poll() is None for p in procs):
            bar.n = min(done(), total)
            bar.refresh()
            time.sleep(1.0)
    except KeyboardInterrupt:  # the terminal sent SIGINT to the workers too: let them end their trials
        for p in procs:
            p.wait()
        raise
    finally:
        bar.n = min(done(), total)
        bar.close()
    prog = module.rsplit(".", 1)[-1]
    for i, p in enumerate(procs):
        if p.returncode:
            how = f"was killed by signal {-p.returncode}" if p.returncode < 0 else f"exited with status {p.returncode}"
            print(f"tt-{prog}: study worker {i} {how}", file=sys.stderr)
    return [p.returncode for p in procs]
