"""The inner loop compiled with numba: controller + penalty contact + ``mj_step1/2`` at native speed.

The loop calls MuJoCo's C API (``mj_step1``, ``mj_step2``, ``mj_applyFT``) through ctypes on the
same ``mjModel``/``mjData`` the Python bindings hold (their ``_address``), and the same numba kernels
as the Python loop for every law, surface and trajectory. It is the Python loop of
:meth:`TargetTrackEnv._physics_step` statement for statement; the tests run both and compare.

A robot opts in by providing three njit functions (see ``envs/planar.py``)::

    sense(params, extra, m, d, qpos, qvel, x, v, J, g, tool_pos, tool_vel)   # fill the task state
    pose_error(x_d, x, out, extra)                                           # X^d - X^a
    task_wrench(f_world, out)                                                # world force -> task wrench

``params`` is a flat float array and ``extra`` a tuple of arrays (views onto MuJoCo's data, scratch
buffers) that the robot chooses; ``m`` and ``d`` are the ``mjModel*``/``mjData*`` addresses, for
calls into MuJoCo such as ``mj_jacSite``.

``make_inner_loop`` compiles one loop per robot (once per process, on first use).
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Callable

import mujoco
from numba import njit

from tt_envs.control.kernels import HYBRID, TT_PARALLEL, TT_SERIAL, hybrid, tt_parallel, tt_serial
from tt_envs.tasks.kernels import axis_trajectory, contact_force, sinusoidal_force, surface_query


def _libmujoco() -> ctypes.CDLL:
    """The libmujoco the bindings already loaded (same file, so the same handle and globals)."""
    folder = os.path.dirname(mujoco.__file__)
    candidates = [path for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
                  for path in sorted(glob.glob(os.path.join(folder, pattern)))]
    if not candidates:
        raise ImportError(f"libmujoco not found next to the mujoco package in {folder}")
    return ctypes.CDLL(candidates[0])


_lib = _libmujoco()
# Pointers cross as 64-bit integers: numba passes ints, and the C ABI is the same on 64-bit platforms.
mj_step1 = _lib.mj_step1
mj_step1.argtypes, mj_step1.restype = [ctypes.c_int64, ctypes.c_int64], None
mj_step2 = _lib.mj_step2
mj_step2.argtypes, mj_step2.restype = [ctypes.c_int64, ctypes.c_int64], None
mj_applyFT = _lib.mj_applyFT
mj_applyFT.argtypes = [ctypes.c_int64] * 5 + [ctypes.c_int, ctypes.c_int64]
mj_applyFT.restype = None
mj_jacSite = _lib.mj_jacSite  # (m, d, jacp, jacr, site): for robots whose J comes from MuJoCo
mj_jacSite.argtypes = [ctypes.c_int64] * 4 + [ctypes.c_int]
mj_jacSite.restype = None

_CACHE: dict[tuple[Callable, Callable, Callable], Callable] = {}


def make_inner_loop(sense: Callable, pose_error: Callable, task_wrench: Callable) -> Callable:
    """The compiled loop for one robot's ``sense``/``pose_error``/``task_wrench`` (memoised)."""
    key = (sense, pose_error, task_wrench)
    if key in _CACHE:
        return _CACHE[key]

    @njit
    def inner_loop(k0, k1, t, dt, m, d, qpos, qvel, ctrl, qfrc_applied, xipos,
                   sense_params, extra, x, v, J, g, tool_pos, tool_vel,
                   traj_kind, traj_params, traj_base, traj_axis, x_d, v_d,
                   delta, force_mask, X_e, V_e, F, F_e, F_d, noise, bias, F_meas, F_e_meas,
                   surf_kind, surf_params, normal, v_t, f_world, f_on_tool, contact_params,
                   dist_on, dist_params, dist_body, f_dist, zero3, tool_body,
                   law_kind, gains, windup, axis_w, integral, prev, has_prev, law_on, tau_offset, tau, work,
                   ctrl_lo, ctrl_hi,
                   log_t, log_x, log_xd, log_f, log_fd, log_Xe, log_Fe, log_tau, log_fn, log_depth):
        n = delta.size
        nu = tau.size
        for k in range(k0, k1):
            mj_step1(m, d)
            sense(sense_params, extra, m, d, qpos, qvel, x, v, J, g, tool_pos, tool_vel)
            axis_trajectory(traj_kind, traj_params, traj_base, traj_axis, t, x_d, v_d)
            pose_error(x_d, x, X_e, extra)
            for i in range(n):
                X_e[i] *= delta[i]
                V_e[i] = (v_d[i] - v[i]) * delta[i]
            depth, rate = surface_query(surf_kind, surf_params, tool_pos, tool_vel, normal)
            vn = normal[0] * tool_vel[0] + normal[1] * tool_vel[1] + normal[2] * tool_vel[2]
            for i in range(3):
                v_t[i] = tool_vel[i] - normal[i] * vn
            fn = contact_force(contact_params, depth, rate, normal, v_t, f_world)
            task_wrench(f_world, F)
            for i in range(n):
                F_e[i] = (F_d[i] - F[i]) * force_mask[i]
                # The force sensor's reading, which the law sees (rewards and logs use the true F).
                F_meas[i] = F[i] + (bias[i] + noise[k, i]) * force_mask[i]
                F_e_meas[i] = (F_d[i] - F_meas[i]) * force_mask[i]
            if not law_on:
                for j in range(nu):
                    tau[j] = 0.0
            elif law_kind == HYBRID:
                hybrid(J, X_e, V_e, F_e_meas, F_d, g, dt, delta, gains, windup, integral, tau, work)
            elif law_kind == TT_SERIAL:
                tt_serial(J, X_e, V_e, F_e_meas, F_d, g, dt, delta, axis_w, gains, windup, integral, prev, has_prev,
                          tau, work)
            elif law_kind == TT_PARALLEL:
                tt_parallel(J, X_e, V_e, F_e_meas, F_d, g, dt, delta, gains, windup, integral, tau, work)
            for j in range(nu):
                tau[j] += tau_offset[j]
                ctrl[j] = tau[j]
            for j in range(qfrc_applied.size):
                qfrc_applied[j] = 0.0
            if fn > 0.0:
                for i in range(3):
                    f_on_tool[i] = -f_world[i]
                mj_applyFT(m, d, f_on_tool.ctypes.data, zero3.ctypes.data, tool_pos.ctypes.data, tool_body,
                           qfrc_applied.ctypes.data)
            if dist_on:
                sinusoidal_force(dist_params, t, f_dist)
                mj_applyFT(m, d, f_dist.ctypes.data, zero3.ctypes.data, xipos[dist_body].ctypes.data, dist_body,
                           qfrc_applied.ctypes.data)
            log_t[k] = t
            for i in range(n):
                log_x[k, i] = x[i]
                # In an uncontrolled direction the desired value is the actual one.
                log_xd[k, i] = x_d[i] * delta[i] + force_mask[i] * x[i]
                log_f[k, i] = F[i]
                log_fd[k, i] = F_d[i] * force_mask[i] + delta[i] * F[i]
                log_Xe[k, i] = X_e[i]
                log_Fe[k, i] = F_e[i]
            for j in range(nu):
                log_tau[k, j] = min(max(ctrl[j], ctrl_lo[j]), ctrl_hi[j])  # what the motors apply
            log_fn[k] = fn
            log_depth[k] = depth
            mj_step2(m, d)
            t += dt  # mirrors MuJoCo's d->time += m->opt.timestep
        return t

    _CACHE[key] = inner_loop
    return inner_loop
