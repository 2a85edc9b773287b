"""The compiled agent step: action, N physics steps (controller + penalty contact + ``mj_step1/2``),
reward terms, divergence and force-limit checks and the observation, in one numba call.

The physics steps call MuJoCo's C API (``mj_step1``, ``mj_step2``, ``mj_applyFT``) through ctypes on
the same ``mjModel``/``mjData`` the Python bindings hold (their ``_address``), and the same numba
kernels as the Python reference loop for every law, surface and trajectory
(:meth:`TargetTrackEnv._physics_step`); the tests run both and compare.

Everything the step touches arrives in one :class:`~tt_envs.envs.records.StepRecord` of named
records (see ``records.py`` for who owns which). A robot supplies three njit hooks that read its own
record ``robot`` by field name::

    sense(robot, mj, st, k)            # fill st.x, st.v, st.J, st.g, st.tool_pos, st.tool_vel
    pose_error(robot, x_d, x, out)     # X^d - X^a (angles wrapped, rotation vectors)
    task_wrench(robot, f_world, out)   # world force at the tool point -> task wrench

and the law its kernel (``_Law.kernel``, one signature for all laws). ``make_step`` compiles one step
per (robot hooks, law kernel), once per process, on first use.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from collections.abc import Callable
from typing import NamedTuple

import mujoco
from numba import njit

from tt_envs.envs.adapt import adapt_push, adapt_update
from tt_envs.tasks.kernels import (
    axis_trajectory,
    contact_force,
    phase_angle,
    sinusoidal_force,
    surface_query,
    terrain_contact,
)

#: ``act.mode`` of each ``action_mode`` keyword value.
ACTION_MODE_IDS = {"gains": 0, "residual": 1, "torque": 2}
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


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


class CompiledStep(NamedTuple):
    """The compiled entry points of one (robot, law) pair."""

    #: ``agent_step(rec, action) -> ok``: check and apply the action, run one agent step, write ``rec.out``.
    agent_step: Callable
    #: ``observe(rec)``: write the observation of the current state into ``rec.out.obs``.
    observe: Callable


_CACHE: dict[tuple[Callable, ...], CompiledStep] = {}

# The functions below take records, whose named-tuple classes are made at run time (records.record),
# so numba cannot cache them on disk; they compile once per process.


# The step's parts take the records they need (inlined into the step, so passing them costs nothing);
# only the entry points read them from the StepRecord, once per call: every read of a struct field
# takes (and later drops) a reference to each array in it.
@njit(inline="always")
def _observe(mj, st, task, act, out, log, cfg, ad) -> None:
    obs = out.obs
    n = task.delta.size
    k = max(out.k[0] - 1, 0)
    t = out.t[0]
    i = 0
    for j in range(n):
        obs[i + j] = st.X_e[j]
        obs[i + n + j] = st.V_e[j]
        obs[i + 2 * n + j] = st.F_e_meas[j]
        obs[i + 3 * n + j] = log.x[k, j]
        obs[i + 4 * n + j] = log.x_des[k, j]
        obs[i + 5 * n + j] = st.F_meas[j]
        obs[i + 6 * n + j] = task.F_d[j] * task.force_mask[j] + task.delta[j] * st.F_meas[j]
    i += 7 * n
    for j in range(mj.qpos.size):
        obs[i] = mj.qpos[j]
        i += 1
    for j in range(mj.qvel.size):
        obs[i] = mj.qvel[j]
        i += 1
    ph = phase_angle(task.traj_kind, task.traj_params, t)
    obs[i] = math.sin(ph)
    obs[i + 1] = math.cos(ph)
    obs[i + 2] = t / cfg.episode_length
    for j in range(3):
        obs[i + 3 + j] = task.command[j]
    i += 6
    src = act.log10 if act.mode == 0 else act.a
    for j in range(src.size):
        obs[i + j] = src[j]
    i += src.size
    if ad.on:
        for j in range(ad.size):
            obs[i + j] = ad.state[j]
        i += ad.size
        hist = ad.hist
        for r in range(hist.shape[0]):
            for j in range(hist.shape[1]):
                obs[i] = hist[r, j]
                i += 1
    for j in range(obs.size):
        v = obs[j]
        if not math.isfinite(v):
            obs[j] = 0.0 if math.isnan(v) else (1e6 if v > 0 else -1e6)


@njit
def observe(rec) -> None:
    """The observation vector (layout: ``TargetTrackEnv._observation_layout``) into ``rec.out.obs``,
    float32; non-finite entries (a diverged state) become 0 or +-1e6."""
    _observe(rec.mj, rec.state, rec.task, rec.act, rec.out, rec.log, rec.cfg, rec.adapt)


@njit(inline="always")
def apply_action(act, law) -> None:
    """What ``act.a`` (already checked and clipped) drives: gains ``K0 10^(a decades)`` (moving at most
    ``rate_step`` decades per agent step when that is >= 0), a residual torque ``a scale`` on top of the
    law, or the motor torque ``a scale`` alone."""
    a = act.a
    if act.mode == 0:
        for i in range(a.size):
            if act.rate_step < 0.0:
                act.log10[i] = a[i] * act.decades
            else:
                now = act.log10[i]
                act.log10[i] = min(max(a[i] * act.decades, now - act.rate_step), now + act.rate_step)
            j = act.gain_index[i]
            law.gains[j] = act.nominal[j] * 10.0 ** act.log10[i]
    else:
        for i in range(a.size):
            act.tau_offset[i] = a[i] * act.scale[i]


@njit(inline="always")
def finish_step(mj, cfg, out, log, task, k0: int, k1: int) -> None:
    """Reward terms, peak normal force, contact fraction, divergence and force-limit checks over the
    physics steps ``[k0, k1)`` just run, into ``out`` (same rules as the Python step)."""
    n = task.delta.size
    fn_max = 0.0
    n_contact = 0
    for k in range(k0, k1):
        fn = log.normal_force[k]
        if fn > fn_max:
            fn_max = fn
        if fn > 0.0:
            n_contact += 1
    diverged = mj.warnings[_BADQACC] > 0
    vmax = 0.0
    for j in range(mj.qpos.size):
        if not math.isfinite(mj.qpos[j]):
            diverged = True
    for j in range(mj.qvel.size):
        v = mj.qvel[j]
        if not math.isfinite(v):
            diverged = True
        elif abs(v) > vmax:
            vmax = abs(v)
    if vmax > cfg.max_joint_speed:
        diverged = True
    e_pos = 0.0
    e_force = 0.0
    for k in range(k0, k1):
        sp = 0.0
        sf = 0.0
        for i in range(n):
            xe = log.X_e[k, i] * task.delta[i]
            fe = log.F_e[k, i] * task.force_mask[i]
            sp += xe * xe
            sf += fe * fe
        ep = math.sqrt(sp)
        if ep > cfg.max_pose_error:  # out of the workspace: nothing the env models (NaN fails this: caught above)
            diverged = True
        e_pos += ep
        e_force += math.sqrt(sf)
    r_pos = 0.0
    r_force = 0.0
    penalty = 0.0
    remaining = 0.0
    if diverged:
        out.diverged[0] = True
        penalty = cfg.divergence_penalty
        # This step's own errors are not counted (the state is garbage): charge from its start.
        remaining = cfg.termination_cost_rate * (cfg.n_physics - k0) * cfg.dt
    else:
        r_pos = -cfg.position_weight * cfg.dt * e_pos / cfg.position_scale
        r_force = -cfg.force_weight * cfg.dt * e_force / cfg.force_scale
        if fn_max > cfg.force_limit:
            out.force_exceeded[0] = True
            penalty = cfg.safety_penalty
            remaining = cfg.termination_cost_rate * (cfg.n_physics - k1) * cfg.dt
    out.reward[0] = r_pos + r_force - penalty - remaining
    out.reward_position[0] = r_pos
    out.reward_force[0] = r_force
    out.penalty[0] = penalty
    out.total_position[0] += r_pos
    out.total_force[0] += r_force
    out.total_penalty[0] += penalty
    out.remaining_cost[0] = remaining
    out.total_remaining[0] += remaining
    out.max_normal_force[0] = fn_max
    m = k1 - k0
    out.contact_fraction[0] = n_contact / m if m > 0 else 0.0
    out.in_contact[0] = m > 0 and n_contact == m
    out.ended[0] = out.diverged[0] or out.force_exceeded[0] or k1 >= cfg.n_physics
    kl = max(k1 - 1, 0)
    for i in range(n):
        out.x[i] = log.x[kl, i]
        out.x_des[i] = log.x_des[kl, i]
        out.f[i] = log.f[kl, i]
        out.f_des[i] = log.f_des[kl, i]


_CACHE: dict[tuple[Callable, Callable, Callable], Callable] = {}


def make_step(sense: Callable, pose_error: Callable, task_wrench: Callable, law_kernel: Callable) -> CompiledStep:
    """The compiled step for one robot's hooks and one law's kernel (memoised)."""
    key = (sense, pose_error, task_wrench, law_kernel)
    if key in _CACHE:
        return _CACHE[key]

    @njit(inline="always")
    def physics(mj, rob, task, law, act, sens, st, log, cfg, out, ad, k0: int, k1: int) -> None:
        # Every array the loop touches is bound once here: reading a record's field inside the loop
        # would take (and drop) a reference to it on every physics step.
        m, d = mj.m, mj.d
        dt = cfg.dt
        delta, force_mask, F_d = task.delta, task.force_mask, task.F_d
        x, v, J, g, tool_pos, tool_vel = st.x, st.v, st.J, st.g, st.tool_pos, st.tool_vel
        x_d, v_d, X_e, V_e, F, F_e = st.x_d, st.v_d, st.X_e, st.V_e, st.F, st.F_e
        F_meas, F_e_meas, nrm, v_t, f_world = st.F_meas, st.F_e_meas, st.normal, st.v_t, st.f_world
        f_on_tool, f_dist, zero3, tau = st.f_on_tool, st.f_dist, st.zero3, st.tau
        traj_kind, traj_params, traj_base, traj_axis = task.traj_kind, task.traj_params, task.traj_base, task.traj_axis
        surf_kind, surf_params, contact_params, dist_params = (task.surf_kind, task.surf_params, task.contact_params,
                                                               task.dist_params)
        bias, noise = sens.bias, sens.noise
        law_on, grav_comp, tau_offset = act.law_on, act.gravity_compensation, act.tau_offset
        ctrl, qfrc, xipos, ctrl_lo, ctrl_hi = mj.ctrl, mj.qfrc_applied, mj.xipos, mj.ctrl_lo, mj.ctrl_hi
        tool_body, dist_body = mj.tool_body, mj.dist_body
        log_t, log_x, log_xd, log_f, log_fd = log.t, log.x, log.x_des, log.f, log.f_des
        log_Xe, log_Fe, log_tau, log_fn, log_depth = log.X_e, log.F_e, log.tau, log.normal_force, log.depth
        out_k, out_t = out.k, out.t
        terrain, terrain_geom, series, contact_now = task.terrain, task.terrain_geom, task.series, task.contact_now
        force_dir, dist_dir, command = task.force_dir, task.dist_dir, task.command
        terrain_on, series_on = task.family_on[0], task.family_on[1]
        ad_on, ad_state, ad_coef, normal0 = ad.on, ad.state, ad.coef, ad.normal0
        n = delta.size
        nu = tau.size
        t = out_t[0]
        # A zero-amplitude disturbance adds exactly zero force: skip its mj_applyFT (the result is the same).
        dist_on = dist_params[0] != 0.0 or series_on
        for k in range(k0, k1):
            mj_step1(m, d)
            if series_on:
                fdk = series[k, 1]
                for i in range(n):
                    F_d[i] = force_dir[i] * fdk
                command[0] = fdk
            sense(rob, mj, st, k)
            axis_trajectory(traj_kind, traj_params, traj_base, traj_axis, t, x_d, v_d)
            pose_error(rob, x_d, x, X_e)
            for i in range(n):
                X_e[i] *= delta[i]
                V_e[i] = (v_d[i] - v[i]) * delta[i]
            depth, rate = surface_query(surf_kind, surf_params, tool_pos, tool_vel, nrm)
            if terrain_on:
                depth, rate = terrain_contact(terrain_geom, terrain, tool_pos, tool_vel, depth, nrm, contact_params,
                                              contact_now)
            vn = nrm[0] * tool_vel[0] + nrm[1] * tool_vel[1] + nrm[2] * tool_vel[2]
            for i in range(3):
                v_t[i] = tool_vel[i] - nrm[i] * vn
            fn = contact_force(contact_now if terrain_on else contact_params, depth, rate, nrm, v_t, f_world)
            task_wrench(rob, f_world, F)
            for i in range(n):
                F_e[i] = (F_d[i] - F[i]) * force_mask[i]
                # The force sensor's reading, which the law sees (rewards and logs use the true F).
                F_meas[i] = F[i] + (bias[i] + noise[k, i]) * force_mask[i]
                F_e_meas[i] = (F_d[i] - F_meas[i]) * force_mask[i]
            if ad_on:
                adapt_update(ad_state, ad_coef, force_dir, F_d, F_meas, X_e, tool_pos, normal0)
            if law_on:
                law_kernel(law, J, X_e, V_e, F_e_meas, F_d, g, dt, delta, tau)
            elif grav_comp:
                for j in range(nu):
                    tau[j] = g[j]  # torque mode holds the arm at a = 0 (robosuite's convention)
            else:
                for j in range(nu):
                    tau[j] = 0.0
            for j in range(nu):
                tau[j] += tau_offset[j]
                ctrl[j] = tau[j]
            for j in range(qfrc.size):
                qfrc[j] = 0.0
            if fn > 0.0:
                for i in range(3):
                    f_on_tool[i] = -f_world[i]
                mj_applyFT(m, d, f_on_tool.ctypes.data, zero3.ctypes.data, tool_pos.ctypes.data, tool_body,
                           qfrc.ctypes.data)
            if dist_on:
                sinusoidal_force(dist_params, t, f_dist)
                if series_on:
                    burst = series[k, 0]
                    for i in range(3):
                        f_dist[i] += burst * dist_dir[i]
                mj_applyFT(m, d, f_dist.ctypes.data, zero3.ctypes.data, xipos[dist_body].ctypes.data, dist_body,
                           qfrc.ctypes.data)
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
            out_k[0] = k + 1
        out_t[0] = t

    @njit
    def agent_step(rec, action) -> bool:
        """One agent step with ``action`` (the action space's shape); False, and nothing changed,
        if it has a non-finite entry. Entries outside [-1, 1] are clipped, as SB3 does for Box actions."""
        for i in range(action.size):
            if not math.isfinite(action[i]):
                return False
        mj, rob, task, law, act, sens, st, log, cfg, out, ad = (rec.mj, rec.robot, rec.task, rec.law, rec.act,
                                                                  rec.sensor, rec.state, rec.log, rec.cfg, rec.out,
                                                                  rec.adapt)
        a = act.a
        for i in range(action.size):
            a[i] = min(max(action[i], -1.0), 1.0)
        apply_action(act, law)
        k0 = out.k[0]
        k1 = min(k0 + cfg.frame_skip, cfg.n_physics)
        physics(mj, rob, task, law, act, sens, st, log, cfg, out, ad, k0, k1)
        if ad.on:
            adapt_push(ad.state, ad.hist)
        finish_step(mj, cfg, out, log, task, k0, k1)
        _observe(mj, st, task, act, out, log, cfg, ad)
        return True

    step = _CACHE[key] = CompiledStep(agent_step=agent_step, observe=observe)
    return step
