"""The compiled step's parts (numba, inlined into every generated step): the sensing half of a physics
step (force series, masked errors, contact, the sensor's reading), its log row, the observation, the
action, the reward terms and the protective stop's charge. The template (``engine/template.py``) imports
them, in its physics loop and in ``sense_now``, the entry Python callers sense through, so each is
written once; ``engine/build.py`` turns the template into one step per (robot hooks, law kernel). The
sensing parts take the arrays themselves, not the records: the physics loop binds every array once, and
a record's field read inside the loop would take and drop a reference each physics step."""

from __future__ import annotations

import math

import mujoco

from tt_envs.control.impedance import damping_into
from tt_envs.engine.episode import episode_flags
from tt_envs.jit import njit
from tt_envs.tasks.kernels import contact_force, phase_angle, surface_query, terrain_contact

#: ``act.mode`` of each ``action_mode`` keyword value.
ACTION_MODE_IDS = {"gains": 0, "residual": 1, "torque": 2, "impedance": 3, "impedance_variable": 4}



# The step's parts take the records they need (inlined into the step, so passing them costs nothing);
# only the entry points read them from the StepRecord, once per call: every read of a struct field
# takes (and later drops) a reference to each array in it.
@njit(inline="always")
def write_observation(mj, st, task, act, out, log, cfg, ad) -> None:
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
    if act.mode >= 3:  # impedance: the spring's extension X^t - X^a, then the stiffness part of the action
        e = act.target_err
        for j in range(e.size):
            obs[i + j] = e[j]
        for j in range(e.size, act.a.size):
            obs[i + j] = act.a[j]
        i += act.a.size
    else:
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


@njit(cache=True)
def observe(rec) -> None:
    """The observation vector (layout: ``TargetTrackEnv._observation_layout``) into ``rec.out.obs``,
    float32; non-finite entries (a diverged state) become 0 or +-1e6."""
    write_observation(rec.mj, rec.state, rec.task, rec.act, rec.out, rec.log, rec.cfg, rec.adapt)


@njit(inline="always")
def apply_action(act, law) -> None:
    """What ``act.a`` (already checked and clipped) drives: gains ``K0 10^(a decades)`` (moving at most
    ``rate_step`` decades per agent step when that is >= 0), a residual torque ``a scale`` on top of the
    law, the motor torque ``a scale`` alone, or the impedance target (and stiffness)."""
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
    elif act.mode >= 3:
        # The target moves by at most ``scale`` (speed x agent_dt) per axis; the variable variant's second
        # half sets the stiffness, log-scaled about kp0.
        n = act.target.size
        for i in range(n):
            act.target[i] += a[i] * act.scale[i]
        if act.mode == 4:
            for i in range(n):
                act.kp[i] = act.kp0[i] * 10.0 ** (a[n + i] * act.decades)
            damping_into(act.kp, act.damping_ratio, act.kd)
    else:
        for i in range(a.size):
            act.tau_offset[i] = a[i] * act.scale[i]


#: ``physics``'s stop codes: the normal force exceeded ``force_limit``, or the simulation diverged.
STOP_FORCE, STOP_DIVERGED = 1, 2
#: MuJoCo's bad-qacc warning (its counter in ``mjData.warning``): the step read it as divergence.
BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


@njit(inline="always")
def finish_step(cfg, out, log, task, k0: int, stop: int) -> None:
    """Reward terms, peak normal force and contact fraction over the physics steps ``[k0, out.k)`` that
    count, and the charge of a protective stop (``stop``: ``physics``'s code), into ``out``."""
    n = task.delta.size
    k1 = out.k[0]
    fn_max = 0.0
    n_contact = 0
    e_pos = 0.0
    e_force = 0.0
    for k in range(k0, k1):
        fn = log.normal_force[k]
        if fn > fn_max:
            fn_max = fn
        if fn > 0.0:
            n_contact += 1
        sp = 0.0
        sf = 0.0
        for i in range(n):
            xe = log.X_e[k, i] * task.delta[i]
            fe = log.F_e[k, i] * task.force_mask[i]
            sp += xe * xe
            sf += fe * fe
        e_pos += math.sqrt(sp)
        e_force += math.sqrt(sf)
    r_pos = -cfg.position_weight * cfg.dt * e_pos / cfg.position_scale
    r_force = -cfg.force_weight * cfg.dt * e_force / cfg.force_scale
    penalty = 0.0
    remaining = 0.0
    if stop != 0:
        out.diverged[0] = stop == STOP_DIVERGED
        out.force_exceeded[0] = stop == STOP_FORCE
        penalty = cfg.divergence_penalty if stop == STOP_DIVERGED else cfg.safety_penalty
        # The time the stop cut off, from the first physics step whose errors do not count.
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
    terminated, truncated = episode_flags(out.diverged[0], out.force_exceeded[0], k1, cfg.n_physics)
    out.ended[0] = terminated or truncated
    kl = max(k1 - 1, 0)
    for i in range(n):
        out.x[i] = log.x[kl, i]
        out.x_des[i] = log.x_des[kl, i]
        out.f[i] = log.f[kl, i]
        out.f_des[i] = log.f_des[kl, i]


# ---------------------------------------------------------------------------------- the sensing half
#: ``sense_now``'s modes: the errors only; with the contact force and the sensor's reading; or, as at a
#: reset (the episode starts unloaded), with ``F = 0``, the sensor's reading of it and log row ``k``.
SENSE_ERRORS, SENSE_CONTACT, SENSE_UNLOADED = 0, 1, 2


@njit(inline="always")
def series_force(series, k: int, force_dir, F_d, command) -> None:
    """A family's force steps: the desired force of physics step ``k`` (``series[k, 1]`` along ``force_dir``)."""
    fdk = series[k, 1]
    for i in range(F_d.size):
        F_d[i] = force_dir[i] * fdk
    command[0] = fdk


@njit(inline="always")
def mask_errors(delta, v, v_d, X_e, V_e) -> float:
    """``X_e <- S X_e`` (the pose error already in ``X_e``) and ``V_e = S (V^d - V^a)``; returns ``||S X_e||^2``."""
    e2 = 0.0
    for i in range(delta.size):
        X_e[i] *= delta[i]
        V_e[i] = (v_d[i] - v[i]) * delta[i]
        e2 += X_e[i] * X_e[i]
    return e2


@njit(inline="always")
def contact_at(surf_kind, surf_params, terrain_on, terrain_geom, terrain, contact_params, contact_now, tool_pos,
               tool_vel, nrm, v_t, f_world) -> tuple[float, float]:
    """The penalty contact at the tool: the surface (and a family's terrain) at ``tool_pos``, the
    tangential velocity ``v_t``, the world force ``f_world``; returns the normal force and the depth."""
    depth, rate = surface_query(surf_kind, surf_params, tool_pos, tool_vel, nrm)
    if terrain_on:
        depth, rate = terrain_contact(terrain_geom, terrain, tool_pos, tool_vel, depth, nrm, contact_params,
                                      contact_now)
    vn = nrm[0] * tool_vel[0] + nrm[1] * tool_vel[1] + nrm[2] * tool_vel[2]
    for i in range(3):
        v_t[i] = tool_vel[i] - nrm[i] * vn
    fn = contact_force(contact_now if terrain_on else contact_params, depth, rate, nrm, v_t, f_world)
    return fn, depth


@njit(inline="always")
def sensor_reading(F_d, F, force_mask, bias, noise, k: int, F_e, F_meas, F_e_meas) -> None:
    """The true force error ``F_e = (I-S)(F^d - F)`` and the force sensor's reading with noise sample ``k``
    (``F_meas``, ``F_e_meas``: what the law sees; rewards and logs use the true ``F``)."""
    for i in range(F.size):
        F_e[i] = (F_d[i] - F[i]) * force_mask[i]
        F_meas[i] = F[i] + (bias[i] + noise[k, i]) * force_mask[i]
        F_e_meas[i] = (F_d[i] - F_meas[i]) * force_mask[i]


@njit(inline="always")
def log_task_row(log_t, log_x, log_xd, log_f, log_fd, log_Xe, log_Fe, k: int, t: float, delta, force_mask, x, x_d,
                 F, F_d, X_e, F_e) -> None:
    """Row ``k`` of the episode log's task columns. In an uncontrolled direction the desired value is
    the actual one (``x_des`` on force axes, ``f_des`` on position axes)."""
    log_t[k] = t
    for i in range(delta.size):
        log_x[k, i] = x[i]
        log_xd[k, i] = x_d[i] * delta[i] + force_mask[i] * x[i]
        log_f[k, i] = F[i]
        log_fd[k, i] = F_d[i] * force_mask[i] + delta[i] * F[i]
        log_Xe[k, i] = X_e[i]
        log_Fe[k, i] = F_e[i]
