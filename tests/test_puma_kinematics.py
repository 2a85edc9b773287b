"""PUMA kinematics (tt_envs.robots.puma.kinematics, MuJoCo-free) against MuJoCo and finite differences."""

import subprocess
import sys
from importlib import resources

import mujoco
import numpy as np
import pytest

from tt_envs.robots.puma.env import Q_START
from tt_envs.robots.puma.kinematics import (
    PumaArm,
    gravity_from_subtrees,
    matrix_to_rotvec,
    rotation,
    rotvec_to_matrix,
)

ARM = PumaArm()
CONFIGS = np.random.default_rng(20240611).uniform(-np.pi, np.pi, size=(20, 6))


@pytest.fixture(scope="module")
def sim():
    with resources.as_file(resources.files("tt_envs.robots.puma") / "model.xml") as path:
        m = mujoco.MjModel.from_xml_path(str(path))
    return m, mujoco.MjData(m)


def _at(sim, q):
    m, d = sim
    d.qpos[:] = q
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    return m, d


def test_jacobian_equals_mj_jac_site_at_20_random_configurations(sim):
    jp, jr = np.zeros((3, 6)), np.zeros((3, 6))
    worst = 0.0
    for q in CONFIGS:
        m, d = _at(sim, q)
        mujoco.mj_jacSite(m, d, jp, jr, m.site("tool").id)
        worst = max(worst, np.abs(ARM.jacobian(q) - np.vstack([jp, jr])).max())
    assert worst < 1e-8


def test_jacobian_equals_finite_differences_of_the_forward_kinematics():
    """Central differences, h = 1e-5: position truncation ~h^2 |p'''| / 6 < 1e-10, roundoff ~1e-11;
    the rotation difference R(q + h e_k) R(q - h e_k)^T is exactly Rot(u_k, 2h), so its log / 2h is u_k."""
    h = 1e-5
    worst = 0.0
    for q in CONFIGS:
        J = ARM.jacobian(q)
        fd = np.zeros((6, 6))
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = h
            p1, R1 = ARM.fk(q + dq)
            p0, R0 = ARM.fk(q - dq)
            fd[:3, k] = (p1 - p0) / (2 * h)
            fd[3:, k] = matrix_to_rotvec(R1 @ R0.T) / (2 * h)
        worst = max(worst, np.abs(J - fd).max())
    assert worst < 1e-8


def test_jacobian_columns_are_eq9_u_cross_p_and_u():
    q = CONFIGS[3]
    kin = ARM.kinematics(q)
    J = ARM.jacobian(q)
    for k in range(6):
        u = kin.axes[k]
        P = kin.rotations[k:] @ ARM.body0[k:, :, None]  # R_i b_i for i >= k: joint k -> hand
        np.testing.assert_allclose(J[:3, k], np.cross(u, P.sum(axis=0).ravel()), atol=1e-14)
        np.testing.assert_allclose(J[3:, k], u, atol=1e-15)


def test_forward_kinematics_equals_mujoco_site_and_joint_frames(sim):
    for q in CONFIGS:
        m, d = _at(sim, q)
        p, R = ARM.fk(q)
        s = m.site("tool").id
        np.testing.assert_allclose(p, d.site_xpos[s], atol=1e-12)
        np.testing.assert_allclose(R, d.site_xmat[s].reshape(3, 3), atol=1e-12)
        kin = ARM.kinematics(q)
        np.testing.assert_allclose(kin.joint_pos[:6], d.xanchor, atol=1e-12)
        np.testing.assert_allclose(kin.axes, d.xaxis, atol=1e-12)
        np.testing.assert_allclose(kin.cg, d.xipos[1:7], atol=1e-12)
        np.testing.assert_allclose(ARM.pose(q)[3:], matrix_to_rotvec(d.site_xmat[s].reshape(3, 3)), atol=1e-12)


def test_gravity_torques_equal_mujoco_bias_at_zero_velocity(sim):
    tmp, g_fast = np.zeros((6, 3)), np.zeros(6)
    for q in CONFIGS:
        m, d = _at(sim, q)
        np.testing.assert_allclose(ARM.gravity(q), d.qfrc_bias, atol=1e-10)
        gravity_from_subtrees(d.xaxis, d.xanchor, d.subtree_com[1:7], m.body_subtreemass[1:7], 9.81, tmp, g_fast)
        np.testing.assert_allclose(g_fast, d.qfrc_bias, atol=1e-10)


def test_q_zero_is_a_wrist_singularity_and_the_start_pose_is_not():
    assert np.linalg.matrix_rank(ARM.jacobian(np.zeros(6)), tol=1e-9) == 5
    J0 = ARM.jacobian(np.array(Q_START))
    assert np.linalg.cond(J0) < 10.0
    p, R = ARM.fk(np.array(Q_START))
    np.testing.assert_allclose(p, [0.5588, 0.254, -0.4318], atol=1e-12)  # (22, 10, -17) in
    np.testing.assert_allclose(R @ [0, 0, -1], [1, 0, 0], atol=1e-12)  # the hand points along +x


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-3, np.pi - 1e-8, np.pi])
def test_rotation_vector_log_and_exp_round_trip(angle):
    rng = np.random.default_rng(int(angle * 1e3) + 1)
    for _ in range(5):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = rotation(axis, angle)
        r = matrix_to_rotvec(R)
        np.testing.assert_allclose(rotvec_to_matrix(r), R, atol=1e-9)
        assert np.linalg.norm(r) == pytest.approx(angle, abs=1e-7)
        if 1e-6 < angle < np.pi - 1e-4:
            np.testing.assert_allclose(r, angle * axis, atol=1e-10)


def test_kinematics_module_does_not_need_mujoco():
    code = ("import sys, tt_envs.robots.puma.kinematics as p; p.PumaArm().jacobian([0.1] * 6); "
            "print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
