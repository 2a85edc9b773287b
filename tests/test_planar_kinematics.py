"""The planar arm's own kinematics and statics against finite differences and MuJoCo's quantities."""

import math

import mujoco
import numpy as np
import pytest

from tt_envs.robots.planar.env import PlanarWallEnv
from tt_envs.robots.planar.kinematics import PlanarArm

ARM = PlanarArm()
RNG = np.random.default_rng(0)
CONFIGS = RNG.uniform(-math.pi, math.pi, size=(20, 3))


@pytest.fixture(scope="module")
def sim():
    env = PlanarWallEnv()
    return env.model, mujoco.MjData(env.model)


@pytest.mark.parametrize("q", CONFIGS)
def test_jacobian_equals_finite_differences_of_pose(q):
    J = ARM.jacobian(q)
    h = 1e-6
    fd = np.column_stack([(ARM.fk(q + h * e) - ARM.fk(q - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(J, fd, atol=1e-8)


@pytest.mark.parametrize("q", CONFIGS[:8])
def test_pose_jacobian_and_gravity_equal_mujoco(sim, q):
    model, data = sim
    data.qpos[:] = q
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    sid = model.site("tool").id
    x = ARM.fk(q)
    np.testing.assert_allclose(x[:2], data.site_xpos[sid][:2], atol=1e-12)
    xmat = data.site_xmat[sid].reshape(3, 3)
    assert math.isclose(math.remainder(x[2] - math.atan2(xmat[1, 0], xmat[0, 0]), 2 * math.pi), 0.0, abs_tol=1e-12)
    jacp, jacr = np.zeros((3, 3)), np.zeros((3, 3))
    mujoco.mj_jacSite(model, data, jacp, jacr, sid)
    np.testing.assert_allclose(ARM.jacobian(q), np.vstack([jacp[:2], jacr[2:]]), atol=1e-12)
    # At rest qfrc_bias is pure gravity: the torque the motors must supply to hold the arm.
    np.testing.assert_allclose(ARM.gravity(q), data.qfrc_bias, atol=1e-10)


def test_model_data_match_the_documented_arm(sim):
    model, _ = sim
    links = ["link1", "link2", "link3"]
    np.testing.assert_allclose([model.body(b).mass[0] for b in links], ARM.masses)
    np.testing.assert_allclose([model.body(b).ipos[0] for b in links], ARM.com)
    np.testing.assert_allclose([model.body("link2").pos[0], model.body("link3").pos[0], model.site("tool").pos[0]],
                               ARM.lengths)
    for b, m, length in zip(links, ARM.masses, ARM.lengths, strict=True):
        np.testing.assert_allclose(model.body(b).inertia[1:], [m * length**2 / 12] * 2)
    assert model.opt.timestep == 0.001
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


@pytest.mark.parametrize("theta", [0.0, math.pi / 3])
def test_inverse_kinematics_round_trip(theta):
    q = ARM.ik(0.8, -0.2, theta)
    np.testing.assert_allclose(ARM.fk(q), [0.8, -0.2, theta], atol=1e-12)
    assert q[1] < 0  # elbow up
    with pytest.raises(ValueError, match="out of reach"):
        ARM.ik(3.0, 0.0, 0.0)
