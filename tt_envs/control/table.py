"""A robot's controllers as one table: ``{controller keyword: ControllerSpec}``.

Each robot module holds its table (``CONTROLLERS`` in ``tt_envs/envs/ROBOT.py``, also the env class's
``controllers``) and the env base builds the controller a ``controller=`` keyword names from its row
(``TargetTrackEnv._build_controller``): the law, its selection, nominal gains (with the ``gains``
keyword's overrides), the gains an action addresses and the matrix the robot must compute for it.
A new law is therefore its kernel, its class and one row per robot that offers it
(``tests/test_controller_table.py`` adds a toy law that way). The rows' nominal gains are the
package's only copy of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from tt_envs.control.laws import Law, validate_delta

#: The matrix a law takes as its ``J`` argument: the task Jacobian, or its inverse (the parallel law;
#: a robot that senses ``J^-1``, the platform, inverts it for a law that takes ``J``).
JacobianKind = Literal["J", "J_inv"]
JACOBIAN_KINDS: tuple[JacobianKind, ...] = ("J", "J_inv")


@dataclass(frozen=True)
class ForceScaledWindup:
    """An anti-windup bound of ``factor`` times the desired force (the ``desired_force`` keyword, N):
    for a law whose integral term is a task force (TT-serial), so the bound follows the task."""

    factor: float

    def limit(self, desired_force: float) -> float:
        return self.factor * desired_force


@dataclass(frozen=True)
class ControllerSpec:
    """One row of a robot's controller table.

    ``law`` the law class (:mod:`tt_envs.control.laws`); ``selection`` the mask ``delta`` over the
    robot's task axes (1 position, 0 force); ``nominal_gains`` every gain of the law by name (what
    ``a = 0`` applies); ``action_gains`` the gains a ``"gains"``-mode action addresses, in order (the
    others have no effect under that selection); ``jacobian`` what the law takes as ``J``;
    ``windup_limit`` the law's anti-windup bound (output units, or a :class:`ForceScaledWindup`);
    ``law_options`` further keywords of the law's constructor (TT-serial's ``axis_weights``).
    """

    law: type[Law]
    selection: tuple[float, ...]
    nominal_gains: Mapping[str, float]
    action_gains: tuple[str, ...]
    jacobian: JacobianKind = "J"
    windup_limit: float | ForceScaledWindup = math.inf
    law_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # A bad row is the author's slip: refuse it when the table is written, not at some env's reset.
        validate_delta(self.selection)
        names = self.law.gain_names
        if set(self.nominal_gains) != set(names):
            raise ValueError(f"nominal gains {sorted(self.nominal_gains)} must name exactly the gains of "
                             f"{self.law.__name__}: {list(names)}")
        bad = [g for g in self.action_gains if g not in names]
        if bad:
            raise ValueError(f"action gains {bad} are not gains of {self.law.__name__}: {list(names)}")
        if self.jacobian not in JACOBIAN_KINDS:
            raise ValueError(f"jacobian={self.jacobian!r}; choose one of {list(JACOBIAN_KINDS)}")
        # Read-only views: a row is shared by every env of the robot, so no env may edit it.
        object.__setattr__(self, "selection", tuple(float(d) for d in self.selection))
        object.__setattr__(self, "nominal_gains", MappingProxyType(dict(self.nominal_gains)))
        object.__setattr__(self, "action_gains", tuple(self.action_gains))
        object.__setattr__(self, "law_options", MappingProxyType(dict(self.law_options)))

    def make_law(self, delta: np.ndarray, gains: Mapping[str, float], desired_force: float) -> Law:
        """The law of this row with ``gains`` (the nominal ones with any overrides)."""
        windup = self.windup_limit
        limit = windup.limit(desired_force) if isinstance(windup, ForceScaledWindup) else windup
        return self.law(delta, gains, windup_limit=limit, **self.law_options)


@dataclass(frozen=True)
class Controller:
    """The controller an env runs, built from its row: ``name`` the keyword, ``law`` the law object,
    ``delta`` its selection (one array, shared by the law and the env), ``nominal_gains`` with the
    ``gains`` keyword's overrides, ``action_gains`` and ``jacobian`` as in the row."""

    name: str
    spec: ControllerSpec
    law: Law
    delta: np.ndarray
    nominal_gains: dict[str, float]
    action_gains: tuple[str, ...]
    jacobian: JacobianKind
