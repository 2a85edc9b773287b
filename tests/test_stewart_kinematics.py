"""The Stewart platform's own kinematics and statics against finite differences and MuJoCo.

Tolerances (documented in robots/stewart/model.xml and the README):
* kinematics alone (MuJoCo-free): rounding, 1e-9 for finite differences;
* MuJoCo configurations built from our kinematics: loop-closure error at rounding (1e-12 m);
* MuJoCo's constraint Jacobian vs J^-1: 1e-10 m/s;
* statics at rest: the residual acceleration is the connect constraints' softness (impedance 0.9999),
  below 1e-3 of the acceleration the unbalanced load causes (measured 7e-4); ball-joint forces equal
  the leg forces within 1e-3 of the largest (measured 8e-5).
"""

import math

import mujoco
import numpy as np
import pytest

from tests.oracles import stewart_gravity_leg_forces, stewart_leg_lengths_eq13, stewart_sense
from tt_envs.robots.stewart.env import LEG_MASSES, PLATFORM_MASS, StewartPlaneEnv
from tt_envs.robots.stewart.kinematics import (
    BASE_ANGLES,
    PLATFORM_ANGLES,
    ForwardKinematics,
    StewartPlatform,
    euler_rate_matrix,
    euler_xyz,
    rotation_exp,
    rotation_xyz,
)

PLAT = StewartPlatform(platform_mass=PLATFORM_MASS, legs=LEG_MASSES)
RNG = np.random.default_rng(0)


def random_poses(n, rng, span=0.25, ang=0.25):
    """Reachable poses around home: |x|, |y| <= span, z in [1 - span, 1 + span], angles <= ang rad."""
    out = []
    for _ in range(n):
        p = np.array([rng.uniform(-span, span), rng.uniform(-span, span), 1.0 + rng.uniform(-span, span)])
        out.append((p, rng.uniform(-ang, ang, 3)))
    return out


POSES = random_poses(12, RNG)


@pytest.fixture(scope="module")
def env():
    return StewartPlaneEnv(episode_length=0.1)


def test_geometry_is_tables_6_and_7():
    np.testing.assert_allclose(np.linalg.norm(PLAT.base_points, axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(PLAT.platform_points, axis=1), 0.7)
    np.testing.assert_allclose(np.arctan2(PLAT.base_points[:, 1], PLAT.base_points[:, 0]) % (2 * math.pi),
                               np.array(BASE_ANGLES) % (2 * math.pi), atol=1e-12)
    np.testing.assert_allclose(np.arctan2(PLAT.platform_points[:, 1], PLAT.platform_points[:, 0]) % (2 * math.pi),
                               np.array(PLATFORM_ANGLES) % (2 * math.pi), atol=1e-12)
    np.testing.assert_allclose(PLAT.home_lengths, math.sqrt((1 - 0.7 * math.cos(math.pi / 6)) ** 2 + 0.35**2 + 1))


@pytest.mark.parametrize("p, ang", POSES[:6])
def test_leg_lengths_equal_eq13_as_printed(p, ang):
    R = rotation_xyz(ang)
    np.testing.assert_allclose(PLAT.leg_lengths(p, R), stewart_leg_lengths_eq13(PLAT, p, R), rtol=0, atol=1e-14)


@pytest.mark.parametrize("p, ang", POSES[:6])
def test_inverse_jacobian_equals_finite_differences(p, ang):
    """Columns: d(leg lengths) / d[p; world rotation vector], and through B / d(Euler angles)."""
    R = rotation_xyz(ang)
    Jinv = PLAT.inverse_jacobian(p, R)
    h = 1e-6
    fd = np.zeros((6, 6))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd[:, j] = (PLAT.leg_lengths(p + e, R) - PLAT.leg_lengths(p - e, R)) / (2 * h)
        fd[:, 3 + j] = (PLAT.leg_lengths(p, rotation_exp(e) @ R) - PLAT.leg_lengths(p, rotation_exp(-e) @ R)) / (2 * h)
    np.testing.assert_allclose(Jinv, fd, atol=1e-9)
    fd_euler = np.column_stack([
        (PLAT.leg_lengths(p, rotation_xyz(ang + h * e)) - PLAT.leg_lengths(p, rotation_xyz(ang - h * e))) / (2 * h)
        for e in np.eye(3)])
    np.testing.assert_allclose(Jinv[:, 3:] @ euler_rate_matrix(ang), fd_euler, atol=1e-9)


def test_euler_angles_round_trip_and_b_matrix_maps_rates_to_omega():
    for _, ang in POSES:
        np.testing.assert_allclose(euler_xyz(rotation_xyz(ang)), ang, atol=1e-14)
        R = rotation_xyz(ang)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        rate = RNG.normal(size=3)
        h = 1e-6
        dR = (rotation_xyz(ang + h * rate) - rotation_xyz(ang - h * rate)) / (2 * h)
        W = dR @ R.T   # skew(omega)
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], euler_rate_matrix(ang) @ rate, atol=1e-9)
    # The appendix's B at zero angles is the identity.
    np.testing.assert_array_equal(euler_rate_matrix([0.0, 0.0, 0.7]), np.eye(3))


def test_fk_recovers_random_reachable_poses_to_1e9_from_home():
    rng = np.random.default_rng(42)
    fk = ForwardKinematics(PLAT)
    iters = []
    for p, ang in random_poses(100, rng, span=0.3, ang=0.3):
        q = PLAT.leg_lengths(p, rotation_xyz(ang)).copy()
        fk.reset()
        res = fk.solve(q)
        assert res.converged and res.residual <= 1e-12
        np.testing.assert_allclose(fk.p, p, rtol=0, atol=1e-9)
        np.testing.assert_allclose(euler_xyz(fk.R), ang, rtol=0, atol=1e-9)
        np.testing.assert_allclose(fk.R @ fk.R.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(fk.J_inv, PLAT.inverse_jacobian(fk.p, fk.R), atol=1e-12)
        iters.append(res.iterations)
    assert max(iters) <= 8   # cold start from home: quadratic convergence


def test_fk_warm_start_takes_at_most_two_iterations_per_millisecond():
    """Along the paper's trajectory (0.157 m/s peak) each 1 ms step needs one or two Newton updates."""
    def pose(t):
        p = np.array([0.2 * (1 + math.sin(math.pi * t / 4)), 0.0, 1.1 + 0.01 * math.sin(3 * t)])
        return p, rotation_xyz([0.0, -0.03 * math.sin(t), 0.0])

    fk = ForwardKinematics(PLAT)
    fk.reset(*pose(0.0))
    its = []
    for k in range(1, 400):
        res = fk.solve(PLAT.leg_lengths(*pose(0.001 * k)).copy())
        assert res.converged
        its.append(res.iterations)
    assert max(its) <= 2 and min(its) >= 1


def test_fk_reports_non_convergence():
    fk = ForwardKinematics(PLAT, max_iter=1)
    q = PLAT.leg_lengths(np.array([0.3, 0.2, 1.2]), rotation_xyz([0.2, -0.2, 0.3])).copy()
    res = fk.solve(q)
    assert not res.converged and res.iterations == 1 and res.residual > 1e-6
    with pytest.raises(ValueError, match="fk_tolerance"):
        ForwardKinematics(PLAT, tol=0.0)
    with pytest.raises(ValueError, match="fk_max_iterations"):
        ForwardKinematics(PLAT, max_iter=0)


def test_model_matches_the_documented_platform(env):
    m = env.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for i in range(6):
        np.testing.assert_allclose(d.site_xpos[m.site(f"n{i}").id], PLAT.platform_points[i] + [0, 0, 1], atol=1e-14)
        np.testing.assert_allclose(d.site_xpos[m.site(f"tip{i}").id], PLAT.platform_points[i] + [0, 0, 1], atol=1e-14)
        np.testing.assert_allclose(m.body(f"leg{i}").pos, PLAT.base_points[i], atol=1e-15)
        assert m.body(f"leg{i}").mass[0] == LEG_MASSES.cylinder and m.body(f"rod{i}").mass[0] == LEG_MASSES.rod
        assert m.body(f"leg{i}").ipos[2] == pytest.approx(LEG_MASSES.cylinder_com)
        assert m.site(f"tip{i}").pos[2] - m.body(f"rod{i}").ipos[2] == pytest.approx(LEG_MASSES.rod_com)
        assert m.site(f"tip{i}").pos[2] == pytest.approx(PLAT.home_lengths[i], abs=1e-14)
    assert m.body("platform").mass[0] == PLATFORM_MASS
    np.testing.assert_allclose(m.body("platform").ipos, 0.0)       # CG at H
    assert m.opt.timestep == 0.001 and m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert m.neq == 6 and all(m.eq_type == mujoco.mjtEq.mjEQ_CONNECT)
    assert 0.002 <= m.eq_solref[0, 0] <= 0.005 and m.eq_solref[0, 0] >= 2 * m.opt.timestep
    np.testing.assert_array_equal(m.opt.gravity, 0.0)
    assert m.nv == 24 and m.nu == 6


@pytest.mark.parametrize("p, ang", POSES[:4])
def test_pose_qpos_closes_every_leg(env, p, ang):
    m = env.model
    d = mujoco.MjData(m)
    d.qpos[:] = env.pose_qpos(p, rotation_xyz(ang))
    mujoco.mj_forward(m, d)
    assert np.abs(d.efc_pos[:18]).max() < 1e-12
    np.testing.assert_allclose(d.xpos[m.body("platform").id], p, atol=1e-15)
    slide = d.qpos[env._slide_qadr] + PLAT.home_lengths
    np.testing.assert_allclose(slide, PLAT.leg_lengths(p, rotation_xyz(ang)), atol=1e-12)


def _constraint_jacobian(m, d):
    """Rows of MuJoCo's loop-closure (connect) constraints at the current state, dense (18 x nv)."""
    J = np.zeros((d.nefc, m.nv))
    if mujoco.mj_isSparse(m):
        mujoco.mju_sparse2dense(J, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
    else:
        J[:] = d.efc_J.reshape(d.nefc, m.nv)
    return J[:18]


@pytest.mark.parametrize("p, ang", POSES[:4])
def test_inverse_jacobian_equals_mujoco_leg_rates_on_the_constraint_manifold(env, p, ang):
    """Any velocity MuJoCo's closed chain allows (null space of its constraint Jacobian): slide rates
    equal J^-1 [v; omega] with v, omega the platform's (world) velocities."""
    m = env.model
    d = mujoco.MjData(m)
    d.qpos[:] = env.pose_qpos(p, rotation_xyz(ang))
    mujoco.mj_forward(m, d)
    Jc = _constraint_jacobian(m, d)
    _, s, vt = np.linalg.svd(Jc)
    null = vt[np.sum(s > 1e-9):]
    assert null.shape[0] == 6   # the platform's 6 DOF
    R = d.xmat[m.body("platform").id].reshape(3, 3)
    Jinv = PLAT.inverse_jacobian(p, R)
    for qvel in (null.T @ np.random.default_rng(3).normal(size=(6, 4))).T:
        v = np.r_[qvel[0:3], R @ qvel[3:6]]          # free joint: linear world, angular local
        np.testing.assert_allclose(Jinv @ v, qvel[env._slide_dadr], atol=1e-10)


@pytest.mark.parametrize("p, ang", POSES[4:8])
def test_statics_leg_forces_through_j_inv_transpose_balance_a_contact_wrench(env, p, ang):
    """At rest, legs pushing with tau = (J^-T)^-1 F hold the platform against the surface's -F:
    every acceleration vanishes, and each ball joint carries exactly tau_i along the leg."""
    m = env.model
    d = mujoco.MjData(m)
    R = rotation_xyz(ang)
    d.qpos[:] = env.pose_qpos(p, R)
    F = np.array([1.5, -0.7, 10.0, 0.2, -0.3, 0.1])     # wrench H exerts on the surface, about H
    Jinv = PLAT.inverse_jacobian(p, R)
    tau = PLAT.leg_forces_for_wrench(Jinv, F)
    np.testing.assert_allclose(Jinv.T @ tau, F, atol=1e-12)
    bid = m.body("platform").id
    d.xfrc_applied[bid] = -F                             # CG at H: the surface pushes back with -F
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    unbalanced = np.abs(d.qacc).max()
    assert unbalanced > 1.0
    d.ctrl[:] = 1.01 * tau
    mujoco.mj_forward(m, d)
    off_by_1pc = np.abs(d.qacc).max()
    d.ctrl[:] = tau
    mujoco.mj_forward(m, d)
    # What is left is the connect constraints' softness (impedance 0.9999: about 1e-4 of the
    # acceleration an unbalanced force causes), far below a 1 % error in the leg forces.
    assert np.abs(d.qacc).max() < 1e-3 * unbalanced and np.abs(d.qacc).max() < 0.2 * off_by_1pc
    w = Jinv[:, 0:3]
    for i in range(6):   # each ball joint transmits the leg force along the leg
        f = d.efc_force[3 * i:3 * i + 3]
        np.testing.assert_allclose(np.abs(f @ w[i]), abs(tau[i]), rtol=0, atol=1e-3 * np.abs(tau).max())
        assert np.linalg.norm(f - (f @ w[i]) * w[i]) < 1e-3 * np.abs(tau).max()


@pytest.mark.parametrize("p, ang", POSES[8:12])
def test_gravity_compensation_holds_platform_and_legs_at_rest(p, ang):
    env_g = StewartPlaneEnv(gravity=True, episode_length=0.1)
    m = env_g.model
    d = mujoco.MjData(m)
    R = rotation_xyz(ang)
    d.qpos[:] = env_g.pose_qpos(p, R)
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    unbalanced = np.abs(d.qacc).max()
    assert unbalanced > 1.0
    d.ctrl[:] = stewart_gravity_leg_forces(PLAT, p, R, m.opt.gravity)
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc).max() < 1e-3 * unbalanced   # constraint softness only (see above)


@pytest.mark.parametrize("p, ang", POSES[:4])
def test_compiled_kernels_equal_the_numpy_reference(p, ang):
    from tt_envs.robots.stewart.kinematics import invert_kernel, solve_kernel

    R = rotation_xyz(ang)
    Jinv, q = np.zeros((6, 6)), np.zeros(6)
    PLAT.sense(p, R, Jinv, q)
    q_ref, Jinv_ref = stewart_sense(PLAT, p, R)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Jinv, Jinv_ref, rtol=0, atol=1e-15)
    J, work, x = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros(6)
    assert invert_kernel(Jinv, work, J)
    np.testing.assert_allclose(J, np.linalg.inv(Jinv), rtol=1e-12, atol=1e-12)
    b = np.arange(1.0, 7.0)
    assert solve_kernel(Jinv, b, work, x)
    np.testing.assert_allclose(x, np.linalg.solve(Jinv, b), rtol=1e-12, atol=1e-12)
    assert not invert_kernel(np.ones((6, 6)), work, J) and not solve_kernel(np.ones((6, 6)), b, work, x)


@pytest.mark.parametrize("p, ang", POSES[4:8])
def test_gravity_kernel_equals_the_numpy_statics(p, ang):
    R = rotation_xyz(ang)
    g = np.array([0.3, -0.2, -9.81])
    Jinv = PLAT.inverse_jacobian(p, R)
    out = np.zeros(6)
    PLAT.gravity_into(np.asarray(p, dtype=float), R, g, Jinv, out)
    np.testing.assert_allclose(out, stewart_gravity_leg_forces(PLAT, p, R, g), rtol=1e-12, atol=1e-12)
    PLAT.gravity_into(np.asarray(p, dtype=float), R, np.zeros(3), Jinv, out)
    np.testing.assert_array_equal(out, 0.0)


def test_euler_kernels_and_angle_wrap_agree_with_the_python_definitions():
    from tt_envs.robots.stewart.kinematics import wrap_angle

    for e in (0.0, 0.3, -3.0, 3.2, -3.2, 7.0, -12.5, 100.0):
        assert wrap_angle(e) == pytest.approx(math.remainder(e, 2 * math.pi), abs=1e-13)
    for e in (0.0, 0.3, -3.0, 1e-9):
        assert wrap_angle(e) == e   # exact inside (-pi, pi): both inner loops see the same error
    ang = np.array([0.2, -0.4, 0.9])
    R = rotation_xyz(ang)
    a, b = math.atan2(-R[1, 2], R[2, 2]), math.asin(R[0, 2])
    np.testing.assert_allclose(euler_xyz(R), [a, b, math.atan2(-R[0, 1], R[0, 0])], rtol=0, atol=1e-15)
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    np.testing.assert_allclose(euler_rate_matrix(euler_xyz(R)),
                               [[1, 0, sb], [0, ca, -sa * cb], [0, sa, ca * cb]], rtol=0, atol=1e-15)


def test_singular_fallbacks_are_the_least_squares_solutions():
    """HC's inversion, the FK velocity and the gravity solve fall back to the pseudo-inverse (a
    Jacobi SVD: numba has no LAPACK here) when J^-1 is singular: np.linalg.pinv / lstsq to 1e-9."""
    from tt_envs.robots.stewart.kinematics import jacobian_kernel, pinv_kernel, velocity_kernel

    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 4)) @ rng.normal(size=(4, 6))   # rank 4
    J, work, v = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros(6)
    jacobian_kernel(A, work, J)
    np.testing.assert_allclose(J, np.linalg.pinv(A), rtol=0, atol=1e-9 * np.abs(np.linalg.pinv(A)).max())
    qd = rng.normal(size=6)
    velocity_kernel(A, qd, work, v)
    np.testing.assert_allclose(v, np.linalg.lstsq(A, qd, rcond=None)[0], rtol=0, atol=1e-9 * np.abs(v).max())
    Jinv = PLAT.inverse_jacobian(np.array([0.1, 0.0, 1.1]), rotation_xyz([0.1, 0.0, 0.2]))
    jacobian_kernel(Jinv, work, J)   # regular: the exact inverse
    np.testing.assert_allclose(J @ Jinv, np.eye(6), rtol=0, atol=1e-12)
    P = np.zeros((6, 6))
    pinv_kernel(np.zeros((6, 6)), P)
    np.testing.assert_array_equal(P, 0.0)
