"""A throw-away PostgreSQL server for the tests and scripts/bench_scaleout.py (no mock: the real server).

``TempPostgres().start()`` runs ``initdb`` in a temporary data directory and ``pg_ctl start`` on 127.0.0.1 with a
free port (its unix socket in the data directory), creates a database and returns its URL; ``stop()`` stops the
server and deletes the directory. PostgreSQL refuses to run as root, so under root (CI) the server runs as a
dedicated user (:data:`PG_USER`, created with ``useradd`` if missing) through ``runuser``. The binaries are the
Debian package's (``/usr/lib/postgresql/VERSION/bin``; ``make test`` installs it), else those on PATH.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

PG_USER = "ttpg"  # the OS user the server runs as under root
DB_USER = "tt"  # the database superuser initdb creates (trust auth on loopback: a test server only)
DB_NAME = "tt_test"


class PostgresUnavailable(RuntimeError):
    """PostgreSQL is not installed or did not start; the message says why."""


def pg_bindir() -> Path:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(Path(p).parts[-3]))
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    if initdb:
        return Path(initdb).resolve().parent
    raise PostgresUnavailable("PostgreSQL is not installed (no /usr/lib/postgresql/*/bin/initdb, no initdb on PATH): "
                              "apt-get install postgresql (make test does it when run as root)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class TempPostgres:
    """One server in a temporary data directory; use :meth:`start` / :meth:`stop` (or ``with``)."""

    def __init__(self) -> None:
        self.bindir = pg_bindir()
        self.port = free_port()
        self.root = Path(tempfile.mkdtemp(prefix="tt-pg-"))
        self.datadir = self.root / "data"
        self.as_root = os.geteuid() == 0
        self.url = f"postgresql://{DB_USER}@127.0.0.1:{self.port}/{DB_NAME}"
        self.started = False

    def _run(self, *cmd: str, timeout: float = 120) -> subprocess.CompletedProcess:
        full = [str(self.bindir / cmd[0]), *cmd[1:]]
        if self.as_root:
            full = ["runuser", "-u", PG_USER, "--", *full]
        res = subprocess.run(full, capture_output=True, text=True, timeout=timeout, cwd=self.root)
        if res.returncode != 0:
            raise PostgresUnavailable(f"{' '.join(cmd[:2])} failed ({res.returncode}): "
                                      f"{(res.stderr or res.stdout).strip()[-800:]}")
        return res

    def _ensure_user(self) -> None:
        try:
            pwd.getpwnam(PG_USER)
        except KeyError:
            res = subprocess.run(["useradd", "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", PG_USER],
                                 capture_output=True, text=True)
            # Another test process (pytest-xdist's other worker) may be creating it at the same moment: useradd
            # then says it exists (9) or that the user database is locked (10); what counts is that it exists.
            for _ in range(20):
                try:
                    pwd.getpwnam(PG_USER)
                    break
                except KeyError:
                    time.sleep(0.25)
            else:
                raise PostgresUnavailable(f"useradd {PG_USER} failed ({res.returncode}): {res.stderr.strip()}")
        os.chown(self.root, pwd.getpwnam(PG_USER).pw_uid, pwd.getpwnam(PG_USER).pw_gid)

    def start(self) -> str:
        if self.as_root:
            self._ensure_user()
        self._run("initdb", "-D", str(self.datadir), "-U", DB_USER, "--auth=trust", "-E", "UTF8", "--no-locale")
        opts = f"-c listen_addresses=127.0.0.1 -p {self.port} -k {self.datadir} -c fsync=off -c max_connections=100"
        self._run("pg_ctl", "-D", str(self.datadir), "-l", str(self.root / "server.log"), "-o", opts, "-w", "-t", "60",
                  "start")
        self.started = True
        self._run("createdb", "-h", "127.0.0.1", "-p", str(self.port), "-U", DB_USER, DB_NAME)
        return self.url

    def log_tail(self, n: int = 2000) -> str:
        try:
            return (self.root / "server.log").read_text()[-n:]
        except OSError:
            return ""

    def stop(self) -> None:
        try:
            if self.started:
                self._run("pg_ctl", "-D", str(self.datadir), "-m", "fast", "-w", "stop")
                self.started = False
        finally:
            shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self) -> str:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
