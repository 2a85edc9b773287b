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

from collections.abc import Sequence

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
