"""How the threads of a vector env's batched step share out its envs, without the GIL.

A vector env (``tt_envs.vector``) steps its envs in one compiled call, ``batch_step`` (``engine/template.py``),
that the calling thread and ``helpers`` helper threads run at once. They share one ``int64`` control
array ``ctl`` (:func:`control_array`; each slot on its own 64-byte cache line):

* ``COUNTER``: how many envs have been claimed, from the front and from the back. Each thread takes
  envs one by one (:func:`claim`, an atomic fetch-add) until none is left, so a thread that got its
  core late simply does fewer.
* ``BUSY``: how many threads are between :func:`enter` and :func:`leave` (claiming or stepping). The caller
  is done when it has claimed past the end and ``BUSY`` is back to 0 (:func:`wait_idle`): every env
  claimed has been stepped, or has raised in the thread that claimed it.
* ``GEN``: the call's number. The caller bumps it (:func:`publish`) after writing the call's inputs; a
  helper that sees it move claims envs (:func:`wait_for_work`).
* ``STOP``: set once by :func:`stop`; helpers return.
* ``SLEEP + h``: helper ``h`` found no new call for ``spin_ns`` and went to block on its lock in Python.

Why helpers poll first: between two steps the caller spends tens of microseconds in Python, and a
helper blocked on a lock then needs a futex wake-up and the GIL (the caller holds it until it enters the
compiled step) before it can claim an env. On this project's 2-core VMs that cost 10-30 us per step and
sometimes far more (a halted vCPU wakes slowly), against 300-700 us of work for 8 envs. A helper that
polls ``GEN`` (yielding its core to any other runnable thread between polls) starts within a
microsecond. After ``spin_ns`` without a call it sleeps, so an idle vector env costs no CPU.

``stop`` and a helper going to sleep use the store-then-load (Dekker) order on ``STOP`` and its ``SLEEP``
slot, both sequentially consistent, so that at least one side sees the other: a stopped team never
leaves a helper blocked forever.

Each primitive has a plain-Python twin (not atomic) so that the step template also runs as Python
(the reference loop never batches); compiled code gets the atomic version through ``@overload``.
"""

from __future__ import annotations

import ctypes
import os
import time
from typing import Any

import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from tt_envs.engine.mjc import call_void
from tt_envs.jit import njit

__all__ = ["ASLEEP", "BUSY", "COUNTER", "GEN", "SLEEP", "STOP", "STOPPED", "abort", "claim", "control_array",
           "enter", "helper_failed", "leave", "os_functions", "publish", "sleep_slot", "stop", "wait_for_work",
           "wait_idle"]

#: int64 slots per cache line: each control slot gets a line of its own.
_LINE = 8
COUNTER, BUSY, GEN, STOP, SLEEP = (i * _LINE for i in range(5))
#: ``COUNTER``'s halves: claims from the front (low 32 bits) and from the back.
_BACK, _FRONT_MASK = 1 << 32, (1 << 32) - 1
#: :func:`wait_for_work`'s answers besides a call number (which is >= 0).
STOPPED, ASLEEP = -1, -2


def control_array(helpers: int) -> np.ndarray:
    """A fresh control array for a team of ``helpers`` helper threads, all asleep."""
    ctl = np.zeros(SLEEP + _LINE * max(helpers, 1), dtype=np.int64)
    ctl[COUNTER] = 1 << 30  # nothing to claim before the first call
    for h in range(helpers):
        ctl[SLEEP + _LINE * h] = 1
    return ctl


def os_functions() -> np.ndarray:
    """``[sched_yield, clock_gettime, CLOCK_MONOTONIC]`` of this process (addresses, then the clock's id);
    zeros where the C library has none (then helpers never poll, and waits spin without yielding)."""
    fns = np.zeros(3, dtype=np.int64)
    if os.name != "posix":
        return fns
    libc = ctypes.CDLL(None)
    try:
        fns[0] = ctypes.cast(libc.sched_yield, ctypes.c_void_p).value
        fns[1] = ctypes.cast(libc.clock_gettime, ctypes.c_void_p).value
        fns[2] = time.CLOCK_MONOTONIC
    except AttributeError:
        fns[:] = 0
    return fns


# ------------------------------------------------------------ atomics (compiled) and their Python twins
def _slot_pointer(context: Any, builder: Any, ty: Any, array: Any, index: Any) -> Any:
    arr = context.make_array(ty)(context, builder, array)
    return cgutils.get_item_pointer(context, builder, ty, arr, [index])


@intrinsic
def _load(typingctx: Any, ctl: Any, index: Any) -> Any:
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.load_atomic(_slot_pointer(context, builder, sig.args[0], *args), "seq_cst", 8)

    return types.int64(ctl, index), codegen


@intrinsic
def _store(typingctx: Any, ctl: Any, index: Any, value: Any) -> Any:
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        ptr = _slot_pointer(context, builder, sig.args[0], args[0], args[1])
        builder.store_atomic(context.cast(builder, args[2], sig.args[2], types.int64), ptr, "seq_cst", 8)
        return context.get_dummy_value()

    return types.void(ctl, index, value), codegen


@intrinsic
def _rmw(typingctx: Any, op: Any, ctl: Any, index: Any, value: Any) -> Any:
    if not isinstance(op, types.StringLiteral):
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        ptr = _slot_pointer(context, builder, sig.args[1], args[1], args[2])
        value = context.cast(builder, args[3], sig.args[3], types.int64)
        return builder.atomic_rmw(op.literal_value, ptr, value, "seq_cst")

    return types.int64(op, ctl, index, value), codegen


def load(ctl: np.ndarray, index: int) -> int:
    """``ctl[index]`` (an atomic load in compiled code)."""
    return int(ctl[index])


def store(ctl: np.ndarray, index: int, value: int) -> None:
    """``ctl[index] = value`` (an atomic store in compiled code)."""
    ctl[index] = value


def fetch_add(ctl: np.ndarray, index: int, value: int) -> int:
    """``ctl[index] += value``, returning the old value (atomic in compiled code)."""
    old = int(ctl[index])
    ctl[index] = old + value
    return old


def exchange(ctl: np.ndarray, index: int, value: int) -> int:
    """``ctl[index] = value``, returning the old value (atomic in compiled code)."""
    old = int(ctl[index])
    ctl[index] = value
    return old


@overload(load)
def _load_overload(ctl, index):  # noqa: ANN001, ANN202 (numba matches these names against the impl)
    return lambda ctl, index: _load(ctl, index)


@overload(store)
def _store_overload(ctl, index, value):  # noqa: ANN001, ANN202
    return lambda ctl, index, value: _store(ctl, index, value)


@overload(fetch_add)
def _fetch_add_overload(ctl, index, value):  # noqa: ANN001, ANN202
    return lambda ctl, index, value: _rmw("add", ctl, index, value)


@overload(exchange)
def _exchange_overload(ctl, index, value):  # noqa: ANN001, ANN202
    return lambda ctl, index, value: _rmw("xchg", ctl, index, value)


def _call_int_ptr(fn: int, clock_id: int, ts: np.ndarray) -> None:
    """Plain Python: nothing (only compiled waits read the clock)."""


@overload(_call_int_ptr)
def _call_int_ptr_overload(fn, clock_id, ts):  # noqa: ANN001, ANN202
    # clock_gettime(clockid_t, struct timespec *): an int and a pointer; its int result is ignored.
    return lambda fn, clock_id, ts: call_void(fn, (np.int32(clock_id), ts.ctypes.data))


# ------------------------------------------------------------------------------- the protocol
@njit(inline="always")
def _pause(fns: np.ndarray) -> None:
    """Give the core to another runnable thread, if any (``sched_yield``), between two polls."""
    if fns[0] != 0:
        call_void(fns[0], ())


@njit(inline="always")
def _now_ns(fns: np.ndarray, ts: np.ndarray) -> int:
    _call_int_ptr(fns[1], fns[2], ts)
    return ts[0] * 1_000_000_000 + ts[1]


@njit(inline="always")
def publish(ctl: np.ndarray) -> None:
    """Open a call: its inputs are written; envs 0, 1, ... can be claimed; polling helpers start."""
    store(ctl, COUNTER, 0)
    fetch_add(ctl, GEN, 1)


@njit(inline="always")
def enter(ctl: np.ndarray) -> None:
    fetch_add(ctl, BUSY, 1)


@njit(inline="always")
def claim(ctl: np.ndarray, n: int, helper: int) -> int:
    """The next env of ``n`` for this thread to step, or -1 when none is left.

    The caller takes envs from the front (0, 1, ...) and the helpers from the back (n - 1, ...), so that
    with two threads an env is stepped on the same core from one call to the next and finds its data
    in that core's cache. ``COUNTER`` packs both counts (front in the low 32 bits, back above), so one
    atomic add both claims and sees every claim before it: an env is free while front + back < n."""
    old = fetch_add(ctl, COUNTER, 1 if helper < 0 else _BACK)
    front, back = old & _FRONT_MASK, old >> 32
    if front + back >= n:
        return -1
    return front if helper < 0 else n - 1 - back


@njit(inline="always")
def leave(ctl: np.ndarray) -> None:
    fetch_add(ctl, BUSY, -1)


@njit(inline="always")
def wait_idle(ctl: np.ndarray, fns: np.ndarray) -> None:
    """The caller, past the end of the envs: wait until no helper is still stepping one."""
    while load(ctl, BUSY) != 0:
        _pause(fns)


@njit(inline="always")
def wait_for_work(ctl: np.ndarray, helper: int, seen: int, spin_ns: int, fns: np.ndarray) -> int:
    """Helper ``helper``, whose last call was ``seen``: the next call's number once it is published,
    ``STOPPED`` once the team stops, or ``ASLEEP`` after ``spin_ns`` without either (its SLEEP slot set)."""
    ts = np.zeros(2, dtype=np.int64)
    deadline = _now_ns(fns, ts) + spin_ns if spin_ns > 0 and fns[1] != 0 else 0
    while True:
        gen = load(ctl, GEN)
        if gen != seen:
            return gen
        if load(ctl, STOP) != 0:
            return STOPPED
        if deadline == 0 or _now_ns(fns, ts) >= deadline:
            store(ctl, SLEEP + _LINE * helper, 1)
            # Dekker with stop(): it stores STOP, then loads this slot; one of the two sees the other.
            return STOPPED if load(ctl, STOP) != 0 else ASLEEP
        _pause(fns)


@njit(cache=True, nogil=True)
def abort(ctl: np.ndarray, fns: np.ndarray) -> None:
    """The caller's compiled step raised inside its claim loop: stop further claims, leave, and wait
    for the helpers to finish the envs they hold (so nothing steps once the exception is raised)."""
    fetch_add(ctl, COUNTER, 1 << 30)  # front + back >= any env count
    leave(ctl)
    wait_idle(ctl, fns)


@njit(cache=True)
def helper_failed(ctl: np.ndarray) -> int:
    """A helper's compiled step raised inside its claim loop: it leaves (what its return would have
    done); returns the current call's number, the helper's ``seen`` from now on."""
    leave(ctl)
    return load(ctl, GEN)


@njit(cache=True)
def stop(ctl: np.ndarray, asleep: np.ndarray) -> None:
    """Stop the team: polling helpers return; ``asleep[h]`` says helper ``h`` is blocked on its lock, and
    the caller must wake it (its slot is cleared here, so each is woken once)."""
    store(ctl, STOP, 1)
    for h in range(asleep.size):
        asleep[h] = exchange(ctl, SLEEP + _LINE * h, 0) != 0


def sleep_slot(helper: int) -> int:
    """Index of helper ``helper``'s SLEEP slot in the control array."""
    return SLEEP + _LINE * helper

