"""The compiled agent step of one (robot, law) pair: the template ``engine/build.py`` generates from.

``make_step`` writes this file's text, with the block between the ``hooks`` markers replaced by imports
of one robot's three hooks and one law's kernel, as a module in the cache folder (``tt_envs.jit``) and
imports it. Every function the step calls is then a module global, so numba's disk cache applies:
a fresh process loads the machine code instead of compiling it. This module itself is never run: its
hook names are placeholders.
"""

import math

from tt_envs.control.impedance import IMPEDANCE_SERIAL, osc_parallel_into, osc_serial_into, spring_into
from tt_envs.engine.mjc import mj_apply_ft, mj_solve_m, mj_step1, mj_step2
from tt_envs.engine.parts import (
    BADQACC,
    SENSE_CONTACT,
    SENSE_ERRORS,
    SENSE_UNLOADED,
    STOP_DIVERGED,
    STOP_FORCE,
    apply_action,
    contact_at,
    finish_step,
    log_task_row,
    mask_errors,
    sensor_reading,
    series_force,
    write_observation,
)
from tt_envs.engine.sync import ASLEEP, STOPPED, claim, enter, leave, publish, wait_for_work, wait_idle
from tt_envs.envs.adapt import adapt_push, adapt_update
from tt_envs.jit import njit
from tt_envs.tasks.kernels import axis_trajectory, sinusoidal_force

# <hooks>: the generator replaces these lines with ``from MODULE import NAME as sense`` and so on.
sense = pose_error = task_wrench = law_kernel = None
# </hooks>


@njit(inline="always")
def physics(mj, rob, task, law, act, sens, st, log, cfg, out, ad, k0: int, k1: int) -> int:
    """Physics steps ``k0`` up to ``k1``, or up to the protective stop: 0 (no stop), STOP_FORCE or
    STOP_DIVERGED. A real arm's stop acts within a control cycle, so the checks run on every physics
    step and the same event ends the episode at the same physics step whatever ``agent_dt`` is.

    ``out.k`` ends as the count of physics steps whose errors count: after an over-force step that step
    is counted (its force was measured; its torques were applied); a diverged step is not (the state it
    produced is garbage). ``out.stop_step`` / ``out.stop_time`` name the step that stopped."""
    # Every array the loop touches is bound once here: reading a record's field inside the loop
    # would take (and drop) a reference to it on every physics step.
    dt = cfg.dt
    f_limit, v_limit, e_limit = cfg.force_limit, cfg.max_joint_speed, cfg.max_pose_error
    qpos, qvel, warning = mj.qpos, mj.qvel, mj.warnings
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
    out_k, out_t, stop_step, stop_time = out.k, out.t, out.stop_step, out.stop_time
    terrain, terrain_geom, series, contact_now = task.terrain, task.terrain_geom, task.series, task.contact_now
    force_dir, dist_dir, command = task.force_dir, task.dist_dir, task.command
    terrain_on, series_on = task.family_on[0], task.family_on[1]
    ad_on, ad_state, ad_coef, normal0 = ad.on, ad.state, ad.coef, ad.normal0
    imp_kind, target, target_err, kp, kd = act.impedance_kind, act.target, act.target_err, act.kp, act.kd
    inertia, MinvJT, imp_w, imp_work = act.inertia, act.MinvJT, act.w, act.imp_work
    n = delta.size
    nu = tau.size
    t = out_t[0]
    # A zero-amplitude disturbance adds exactly zero force: skip its mj_applyFT (the result is the same).
    dist_on = dist_params[0] != 0.0 or series_on
    stop = 0
    for k in range(k0, k1):
        mj_step1(mj)
        if series_on:
            series_force(series, k, force_dir, F_d, command)
        sense(rob, mj, st, k)
        axis_trajectory(traj_kind, traj_params, traj_base, traj_axis, t, x_d, v_d)
        pose_error(rob, x_d, x, X_e)
        e2 = mask_errors(delta, v, v_d, X_e, V_e)
        # Out of the workspace (nothing the env models), or a NaN pose from a finite state.
        if not math.sqrt(e2) <= e_limit:
            stop = STOP_DIVERGED
            out_k[0], stop_step[0], stop_time[0] = k, k, t
            break
        fn, depth = contact_at(surf_kind, surf_params, terrain_on, terrain_geom, terrain, contact_params,
                               contact_now, tool_pos, tool_vel, nrm, v_t, f_world)
        if fn > f_limit:
            stop = STOP_FORCE  # this step still runs: its torques are applied, its errors counted
        task_wrench(rob, f_world, F)
        sensor_reading(F_d, F, force_mask, bias, noise, k, F_e, F_meas, F_e_meas)
        if ad_on:
            adapt_update(ad_state, ad_coef, force_dir, F_d, F_meas, X_e, tool_pos, normal0)
        if law_on:
            law_kernel(law, J, X_e, V_e, F_e_meas, F_d, g, dt, delta, tau)
        elif imp_kind != 0:
            pose_error(rob, target, x, target_err)
            spring_into(kp, kd, target_err, v, imp_w)
            if imp_kind == IMPEDANCE_SERIAL:
                mj_solve_m(mj, MinvJT, J, n)  # M^-1 J^T, with the factorisation mj_step1 made
                osc_serial_into(J, MinvJT, imp_w, g, imp_work, tau)
            else:
                osc_parallel_into(J, inertia, imp_w, g, imp_work, tau)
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
            mj_apply_ft(mj, f_on_tool, zero3, tool_pos, tool_body, qfrc)
        if dist_on:
            sinusoidal_force(dist_params, t, f_dist)
            if series_on:
                burst = series[k, 0]
                for i in range(3):
                    f_dist[i] += burst * dist_dir[i]
            mj_apply_ft(mj, f_dist, zero3, xipos[dist_body], dist_body, qfrc)
        log_task_row(log_t, log_x, log_xd, log_f, log_fd, log_Xe, log_Fe, k, t, delta, force_mask, x, x_d, F, F_d,
                     X_e, F_e)
        for j in range(nu):
            log_tau[k, j] = min(max(ctrl[j], ctrl_lo[j]), ctrl_hi[j])  # what the motors apply
        log_fn[k] = fn
        log_depth[k] = depth
        mj_step2(mj)
        bad = warning[BADQACC] > 0
        for j in range(qpos.size):
            if not math.isfinite(qpos[j]):
                bad = True
        for j in range(qvel.size):
            if not abs(qvel[j]) <= v_limit:  # NaN fails this too
                bad = True
        if bad:
            # Overrides an over-force step: its result is garbage either way. The state step k made is
            # bad, so step k is the stop (one step earlier than the pose check, which sees it at k + 1).
            stop = STOP_DIVERGED
        if stop != 0:
            stop_step[0], stop_time[0] = k, t
            if stop == STOP_FORCE:
                out_k[0] = k + 1
                t += dt
            else:
                out_k[0] = k
            break
        t += dt  # mirrors MuJoCo's d->time += m->opt.timestep
        out_k[0] = k + 1
    out_t[0] = t
    return stop

@njit(cache=True)
def sense_now(rec, k: int, mode: int) -> float:
    """The sensing half of physics step ``k`` at the current state, for Python callers (``reset``,
    ``scripted_torque``; ``envs/sensing.py``): the force series, the robot's ``sense``, the trajectory and
    the masked errors, then as ``mode`` says (``SENSE_*``) the contact force, ``F`` and the sensor's
    reading: each the same part the physics loop runs. Returns the normal force (0 without contact)."""
    mj, rob, task, sens, st, log = rec.mj, rec.robot, rec.task, rec.sensor, rec.state, rec.log
    k = min(k, rec.cfg.n_physics - 1)  # after the episode's last step: its last sample
    t = rec.out.t[0]
    if task.family_on[1]:
        series_force(task.series, k, task.force_dir, task.F_d, task.command)
    sense(rob, mj, st, k)
    axis_trajectory(task.traj_kind, task.traj_params, task.traj_base, task.traj_axis, t, st.x_d, st.v_d)
    pose_error(rob, st.x_d, st.x, st.X_e)
    mask_errors(task.delta, st.v, st.v_d, st.X_e, st.V_e)
    fn = 0.0
    if mode == SENSE_ERRORS:
        return fn
    if mode == SENSE_CONTACT:
        fn, _ = contact_at(task.surf_kind, task.surf_params, task.family_on[0], task.terrain_geom, task.terrain,
                           task.contact_params, task.contact_now, st.tool_pos, st.tool_vel, st.normal, st.v_t,
                           st.f_world)
        task_wrench(rob, st.f_world, st.F)
    else:
        for i in range(st.F.size):
            st.F[i] = 0.0
    sensor_reading(task.F_d, st.F, task.force_mask, sens.bias, sens.noise, k, st.F_e, st.F_meas, st.F_e_meas)
    if mode == SENSE_UNLOADED:
        log_task_row(log.t, log.x, log.x_des, log.f, log.f_des, log.X_e, log.F_e, k, t, task.delta, task.force_mask,
                     st.x, st.x_d, st.F, task.F_d, st.X_e, st.F_e)
    return fn


@njit(cache=True)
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
    stop = physics(mj, rob, task, law, act, sens, st, log, cfg, out, ad, k0, k1)
    if ad.on:
        adapt_push(ad.state, ad.hist)
    finish_step(cfg, out, log, task, k0, stop)
    write_observation(mj, st, task, act, out, log, cfg, ad)
    return True


@njit(cache=True, nogil=True)
def batch_step(recs, actions, active, ok, ctl, helper, seen, spin_ns, fns) -> int:
    """``agent_step`` on every env ``b`` with ``active[b]``, shared out among the threads of a vector env's
    team through the control array ``ctl`` (the protocol: ``engine/sync.py``).

    The caller (``helper = -1``) opens the call, steps envs until none is left, waits for the helpers'
    last ones and returns 0. Helper ``helper >= 0``, whose last call was ``seen``, waits for a call,
    steps envs until none is left, and waits again: it returns ``seen`` once it has polled ``spin_ns``
    without a call (then it blocks in Python until woken), or -1 once the team stops. ``fns`` is
    ``sync.os_functions()``."""
    n = actions.shape[0]
    if helper < 0:
        publish(ctl)
    while True:
        if helper >= 0:
            gen = wait_for_work(ctl, helper, seen, spin_ns, fns)
            if gen == STOPPED:
                return -1
            if gen == ASLEEP:
                return seen
            seen = gen
        enter(ctl)
        while True:
            b = claim(ctl, n, helper)
            if b < 0:
                break
            if active[b]:
                ok[b] = agent_step(recs[b], actions[b])
        leave(ctl)
        if helper < 0:
            wait_idle(ctl, fns)
            return 0
