"""The scenario parameters and their physical bounds, robot-independent.

Its own module, below both :mod:`tt_envs.families` and :mod:`tt_envs.scenarios`: a family's patch
records carry a stiffness or a friction checked against the same bounds as the scalar parameters,
and the scenarios module builds on the families (their features and limits), so the bounds cannot
live in either without an import circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from tt_envs import validation as val

#: Scenario parameter names in draw order, with their unit.
PARAMETERS: dict[str, str] = {
    "stiffness": "N/m", "damping": "N s/m", "friction": "-", "sensor_noise": "N", "sensor_bias": "N",
    "disturbance_amplitude": "N", "disturbance_frequency": "Hz", "trajectory_amplitude": "m",
    "trajectory_period": "s", "desired_force": "N", "surface_offset": "m",
}


@dataclass(frozen=True)
class Bound:
    """The physical range of one parameter that holds on every robot, and why."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    reason: str = ""


#: Robot-independent bounds. The robot-dependent ones (force limit, workspace, physics step) come
#: from :class:`ScenarioLimits`.
BOUNDS: dict[str, Bound] = {
    "stiffness": Bound(0.0, 1e6, lo_open=True, reason=(
        "a penalty contact needs k > 0; above 1e6 N/m sqrt(k/m) dt of a 1 kg tool passes 1 at the 1 ms "
        "physics step and the explicit contact law stops being integrated faithfully")),
    "damping": Bound(0.0, 1e3, reason=(
        "above 1e3 N s/m b dt / m of a 1 kg tool passes 1 at the 1 ms physics step: the explicit "
        "contact damper overshoots instead of damping")),
    "friction": Bound(0.0, 1.5, reason="Coulomb coefficients of dry contacts lie below about 1.5 (rubber on "
                                        "concrete is about 1)"),
    "sensor_noise": Bound(0.0),
    "sensor_bias": Bound(),
    "disturbance_amplitude": Bound(0.0),
    "disturbance_frequency": Bound(0.0),
    "trajectory_amplitude": Bound(0.0),
    "trajectory_period": Bound(0.0, 1e4, lo_open=True, reason=(
        "beyond 1e4 s (about 3 hours) the desired motion of an episode is a constant: set "
        "trajectory_amplitude=0 for that")),
    "desired_force": Bound(0.0, lo_open=True, reason="the tool must press on the surface"),
    "surface_offset": Bound(-0.05, 0.05, reason=(
        "the surface moves along its normal from where the task starts on it; the shipped ranges are "
        "+-1 mm (arms) and +-1 cm (platform), beyond 5 cm the start is no longer a contact task")),
}


def parameter_label(name: str, where: str = "scenario") -> str:
    """How an error names parameter ``name`` at ``where`` (``"scenario damping"``, ``"FILE:3: damping"``)."""
    return f"{where} {name}" if where == "scenario" else f"{where}: {name}"


def check_bound(name: str, value: Any, *, where: str = "scenario", error: type[Exception] = ValueError) -> float:
    """``value`` as a float if it is a real number inside :data:`BOUNDS` of parameter ``name``; otherwise
    raise ``error`` naming the parameter, the value, what is allowed and why (the robot's own limits are
    :func:`tt_envs.scenarios.check_value`'s)."""
    b, unit = BOUNDS[name], PARAMETERS[name]
    return val.real(parameter_label(name, where), value, lo=b.lo, hi=b.hi, lo_open=b.lo_open, hi_open=b.hi_open,
                    unit=unit, reason=b.reason, error=error)
