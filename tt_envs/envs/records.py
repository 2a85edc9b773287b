"""Named records: the state the compiled step reads and writes, in bundles each owner builds.

Every record is a named tuple of numpy arrays and scalars (numba types it as a ``NamedTuple`` and
reads fields by name, so no positional tuple crosses the Python/compiled boundary). The arrays are
the owners' own buffers: a compiled write is seen by Python and the other way round.

The records of one env are carried into the compiled step inside one :class:`StepRecord` (a numba
``StructRef``). Passing a struct costs one pointer unbox per call, where passing the same arrays as
arguments costs about 0.2 µs of type checking and unboxing each: with ~80 arrays that alone is most
of a 20-physics-step agent step's budget.

Buffers with a per-env value are made by :class:`Batch` with a leading batch axis; a single env is
a batch of one and holds row 0 (a view). A vector env (many envs in one compiled call) allocates
``n`` rows and hands row ``b`` to env ``b``, so its batched observations, rewards and flags are the
arrays themselves, with no stacking.
"""

from __future__ import annotations

import threading
from collections import namedtuple
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numba import types
from numba.experimental import structref

_CLASSES: dict[tuple[str, tuple[str, ...]], type] = {}


def record(name: str, **fields: Any) -> tuple:
    """A named tuple ``name(**fields)``; one class per (name, field names), so that numba compiles
    each layout once per process however many envs build it."""
    key = (name, tuple(fields))
    cls = _CLASSES.get(key)
    if cls is None:
        cls = _CLASSES[key] = namedtuple(name, key[1])
    return cls(**fields)


class Batch:
    """Allocates per-env buffers with a leading batch axis of ``size`` rows.

    ``zeros(name, shape)`` returns env ``index``'s row of the ``(size, *shape)`` array ``arrays[name]``
    (made on first use; its rows are C-contiguous and do not share cache lines); ``row(index)`` the
    allocator of another env of the batch. A single env is ``Batch(1, 0)``.
    """

    def __init__(self, size: int = 1, index: int = 0):
        if not (isinstance(size, int) and size >= 1 and 0 <= index < size):
            raise ValueError(f"Batch(size={size!r}, index={index!r}) needs size >= 1 and 0 <= index < size")
        self.size, self.index = size, index
        self.arrays: dict[str, np.ndarray] = {}

    def row(self, index: int) -> Batch:
        """The allocator of env ``index`` in the same batch (its buffers are rows of the same arrays)."""
        other = Batch(self.size, index)
        other.arrays = self.arrays
        return other

    def zeros(self, name: str, shape: tuple[int, ...] | int, dtype: Any = np.float64) -> np.ndarray:
        """This env's row of a new (or the batch's shared) ``(size, *shape)`` buffer ``name``."""
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        full = self.arrays.get(name)
        if full is None:
            full = self.arrays[name] = _padded_zeros(self.size, shape, dtype)
        elif full.shape[1:] != shape or full.dtype != np.dtype(dtype):
            raise ValueError(f"batch buffer {name!r} is {full.shape[1:]} {full.dtype}, asked for {shape} {dtype}")
        return full[self.index]


_SLOT = threading.local()


#: Rows of a batch of several envs start ROW_ALIGN bytes apart (at least): threads stepping
#: neighbouring envs then never write the same cache line (two 64-byte lines, as Intel's adjacent-line
#: prefetch pairs them). Without it, 2 threads on 8 envs ran slower than 1: every physics step writes
#: the small per-env state rows (st.x, out.k, ...), 48 bytes each.
ROW_ALIGN = 128


def _padded_zeros(size: int, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
    """A zero ``(size, *shape)`` array whose rows are C-contiguous and start ROW_ALIGN bytes apart
    (a view of a wider buffer; a batch of one is a plain array)."""
    dtype = np.dtype(dtype)
    count = int(np.prod(shape, dtype=np.int64))
    if size == 1 or count == 0:
        return np.zeros((size, *shape), dtype=dtype)
    per_line = max(1, ROW_ALIGN // dtype.itemsize)
    padded = -(-count // per_line) * per_line
    flat = np.zeros((size, padded), dtype=dtype)
    return flat[:, :count].reshape(size, *shape)  # splits the contiguous axis only: a view, no copy


@contextmanager
def batch_slot(batch: Batch) -> Iterator[None]:
    """Inside this block, the next env constructed (and only that one) allocates its buffers as
    ``batch`` (a row of a vector env's batch; :func:`take_batch_slot`).

    How a vector env (``tt_envs.vector``) reaches the base class without a user keyword: the robots'
    constructors take only user keywords and do not forward a batch. Thread-local, so envs built
    at the same time in other threads are not affected.
    """
    previous = getattr(_SLOT, "batch", None)
    _SLOT.batch = batch
    try:
        yield
    finally:
        _SLOT.batch = previous


def take_batch_slot() -> Batch | None:
    """The batch of the innermost :func:`batch_slot` block, once (then None), or None outside one."""
    batch = getattr(_SLOT, "batch", None)
    _SLOT.batch = None
    return batch


@structref.register
class StepRecordType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class StepRecord(structref.StructRefProxy):
    """Everything one env's compiled step touches, by owner:

    ``mj`` (MuJoCo pointers and views, the base env), ``robot`` (the robot's sensing state, its
    module), ``task`` (trajectory, surface, contact, disturbance, selection), ``law`` (the control
    law's gains and state, :meth:`tt_envs.control.laws._Law.record`), ``act`` (what the action
    drives), ``sensor`` (force-sensor noise and bias), ``state`` (the task-space state of this physics
    step), ``log`` (per-physics-step episode log), ``cfg`` (episode constants, rewards, limits),
    ``out`` (what one agent step returns: observation, reward terms, flags, counters) and ``adapt``
    (the adapt observation block's filters, ``envs/adapt.py``).
    """


STEP_FIELDS = ("mj", "robot", "task", "law", "act", "sensor", "state", "log", "cfg", "out", "adapt")
structref.define_proxy(StepRecord, StepRecordType, list(STEP_FIELDS))
