"""The base of every control law, and the convention they share (docs/design.md, Control laws).

Each law is one file of :mod:`tt_envs.control.laws` (its kernel, its class and its docs text); this
module holds what they share: the :class:`Law` base (gains, validation, the law's record) and the
selection mask.

Nomenclature, used throughout the package:

``J``
    Task Jacobian, ``Xdot = J qdot`` and ``tau = J^T F`` (paper Eqs. 2-3). Serial laws take ``J``;
    the parallel law takes the inverse Jacobian ``J_inv`` (``qdot = J_inv Xdot``, paper Eq. 14).
``S``
    Selection matrix ``diag(delta)``: ``delta_i = 1`` for a position-controlled task direction and
    0 for a force-controlled one. ``I - S`` selects the force directions. The laws take the mask
    ``delta`` itself (Isaac Lab style 0/1 axis mask), never a dense matrix.
``X_e, V_e, F_e``
    Task-space errors ``X^d - X^a``, ``V^d - V^a``, ``F^d - F^a``. ``F`` is the wrench the tool
    exerts on the surface (pressing a wall with 10 N is +10 along its inward normal).
``F_d``
    Desired task wrench (only its force-controlled components are used).
``g``
    Joint-space gravity compensation ``g(q)`` (the paper's ``G``), added unchanged by every law.

The laws are MuJoCo-free: plain numpy arrays in, joint torques (or leg forces) out. Each holds its
integrator state, which :meth:`reset` clears at the start of an episode. The integral is clamped
(anti-windup) so that the integral term alone never exceeds ``windup_limit`` in the law's output
units before any Jacobian is applied (joint torque for HC and TT-parallel, task force for TT-serial).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any, ClassVar, Literal

import numpy as np

from tt_envs.control import kernels

ArrayLike = Sequence[float] | np.ndarray

#: The matrix a law takes as its ``J`` argument: the task Jacobian, or its inverse (the parallel law;
#: a robot that senses ``J^-1``, the platform, inverts it for a law that takes ``J``).
JacobianKind = Literal["J", "J_inv"]
JACOBIAN_KINDS: tuple[JacobianKind, ...] = ("J", "J_inv")
#: Which task axes a gain acts on: the position-controlled ones (``delta = 1``), the force-controlled
#: ones (``delta = 0``), or both. A gains-mode action addresses the gains with an effect under the
#: controller's selection (``Law.action_gains_for``).
GainRole = Literal["position", "force", "both"]
GAIN_ROLES: tuple[GainRole, ...] = ("position", "force", "both")


def selection_matrix(delta: ArrayLike) -> np.ndarray:
    """Dense ``S = diag(delta)`` for documentation and tests; the laws use the mask directly."""
    return np.diag(validate_delta(delta))


def validate_delta(delta: ArrayLike) -> np.ndarray:
    """Return ``delta`` as a float array, checking every entry is exactly 0 or 1."""
    d = np.asarray(delta, dtype=float)
    if d.ndim != 1 or d.size == 0:
        raise ValueError(f"selection mask must be a non-empty 1-D sequence of 0/1, got {delta!r}")
    if not np.all((d == 0.0) | (d == 1.0)):
        raise ValueError(f"selection mask entries must be 0 (force) or 1 (position), got {delta!r}")
    return d


class Law:
    """Shared gain handling and integrator state.

    A law is its kernel (``kernel``, one signature for all laws: :mod:`tt_envs.control.kernels`)
    and its record ``state`` (:class:`~tt_envs.control.kernels.LawState`: gains, integrator,
    scratch), which the compiled step reads and writes in place. A subclass declares what the
    catalogue (:func:`tt_envs.control.laws.catalogue`), the controller tables and the docs read:
    ``name``, ``gain_roles`` (its gains in action order, each with the axes it acts on), ``kernel``,
    ``takes``, and the docs text ``short``, ``summary``, ``variants`` and ``action_note``.
    """

    #: The law's catalogue name, also the controller keyword a robot offers it under by default.
    name: ClassVar[str] = ""
    #: Each gain by name, in the order a gains-mode action addresses them, with the task axes it acts on.
    gain_roles: ClassVar[Mapping[str, GainRole]] = MappingProxyType({})
    #: Names of the scalar gains (``gain_roles``' keys, in order).
    gain_names: ClassVar[tuple[str, ...]] = ()
    #: The law's compiled entry point ``kernel(state, J, X_e, V_e, F_e, F_d, g, dt, delta, out)``.
    kernel: ClassVar[Any] = None
    #: What the law takes as its ``J`` argument; a ``"J_inv"`` law's output has ``J_inv``'s row count.
    takes: ClassVar[JacobianKind] = "J"
    #: The docs' short name (``"HC"``) and one line on what the law is (``"paper Eq. 4"``).
    short: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    #: Further controller keywords the law offers on every robot that offers the law: the same law with
    #: a constant selection (1 every axis position-controlled, 0 every axis force-controlled).
    variants: ClassVar[Mapping[str, float]] = MappingProxyType({})
    #: A remark on the law's action gains for the Action Space text (e.g. HC's effective force gains).
    action_note: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # A bad declaration is the law author's slip: refuse it when the class is written.
        roles = dict(cls.gain_roles)
        if "gain_names" in cls.__dict__ and tuple(cls.__dict__["gain_names"]) != tuple(roles):
            raise TypeError(f"{cls.__name__}: declare the gains as gain_roles (name -> role, in action order); "
                            "gain_names is derived from it")
        bad = {g: r for g, r in roles.items() if r not in GAIN_ROLES}
        if bad:
            raise TypeError(f"{cls.__name__}.gain_roles {bad}: each role must be one of {list(GAIN_ROLES)}")
        if cls.takes not in JACOBIAN_KINDS:
            raise TypeError(f"{cls.__name__}.takes={cls.takes!r}; choose one of {list(JACOBIAN_KINDS)}")
        bad_variants = {k: v for k, v in dict(cls.variants).items() if v not in (0.0, 1.0)}
        if bad_variants:
            raise TypeError(f"{cls.__name__}.variants {bad_variants}: a variant's selection is 1 (position) or "
                            "0 (force) on every axis")
        cls.gain_roles = MappingProxyType(roles)
        cls.gain_names = tuple(roles)
        cls.variants = MappingProxyType(dict(cls.variants))

    @classmethod
    def action_gains_for(cls, delta: ArrayLike) -> tuple[str, ...]:
        """The gains with an effect under the selection ``delta`` (what a gains-mode action addresses):
        a position gain where some axis is position-controlled, a force gain where some axis is force-
        controlled, a gain of both roles always."""
        d = validate_delta(delta)
        present = {"both"} | ({"position"} if (d == 1.0).any() else set()) | ({"force"} if (d == 0.0).any() else set())
        return tuple(g for g, role in cls.gain_roles.items() if role in present)

    def __init__(self, delta: ArrayLike, gains: Mapping[str, float], windup_limit: float = np.inf):
        self.delta = validate_delta(delta)
        self.force_mask = 1.0 - self.delta
        self.n_task = self.delta.size
        if not windup_limit > 0:
            raise ValueError(f"windup_limit must be > 0, got {windup_limit!r}")
        self.windup_limit = float(windup_limit)
        self.axis_weights = np.ones(self.n_task)  # TT-serial's per-axis spring weights; unused elsewhere
        # The kernels read the gains from this vector (in gain_names order), updated in place.
        self.gain_vector = np.full(len(self.gain_names), np.nan)
        self.state: kernels.LawState | None = None
        self.set_gains(gains)

    @property
    def gains(self) -> dict[str, float]:
        """The current gains by name (read from ``gain_vector``, which the compiled step may rewrite)."""
        return dict(zip(self.gain_names, self.gain_vector.tolist(), strict=True))

    def __getattr__(self, name: str) -> float:
        # law.kp etc.: the gain of that name now.
        names = type(self).gain_names
        if name in names:
            return float(self.__dict__["gain_vector"][names.index(name)])
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def set_gains(self, gains: Mapping[str, float]) -> None:
        """Replace the gains; missing names keep their current value (all are needed at first)."""
        unknown = set(gains) - set(self.gain_names)
        if unknown:
            raise ValueError(f"unknown gain(s) {sorted(unknown)} for {self.name}; allowed: {list(self.gain_names)}")
        current = {k: v for k, v in zip(self.gain_names, self.gain_vector.tolist(), strict=True) if not np.isnan(v)}
        merged = {**current, **{k: float(v) for k, v in gains.items()}}
        missing = [k for k in self.gain_names if k not in merged]
        if missing:
            raise ValueError(f"{self.name} needs gains {missing}")
        for k, v in merged.items():
            if not np.isfinite(v) or v < 0:
                raise ValueError(
                    f"gain {k}={v!r} for {self.name} makes no sense: gains must be finite and >= 0"
                    + (" (c_f uses the action sign convention: +c_f moves into the surface)" if k == "c_f" else "")
                )
        self.gain_vector[:] = [merged[k] for k in self.gain_names]

    def reset(self) -> None:
        """Clear the integrator (and any derivative memory) at the start of an episode.

        The state arrays are cleared in place: the compiled step holds references to them.
        """
        if self.state is not None:
            self.state.integral[:] = 0.0
            self.state.prev[:] = 0.0
            self.state.has_prev[0] = False

    def state_size(self, J: np.ndarray) -> int:
        """Length of the integrator state for a Jacobian of this shape."""
        return J.shape[1]

    def prepare(self, n_state: int, n_joints: int | None = None) -> kernels.LawState:
        """Build the law's record (integrator state and the kernels' workspace) for ``n_state``
        integrator entries and ``n_joints`` joints, once; returns it."""
        s = self.state
        if s is None or s.integral.size != n_state or s.work.shape[0] < kernels.workspace(
                self.n_task, max(n_state, n_joints or 0)).shape[0]:
            self.state = kernels.LawState(
                gains=self.gain_vector, windup=self.windup_limit, axis_w=self.axis_weights,
                integral=np.zeros(n_state), prev=np.zeros(self.n_task), has_prev=np.zeros(1, dtype=np.bool_),
                work=kernels.workspace(self.n_task, max(n_state, n_joints or 0)))
        return self.state

    def compute_into(self, out: np.ndarray, J: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                     F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        """One control step written into ``out`` (no allocation beyond the kernel's scratch)."""
        if self.state is None:
            self.prepare(self.state_size(J), max(J.shape))
        type(self).kernel(self.state, J, X_e, V_e, F_e, F_d, g, float(dt), self.delta, out)
        return out

    def __call__(self, J: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                 F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        """Joint torques (or leg forces) for one control step; updates the integrator."""
        J = np.ascontiguousarray(J, dtype=float)
        args = [np.ascontiguousarray(a, dtype=float) for a in (X_e, V_e, F_e, F_d, g)]
        return self.compute_into(np.zeros(self.output_size(J)), J, *args, float(dt))

    def output_size(self, J: np.ndarray) -> int:
        """Length of the law's output for a matrix of ``J``'s shape."""
        return J.shape[0] if self.takes == "J_inv" else J.shape[1]
