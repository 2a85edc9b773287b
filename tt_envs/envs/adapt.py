"""The ``adapt`` observation block (``adaptation_obs=True``): what a real controller can measure to
adapt its gains, updated every physics step by both inner loops with the same kernels.

=================  =====  ===========================================================================
entry              unit   meaning
=================  =====  ===========================================================================
``force_error``    N      measured normal force error ``F^d - F_meas`` along the force direction,
                          low-passed (time constant ``FILTER_TAU``)
``force_rate``     N/s    its rate (difference of the filtered error, low-passed again)
``track_error``    m      ``||S X_e||`` (position and angle error), low-passed
``log_stiffness``  -      ``log10(k_hat / k_nominal)``, clipped to +-2, low-passed over ``STIFFNESS_TAU``: ``k_hat``
                          is the secant stiffness, measured normal force over the tool's normal
                          travel since contact was made (its position along the surface's nominal
                          normal, from the robot's own kinematics, minus where it was when the
                          measured force last rose above ``CONTACT_FRACTION`` of the desired force),
                          updated while in contact and the travel exceeds ``MIN_TRAVEL``
``contact``        -      fraction of recent physics steps in contact (measured force above that
                          threshold), low-passed
=================  =====  ===========================================================================

``obs_history=H`` appends the block's values at the ends of the last ``H`` agent steps (newest
first; zeros before the episode's first steps). The block never reads the scenario: only the force
sensor's reading, the desired force and the robot's own kinematics.
"""

from __future__ import annotations

import math

import numpy as np

from tt_envs.jit import njit

ENTRIES = ("force_error", "force_rate", "track_error", "log_stiffness", "contact")
SIZE = len(ENTRIES)
#: Low-pass time constant of the filtered entries (s): a few agent steps of 20 ms.
FILTER_TAU = 0.05
#: Memory of the stiffness estimate (s).
STIFFNESS_TAU = 0.2
#: In contact when the measured normal force exceeds this fraction of the desired force.
CONTACT_FRACTION = 0.05
#: Normal travel below which the secant stiffness is not updated (m): noise over nothing.
MIN_TRAVEL = 1e-5

# state layout: the five entries, then where contact was made (normal position, m).
_F, _RATE, _TRACK, _LOGK, _CONTACT, _PREF = range(6)
STATE_SIZE = 6


def coefficients(dt: float, k_nominal: float) -> np.ndarray:
    """(filter alpha, stiffness-estimate alpha, k_nominal, contact fraction, dt) for the kernels."""
    return np.array([dt / (FILTER_TAU + dt), dt / (STIFFNESS_TAU + dt), k_nominal, CONTACT_FRACTION, dt])


@njit(cache=True)
def adapt_reset(state: np.ndarray, hist: np.ndarray, coef: np.ndarray, tool_pos: np.ndarray,
                normal: np.ndarray) -> None:
    """Zero the filters and history; the stiffness estimate starts at the nominal stiffness, and the
    contact reference at the start pose (the task starts on the surface)."""
    for i in range(state.size):
        state[i] = 0.0
    for i in range(hist.shape[0]):
        for j in range(hist.shape[1]):
            hist[i, j] = 0.0
    state[_PREF] = tool_pos[0] * normal[0] + tool_pos[1] * normal[1] + tool_pos[2] * normal[2]


@njit(cache=True)
def adapt_update(state: np.ndarray, coef: np.ndarray, force_dir: np.ndarray, F_d: np.ndarray,
                 F_meas: np.ndarray, X_e: np.ndarray, tool_pos: np.ndarray, normal: np.ndarray) -> None:
    """One physics step of the filters and the stiffness estimate (``normal``: the surface's nominal
    inward normal, a fixed direction the robot knows)."""
    alpha, alpha_k, k_nom, c_frac, dt = coef[0], coef[1], coef[2], coef[3], coef[4]
    y = 0.0
    fd = 0.0
    for i in range(force_dir.size):
        y += force_dir[i] * F_meas[i]
        fd += force_dir[i] * F_d[i]
    e = fd - y
    f_prev = state[_F]
    state[_F] += alpha * (e - state[_F])
    state[_RATE] += alpha * ((state[_F] - f_prev) / dt - state[_RATE])
    sx = 0.0
    for i in range(X_e.size):
        sx += X_e[i] * X_e[i]
    state[_TRACK] += alpha * (math.sqrt(sx) - state[_TRACK])
    touching = y > c_frac * fd
    state[_CONTACT] += alpha * ((1.0 if touching else 0.0) - state[_CONTACT])
    p = tool_pos[0] * normal[0] + tool_pos[1] * normal[1] + tool_pos[2] * normal[2]
    if not touching:
        state[_PREF] = p  # the surface is at least this far in: contact will be made from here
    elif p - state[_PREF] > MIN_TRAVEL:
        k_hat = y / (p - state[_PREF])
        lk = math.log10(min(max(k_hat, 0.01 * k_nom), 100.0 * k_nom) / k_nom)
        state[_LOGK] += alpha_k * (lk - state[_LOGK])


@njit(cache=True)
def adapt_push(state: np.ndarray, hist: np.ndarray) -> None:
    """At the end of an agent step: the history moves back one row, row 0 is the block now."""
    for i in range(hist.shape[0] - 1, 0, -1):
        for j in range(hist.shape[1]):
            hist[i, j] = hist[i - 1, j]
    if hist.shape[0] > 0:
        for j in range(hist.shape[1]):
            hist[0, j] = state[j]
