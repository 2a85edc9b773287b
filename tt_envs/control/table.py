"""A robot's controllers as one table, ``{controller keyword: ControllerSpec}``, derived from data.

A robot declares two things (class attributes of its env): ``law_gains``, one :class:`LawGains` entry
per law it offers (the nominal gains, the anti-windup bound, constructor options: the package's only
copy of them), and ``task_selection``, its task's mask (1 position, 0 force axes). :func:`controller_table`
turns them and the law catalogue (:func:`tt_envs.control.laws.catalogue`) into the table: each entry's
law under the robot's selection, then the law's ``variants`` (HC's ``position`` S = I and ``force``
S = 0) unless the robot refuses one; a row's action gains and matrix follow from the law
(``Law.action_gains_for``, ``Law.takes``). The env base builds the controller a ``controller=`` keyword
names from its row (``TargetTrackEnv._build_controller``), and the docstrings' controller row and the
gains-mode Action Space text are written from the same table (:func:`controller_docs`).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from tt_envs.control.law import JACOBIAN_KINDS, JacobianKind, Law, validate_delta

__all__ = ["JACOBIAN_KINDS", "Controller", "ControllerSpec", "ForceScaledWindup", "JacobianKind", "LawGains",
           "controller_docs", "controller_table"]


@dataclass(frozen=True)
class ForceScaledWindup:
    """An anti-windup bound of ``factor`` times the desired force (the ``desired_force`` keyword, N):
    for a law whose integral term is a task force (TT-serial), so the bound follows the task."""

    factor: float

    def limit(self, desired_force: float) -> float:
        return self.factor * desired_force


@dataclass(frozen=True)
class LawGains:
    """A robot's data for one law it offers: ``gains`` every gain of the law by name (what ``a = 0``
    applies), ``windup_limit`` the law's anti-windup bound (output units, or a :class:`ForceScaledWindup`),
    ``law_options`` further keywords of the law's constructor (TT-serial's ``axis_weights``), ``law`` the
    law's catalogue name where it differs from the controller keyword (the platform offers
    ``target_tracking_parallel`` as ``target_tracking``)."""

    gains: Mapping[str, float]
    windup_limit: float | ForceScaledWindup = math.inf
    law_options: Mapping[str, Any] = field(default_factory=dict)
    law: str | None = None


@dataclass(frozen=True)
class ControllerSpec:
    """One row of a robot's controller table.

    ``law`` the law class; ``selection`` the mask ``delta`` over the robot's task axes (1 position,
    0 force); ``nominal_gains`` every gain of the law by name; ``windup_limit`` and ``law_options`` as in
    :class:`LawGains`. Derived: ``action_gains`` the gains a ``"gains"``-mode action addresses, in order
    (those with an effect under the selection), ``jacobian`` what the law takes as ``J``.
    """

    law: type[Law]
    selection: tuple[float, ...]
    nominal_gains: Mapping[str, float]
    windup_limit: float | ForceScaledWindup = math.inf
    law_options: Mapping[str, Any] = field(default_factory=dict)
    action_gains: tuple[str, ...] = field(init=False)
    jacobian: JacobianKind = field(init=False)

    def __post_init__(self) -> None:
        # A bad row is the author's slip: refuse it when the table is derived, not at some env's reset.
        validate_delta(self.selection)
        names = self.law.gain_names
        if set(self.nominal_gains) != set(names):
            raise ValueError(f"nominal gains {sorted(self.nominal_gains)} must name exactly the gains of "
                             f"{self.law.__name__}: {list(names)}")
        # Read-only views: a row is shared by every env of the robot, so no env may edit it.
        object.__setattr__(self, "selection", tuple(float(d) for d in self.selection))
        object.__setattr__(self, "nominal_gains", MappingProxyType(dict(self.nominal_gains)))
        object.__setattr__(self, "law_options", MappingProxyType(dict(self.law_options)))
        object.__setattr__(self, "action_gains", self.law.action_gains_for(self.selection))
        object.__setattr__(self, "jacobian", self.law.takes)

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


def controller_table(law_gains: Mapping[str, LawGains], task_selection: Iterable[float], *,
                     refused: Iterable[str] = (), laws: Mapping[str, type[Law]] | None = None
                     ) -> dict[str, ControllerSpec]:
    """The controller table of a robot with these gains entries and task selection (module docstring).

    ``refused`` names variants the robot does not offer; ``laws`` the catalogue (the package's by
    default). An entry naming no law of the catalogue, or two rows under one keyword, are refused.
    """
    if laws is None:
        from tt_envs.control.laws import catalogue

        laws = catalogue()
    selection = tuple(float(d) for d in validate_delta(list(task_selection)))
    refused = set(refused)
    table: dict[str, ControllerSpec] = {}
    variants: dict[str, ControllerSpec] = {}
    for keyword, entry in law_gains.items():
        name = entry.law or keyword
        if name not in laws:
            raise ValueError(f"law_gains[{keyword!r}]: no law named {name!r} in the catalogue; the laws: "
                             f"{sorted(laws)}")
        law = laws[name]
        rows = {keyword: selection} | {v: (d,) * len(selection) for v, d in law.variants.items() if v not in refused}
        for key, delta in rows.items():
            if key in table or key in variants:
                raise ValueError(f"controller keyword {key!r} is offered twice (again by law_gains[{keyword!r}], "
                                 f"{law.__name__})")
            spec = ControllerSpec(law, delta, entry.gains, windup_limit=entry.windup_limit,
                                  law_options=entry.law_options)
            (table if key == keyword else variants)[key] = spec
    return table | variants


def controller_docs(table: Mapping[str, ControllerSpec], native: JacobianKind = "J") -> tuple[str, str]:
    """The docstrings' text of a controller table: the ``controller`` row of the Arguments table (the
    default, the table's first keyword, then the others) and the gains-mode Action Space paragraph (each
    keyword's action gains, keywords of equal gains joined). ``native`` is the matrix the robot senses: a
    law that takes the other one is noted as inverting it."""

    def describe(keyword: str, spec: ControllerSpec) -> str:
        law = spec.law
        if keyword in law.variants:
            what = f"{law.short}, S = {'I' if law.variants[keyword] == 1.0 else '0'}"
        else:
            what = f"{law.short}, {law.summary}" if law.summary else law.short
        if law.takes != native:
            what += ", ``J = (J^-1)^-1``" if law.takes == "J" else ", ``J^-1`` inverted"
        return what

    keywords = list(table)
    default, *others = keywords
    row = (f"| controller | ``\"{default}\"`` | {describe(default, table[default])}"
           + ("; also " + ", ".join(f'``"{k}"`` ({describe(k, table[k])})' for k in others) if others else "")
           + " |")
    groups: dict[tuple[str, ...], list[str]] = {}
    for k in keywords:
        groups.setdefault(table[k].action_gains, []).append(k)
    listing = ", ".join(f"{' and '.join(ks)} ``[{', '.join(gains)}]``" for gains, ks in groups.items())
    notes = list(dict.fromkeys(spec.law.action_note for spec in table.values() if spec.law.action_note))
    paragraph = (
        "``Box(-1, 1, (k,), float32)``, one entry per gain of the chosen controller (``env.unwrapped.action_gains"
        f"``): {listing}" + (f" ({'; '.join(notes)})" if notes else "") + ". Gains for the agent step are "
        "``K = K0 * 10 ** (a * gain_decades)``: ``a = 0`` is exactly the nominal controller. Non-finite actions "
        "or a wrong shape raise ``ValueError``; values outside [-1, 1] are clipped.")
    return row, _fill(paragraph)


def _fill(text: str, width: int = 100) -> str:
    """``text`` wrapped at ``width``, never inside a ````literal````."""
    glue = "\x00"
    parts = text.split("``")
    text = "``".join(p.replace(" ", glue) if i % 2 else p for i, p in enumerate(parts))
    return textwrap.fill(text, width, break_long_words=False, break_on_hyphens=False).replace(glue, " ")
