"""Named records: the state the compiled step reads and writes, in bundles each owner builds.

Every record is a named tuple of numpy arrays and scalars (numba types it as a ``NamedTuple`` and
reads fields by name, so no positional tuple crosses the Python/compiled boundary). The classes are
defined at module level (here, and each robot's in its module): numba's disk cache pickles a type by
its class's import path, so a class made at run time would make the step uncachable. The arrays are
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
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, NamedTuple

import numpy as np
from numba import types
from numba.experimental import structref

from tt_envs.engine.mjc import MjFunctions
from tt_envs.jit import njit
from tt_envs.validation import is_integer

Array = np.ndarray


class MjState(NamedTuple):
    """MuJoCo's side (the base env): ``mjModel``/``mjData`` pointers, the C functions' addresses
    (``engine/mjc.py``) and views onto ``mjData``'s arrays."""

    m: int
    d: int
    fn: MjFunctions
    qpos: Array
    qvel: Array
    ctrl: Array
    qfrc_applied: Array
    xipos: Array
    warnings: Array
    ctrl_lo: Array
    ctrl_hi: Array
    tool_body: int
    dist_body: int


class TaskState(NamedTuple):
    """The task (scenario): trajectory, surface, contact, disturbance, selection and the families' tables."""

    traj_kind: int
    traj_params: Array
    traj_base: Array
    traj_axis: int
    delta: Array
    force_mask: Array
    F_d: Array
    surf_kind: int
    surf_params: Array
    contact_params: Array
    dist_params: Array
    command: Array
    terrain: Array
    terrain_geom: Array
    series: Array
    family_on: Array
    contact_now: Array
    force_dir: Array
    dist_dir: Array


class ActionState(NamedTuple):
    """What the action drives (``compiled.apply_action``)."""

    mode: int
    law_on: bool
    gravity_compensation: bool
    a: Array
    log10: Array
    gain_index: Array
    nominal: Array
    decades: float
    rate_step: float
    scale: Array
    tau_offset: Array
    #: The impedance modes (``tt_envs.control.impedance``): which form (``IMPEDANCE_*``), the target pose,
    #: its error ``X^t - X^a`` (observed), per-axis ``kp``, ``kd`` and the centre ``kp0``, the damping
    #: ratio, the task inertia (the parallel form's), ``M^-1 J^T`` (the serial form's, n x nv) and scratch.
    impedance_kind: int
    target: Array
    target_err: Array
    kp: Array
    kd: Array
    kp0: Array
    damping_ratio: float
    inertia: Array
    MinvJT: Array
    w: Array
    imp_work: Array


class TaskStep(NamedTuple):
    """The task-space state of one physics step (the robot's hooks fill the first six)."""

    x: Array
    v: Array
    J: Array
    g: Array
    tool_pos: Array
    tool_vel: Array
    x_d: Array
    v_d: Array
    X_e: Array
    V_e: Array
    F: Array
    F_e: Array
    F_meas: Array
    F_e_meas: Array
    normal: Array
    v_t: Array
    f_world: Array
    f_on_tool: Array
    f_dist: Array
    zero3: Array
    tau: Array


class StepConfig(NamedTuple):
    """Episode constants: timing, reward weights and scales, limits and charges."""

    dt: float
    n_physics: int
    frame_skip: int
    episode_length: float
    position_weight: float
    force_weight: float
    position_scale: float
    force_scale: float
    divergence_penalty: float
    force_limit: float
    safety_penalty: float
    termination_cost_rate: float
    max_joint_speed: float
    max_pose_error: float


class StepOutput(NamedTuple):
    """What one agent step returns (one-element arrays, so compiled writes are seen), and the episode's totals."""

    obs: Array
    k: Array
    t: Array
    reward: Array
    reward_position: Array
    reward_force: Array
    penalty: Array
    remaining_cost: Array
    total_remaining: Array
    max_normal_force: Array
    contact_fraction: Array
    in_contact: Array
    diverged: Array
    force_exceeded: Array
    ended: Array
    total_position: Array
    total_force: Array
    total_penalty: Array
    stop_step: Array
    stop_time: Array
    x: Array
    x_des: Array
    f: Array
    f_des: Array


#: StepOutput's float64 fields, in the order they lie in one row (``out.float``), and their widths
#: (``"n"``: the task size). ``obs`` (float32) and ``k`` (int64) have buffers of their own.
OUT_FLOATS: tuple[tuple[str, int | str], ...] = (
    ("reward", 1), ("t", 1), ("reward_position", 1), ("reward_force", 1), ("penalty", 1), ("remaining_cost", 1),
    ("total_remaining", 1), ("max_normal_force", 1), ("contact_fraction", 1), ("total_position", 1),
    ("total_force", 1), ("total_penalty", 1), ("stop_step", 1), ("stop_time", 1), ("x", "n"), ("x_des", "n"),
    ("f", "n"), ("f_des", "n"),
)
#: StepOutput's bool fields, in the order they lie in one row (``out.flags``).
OUT_FLAGS: tuple[str, ...] = ("in_contact", "diverged", "force_exceeded", "ended")


def out_float_slices(n_task: int) -> dict[str, tuple[int, int]]:
    """Where each float field of StepOutput lies in the ``out.float`` row: ``{name: (start, stop)}``."""
    slices, at = {}, 0
    for name, width in OUT_FLOATS:
        w = n_task if width == "n" else int(width)
        slices[name] = (at, at + w)
        at += w
    return slices


def out_float_width(n_task: int) -> int:
    """Length of the ``out.float`` row."""
    return max(hi for _, hi in out_float_slices(n_task).values())


class SensorState(NamedTuple):
    """The force sensor's noise (per physics step) and bias."""

    noise: Array
    bias: Array


class EpisodeLog(NamedTuple):
    """Per-physics-step episode log (rows are physics steps)."""

    t: Array
    x: Array
    x_des: Array
    f: Array
    f_des: Array
    X_e: Array
    F_e: Array
    tau: Array
    normal_force: Array
    depth: Array


class AdaptState(NamedTuple):
    """The adapt observation block's filters (``envs/adapt.py``)."""

    on: bool
    size: int
    state: Array
    hist: Array
    coef: Array
    normal0: Array


class Batch:
    """Allocates per-env buffers with a leading batch axis of ``size`` rows.

    ``zeros(name, shape)`` returns env ``index``'s row of the ``(size, *shape)`` array ``arrays[name]``
    (made on first use; its rows are C-contiguous and do not share cache lines); ``row(index)`` the
    allocator of another env of the batch. A single env is ``Batch(1, 0)``.
    """

    def __init__(self, size: int = 1, index: int = 0):
        if not (is_integer(size) and is_integer(index) and size >= 1 and 0 <= index < size):
            raise ValueError(f"Batch(size={size!r}, index={index!r}) needs size >= 1 and 0 <= index < size "
                             "(integers)")
        self.size, self.index = int(size), int(index)
        self.arrays: dict[str, np.ndarray] = {}

    def row(self, index: int) -> Batch:
        """The allocator of env ``index`` in the same batch (its buffers are rows of the same arrays)."""
        other = Batch(self.size, index)
        other.arrays = self.arrays
        return other

    def zeros(self, name: str, shape: tuple[int, ...] | int, dtype: Any = np.float64) -> np.ndarray:
        """This env's row of a new (or the batch's shared) ``(size, *shape)`` buffer ``name``."""
        shape = (shape,) if is_integer(shape) else tuple(shape)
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
    (a view of a wider, aligned buffer; a batch of one is a plain array)."""
    dtype = np.dtype(dtype)
    count = int(np.prod(shape, dtype=np.int64))
    if size == 1 or count == 0:
        return np.zeros((size, *shape), dtype=dtype)
    per_line = max(1, ROW_ALIGN // dtype.itemsize)
    padded = -(-count // per_line) * per_line
    # Rows start on ROW_ALIGN boundaries (not just ROW_ALIGN apart: a row straddling two 128-byte
    # blocks shares one with its neighbour, and 2 threads on 8 envs ran 1.3x faster than 1 instead of
    # 1.9x), with a spare row before and after, so no other array's memory shares the first or last
    # env's blocks.
    raw = np.zeros((size + 2) * padded * dtype.itemsize + ROW_ALIGN, dtype=np.uint8)
    start = -raw.ctypes.data % ROW_ALIGN + padded * dtype.itemsize
    flat = raw[start:start + size * padded * dtype.itemsize].view(dtype).reshape(size, padded)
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
    law's gains and state, :meth:`tt_envs.control.laws.Law.record`), ``act`` (what the action
    drives), ``sensor`` (force-sensor noise and bias), ``state`` (the task-space state of this physics
    step), ``log`` (per-physics-step episode log), ``cfg`` (episode constants, rewards, limits),
    ``out`` (what one agent step returns: observation, reward terms, flags, counters) and ``adapt``
    (the adapt observation block's filters, ``envs/adapt.py``).
    """


STEP_FIELDS = ("mj", "robot", "task", "law", "act", "sensor", "state", "log", "cfg", "out", "adapt")
structref.define_proxy(StepRecord, StepRecordType, list(STEP_FIELDS))


@njit(cache=True)
def _make_step_record(mj, robot, task, law, act, sensor, state, log, cfg, out, adapt):  # noqa: ANN001, ANN202
    return StepRecord(mj, robot, task, law, act, sensor, state, log, cfg, out, adapt)


def step_record(mj: MjState, robot: tuple, task: TaskState, law: tuple, act: ActionState, sensor: SensorState,
                state: TaskStep, log: EpisodeLog, cfg: StepConfig, out: StepOutput, adapt: AdaptState) -> StepRecord:
    """A :class:`StepRecord` of these records. Built by a cached compiled function: ``StepRecord(...)``
    called from Python compiles a constructor in every process (about 2.5 s), which numba cannot cache."""
    return _make_step_record(mj, robot, task, law, act, sensor, state, log, cfg, out, adapt)
