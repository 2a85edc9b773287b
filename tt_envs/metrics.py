"""Error functions of the paper and episode summaries (docs/design.md, Metrics, reward and cost).

Inputs are the per-physics-step errors an environment logs: ``X_e`` and ``F_e`` of shape
``(n_steps, n_task)`` and the selection mask ``delta``. The paper's error function is "the sum of
the magnitude of the error vector over a given time interval":

* ``E_X = sum_k ||S X_e(t_k)||`` and ``E_F = sum_k ||(I-S) F_e(t_k)||`` at the control rate (1 kHz);
* per-axis sums ``sum_k |X_e,i|`` / ``|F_e,i|`` (as the paper's Table 8);
* rate-independent forms: the integral ``∫||e|| dt``, the RMS of ``||e||`` and its maximum.

Absolute sums depend on the sample rate, which the paper does not state; the integrals do not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np


def masked_norms(errors: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``||mask * e(t_k)||`` for every row ``k``."""
    return np.sqrt(np.einsum("ki,ki->k", errors * mask, errors * mask))


def error_summary(X_e: np.ndarray, F_e: np.ndarray, delta: np.ndarray, dt: float,
                  axis_names: Sequence[str] | None = None) -> dict[str, float]:
    """The paper's error functions and their rate-independent forms for one episode (or window)."""
    X_e = np.atleast_2d(np.asarray(X_e, dtype=float))
    F_e = np.atleast_2d(np.asarray(F_e, dtype=float))
    delta = np.asarray(delta, dtype=float)
    force = 1.0 - delta
    n = X_e.shape[0]
    names = list(axis_names) if axis_names is not None else [str(i) for i in range(delta.size)]
    out: dict[str, float] = {"n_samples": float(n), "duration": n * dt}
    for label, errs, mask in (("position", X_e, delta), ("force", F_e, force)):
        norms = masked_norms(errs, mask) if n else np.zeros(0)
        out[f"{label}_sum"] = float(norms.sum())
        out[f"{label}_integral"] = float(norms.sum() * dt)
        out[f"{label}_rms"] = float(np.sqrt(np.mean(norms**2))) if n else 0.0
        out[f"{label}_max"] = float(norms.max()) if n else 0.0
        for i, name in enumerate(names):
            if mask[i]:
                out[f"{label}_sum_{name}"] = float(np.abs(errs[:, i]).sum())
    return out


@dataclass(frozen=True)
class SuccessCriteria:
    """What counts as a successful episode, and the bands the violation metrics use.

    * ``force_band``: the normal force is *in band* while ``|f_n - f_d| <= force_band * f_d`` (``f_d``:
      the size of the desired force at that physics step, the force the law is told to hold);
    * ``overforce_margin``: the force *violates* while ``f_n > (1 + overforce_margin) f_d``;
    * ``position_tolerance`` (m, and rad on rotation axes): the pose is *in tolerance* while
      ``||S X_e|| <= position_tolerance``; the default is the robot's (``env.unwrapped.position_tolerance``);
    * ``min_fraction``: an episode *succeeds* if it ran to its end (no protective stop) and each of the
      contact fraction, the in-band fraction of the contact time and the in-tolerance fraction of the
      time is at least ``min_fraction``.

    Robotics benchmarks report the same kind of numbers beside their summed costs (a success rate and
    force violations: Isaac Lab's FORGE, robosuite's wipe task).
    """

    force_band: float = 0.2
    overforce_margin: float = 0.5
    position_tolerance: float = 0.005
    min_fraction: float = 0.9

    @classmethod
    def of(cls, overrides: Mapping[str, Any] | None, position_tolerance: float) -> SuccessCriteria:
        """The robot's criteria (its ``position_tolerance``) with the ``success`` keyword's ``overrides``,
        each checked: a ValueError names the bad key or value and what is allowed."""
        if overrides is None:
            overrides = {}
        if not isinstance(overrides, Mapping):
            raise ValueError(f"success={overrides!r} must be None or a dict with keys from {cls.keys()}")
        bad = sorted(set(overrides) - set(cls.keys()), key=str)
        if bad:
            raise ValueError(f"success: unknown key(s) {bad}; allowed: {cls.keys()}")
        from tt_envs.envs.options import positive  # not at the top: importing tt_envs.envs imports this module

        # A margin of 0 is meaningful (any force above the desired one violates); the others must be > 0.
        values = {name: positive(f"success: {name}", value, allow_zero=name == "overforce_margin")
                  for name, value in {"position_tolerance": position_tolerance, **overrides}.items()}
        if values.get("min_fraction", cls.min_fraction) > 1:
            raise ValueError(f"success: min_fraction={values['min_fraction']!r} must be at most 1 (a fraction)")
        return cls(**values)

    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in fields(cls)]


def contact_metrics(normal_force: np.ndarray, desired_normal: np.ndarray, pose_error: np.ndarray, dt: float,
                    criteria: SuccessCriteria, stopped: bool, force_task: bool = True) -> dict[str, float]:
    """The metrics users of force-control benchmarks read, from per-physics-step series: the normal
    force ``f_n``, the desired force ``f_d`` (its size) and the pose-error norm ``||S X_e||``.

    ``max_normal_force`` (N, the peak), ``overforce_time`` (s above ``(1 + overforce_margin) f_d``),
    ``force_in_band`` (fraction of the contact time within the band), ``position_in_tolerance``
    (fraction of the time) and ``success`` (1.0 or 0.0; :class:`SuccessCriteria`). With
    ``force_task=False`` (no force axis: nothing asks for a force) the two force metrics are NaN and
    success asks only for the pose tolerance."""
    fn = np.asarray(normal_force, dtype=float)
    fd = np.asarray(desired_normal, dtype=float)
    ep = np.asarray(pose_error, dtype=float)
    contact = fn > 0.0
    n, n_contact = fn.size, int(contact.sum())
    out = {"max_normal_force": float(fn.max(initial=0.0))}
    if force_task:
        in_band = contact & (np.abs(fn - fd) <= criteria.force_band * fd)
        out["overforce_time"] = float(np.count_nonzero(fn > (1.0 + criteria.overforce_margin) * fd) * dt)
        out["force_in_band"] = float(in_band.sum() / n_contact) if n_contact else 0.0
    else:
        out["overforce_time"] = out["force_in_band"] = math.nan
    out["position_in_tolerance"] = float(np.count_nonzero(ep <= criteria.position_tolerance) / n) if n else 0.0
    need = criteria.min_fraction
    ok = not stopped and n > 0 and out["position_in_tolerance"] >= need
    if force_task:
        ok = ok and n_contact / n >= need and out["force_in_band"] >= need
    out["success"] = float(ok)
    return out
