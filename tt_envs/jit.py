"""numba's ``njit`` with a cache that is never trusted stale or damaged, and where compiled code lives.

numba's own disk cache (``cache=True``) checks only the timestamp of the file that defines a function:
a kernel whose callee in another module changed would load stale machine code, and a truncated or
foreign cache file raises in the middle of ``env.step``. ``tt_envs.jit.njit`` is numba's decorator with
one change where ``cache=True``: the cache's index key also holds a digest of every source file of
the package (:func:`source_digest`), so any edit anywhere rebuilds every kernel once, and a cache file
that cannot be read is dropped and rebuilt, with a warning.

Where the files go (:func:`cache_root`): numba's ``NUMBA_CACHE_DIR`` when set; otherwise next to the
sources (``__pycache__``, numba's default) when the package folder is writable; otherwise a user cache
folder (``$XDG_CACHE_HOME/tt-envs``, ``~/.cache/tt-envs``), as for a wheel in a read-only
site-packages. The compiled steps (``engine/build.py``) are generated modules written there too.

Processes that start together on a cold cache (pool workers, ``SubprocVecEnv``'s, pytest-xdist's) compile
each function once between them, not once each: a process that misses the cache takes the function's
lock file (``flock``, beside its index) before compiling, and one that finds it taken waits for it, then
loads what the other wrote (:data:`COMPILE_WAIT_S` at most, then it compiles itself).
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numba
from numba.core.caching import FunctionCache, NullCache
from numba.core.dispatcher import Dispatcher

__all__ = ["as_python", "cache_root", "file_digest", "interpreted", "njit", "source_digest"]

_PACKAGE = Path(__file__).resolve().parent

#: Longest a process waits for another that is compiling the same function (s): a compile takes up to
#: about 20 s here; one that takes longer, or died holding the lock, is not waited for.
COMPILE_WAIT_S = 180.0

try:
    import fcntl
except ImportError:  # Windows: no flock; every process compiles what it misses, as numba does
    fcntl = None


def file_digest(paths: Iterable[Path]) -> str:
    """sha256 over the files' relative names and bytes (sorted, so the order of ``paths`` does not matter)."""
    h = hashlib.sha256()
    for path in sorted(Path(p) for p in paths):
        h.update(path.name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def package_root() -> Path:
    """The tt_envs package's folder (resolved): what ``source_digest`` covers."""
    return _PACKAGE


@functools.cache
def source_digest() -> str:
    """A digest of every ``.py`` file of the tt_envs package (about 1 ms): part of each cache key."""
    # Not __pycache__: the generated step modules live there (cache_root), and would change the digest.
    files = [p for p in _PACKAGE.rglob("*.py") if "__pycache__" not in p.relative_to(_PACKAGE).parts]
    if not files:  # sources stripped (byte-code only): the version is all there is to key on
        from tt_envs import __version__

        return hashlib.sha256(__version__.encode()).hexdigest()
    return file_digest(files)


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            return True
    except OSError:
        return False


def _user_cache_folder() -> Path:
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "tt-envs"
    if os.name == "nt":
        return Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local")) / "tt-envs" / "Cache"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tt-envs"


def cache_root() -> Path:
    """The folder for tt-envs' generated modules: ``$NUMBA_CACHE_DIR/tt-envs`` when numba's variable is set,
    else the package's ``__pycache__/tt-envs`` when writable, else the user cache folder. Read each call
    (tests point ``NUMBA_CACHE_DIR`` elsewhere); numba places its own cache files by the same rule."""
    user_dir = numba.config.CACHE_DIR or os.environ.get("NUMBA_CACHE_DIR", "")
    if user_dir:
        return Path(user_dir) / "tt-envs"
    in_tree = _PACKAGE / "__pycache__" / "tt-envs"
    return in_tree if _writable(in_tree) else _user_cache_folder()


def _lock(path: str, wait_s: float) -> int | None:
    """An exclusive ``flock`` on ``path`` (its descriptor), waiting at most ``wait_s``; None if not had."""
    if fcntl is None:
        return None
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        return None  # a read-only cache folder: nothing will be written there to wait for
    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return fd
        except BlockingIOError:
            if time.monotonic() >= deadline:
                os.close(fd)
                return None
            time.sleep(0.05)
        except OSError:
            os.close(fd)
            return None


class CheckedCache(FunctionCache):
    """numba's function cache, keyed also on :func:`source_digest`, rebuilding unreadable files, and one
    compile at a time per function across processes (the module's docstring)."""

    _lock_fd: int | None = None

    def _index_key(self, sig: Any, codegen: Any) -> tuple:
        return (*super()._index_key(sig, codegen), source_digest())

    def _load_checked(self, sig: Any, target_context: Any) -> Any:
        try:
            return super().load_overload(sig, target_context)
        except Exception as exc:  # a truncated, foreign or corrupt file: never trusted, rebuilt
            warnings.warn(f"tt-envs: unreadable numba cache for {self._name} in {self.cache_path} "
                          f"({type(exc).__name__}: {exc}); compiling it again", RuntimeWarning, stacklevel=3)
            try:
                self.flush()  # an empty index: the rebuilt code is written under fresh names
            except OSError:
                self.disable()
            return None

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        cres = self._load_checked(sig, target_context)
        if cres is not None or self._lock_fd is not None:
            return cres
        # A miss: take the function's lock before compiling. Whoever held it was compiling this function;
        # once it is ours, what that process saved is in the cache.
        self._lock_fd = _lock(self._cache_file._index_path + ".lock", COMPILE_WAIT_S)
        if self._lock_fd is None:
            return None
        cres = self._load_checked(sig, target_context)
        if cres is not None:
            self._unlock()
        return cres  # None: we compile, holding the lock until save_overload (or this process's end)

    def save_overload(self, sig: Any, data: Any) -> None:
        try:
            super().save_overload(sig, data)
        finally:
            self._unlock()

    def _unlock(self) -> None:
        fd, self._lock_fd = self._lock_fd, None
        if fd is not None:
            os.close(fd)  # closing the descriptor releases the flock


def njit(fn: Callable | None = None, **options: Any) -> Any:
    """``numba.njit`` (keyword options only); with ``cache=True`` the cache is a :class:`CheckedCache`."""
    cache = bool(options.pop("cache", False))

    def wrap(f: Callable) -> Any:
        dispatcher = numba.njit(**options)(f)
        if cache and isinstance(dispatcher, Dispatcher):  # NUMBA_DISABLE_JIT returns f itself
            dispatcher._cache = CheckedCache(dispatcher.py_func)
        return dispatcher

    return wrap if fn is None else wrap(fn)


def interpreted(fn: Callable | None = None, **options: Any) -> Any:
    """``njit``'s stand-in that leaves the function as plain Python (the reference loop's step module)."""
    return (lambda f: f) if fn is None else fn


def as_python(value: Any) -> Any:
    """What plain Python should call for ``value``: the Python function of a numba function without a
    disk cache (one that is only ever inlined: calling it compiled would compile it in this process),
    else ``value`` itself (compiled and cached, or not numba's)."""
    if isinstance(value, Dispatcher) and isinstance(value._cache, NullCache):
        return value.py_func
    return value
