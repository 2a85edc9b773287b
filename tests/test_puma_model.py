"""robots/puma/model.xml against Table 4 (re-typed here from the paper, inches -> metres) and the documented choices."""

from importlib import resources

import mujoco
import numpy as np
import pytest

from tt_envs.robots.puma.env import ARMATURE, TORQUE_LIMITS
from tt_envs.robots.puma.kinematics import LINK3_IYY_CORRECTED, TABLE4_INERTIAS, PumaArm

IN = 0.0254
# Table 4, link 1..6, as printed in the paper (lengths in inches).
BODY_VECTOR_IN = [(0, 10, 0), (17, 0, 0), (0, 0, -17), (0, 0, 0), (0, 0, 0), (0, 0, -5)]
JOINT_TO_CG_IN = [(0, 5, 0), (8, 2, 0), (0, 0, -9), (0, 0, -1), (0, -1, 0), (0, 0, -3)]
JOINT_AXIS = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, -1)]
WEIGHT = [10, 16, 12, 1, 1, 6]
INERTIA = [(0.230, 0.005, 0.230), (0.069, 1.453, 1.394), (1.405, 1.585, 0.034),
           (0.001, 0.001, 0.0001), (0.001, 0.0001, 0.001), (0.069, 0.069, 0.01)]


@pytest.fixture(scope="module")
def model():
    with resources.as_file(resources.files("tt_envs.robots.puma") / "model.xml") as path:
        return mujoco.MjModel.from_xml_path(str(path))


def _links(m):
    return [m.body(f"link{k}").id for k in range(1, 7)]


def test_masses_cg_offsets_and_axes_equal_table4(model):
    ids = _links(model)
    np.testing.assert_array_equal(model.body_mass[ids], WEIGHT)
    np.testing.assert_allclose(model.body_ipos[ids], IN * np.array(JOINT_TO_CG_IN), atol=1e-15)
    np.testing.assert_allclose(model.jnt_axis, JOINT_AXIS, atol=0)
    assert list(model.jnt_bodyid) == ids
    np.testing.assert_allclose(model.jnt_pos, 0.0)  # each body frame sits at its joint
    # Principal axes along the body axes (which are the base axes at q = 0): identity inertial frames.
    np.testing.assert_allclose(model.body_iquat[ids], np.tile([1.0, 0, 0, 0], (6, 1)), atol=0)


def test_body_vectors_equal_table4_in_metres(model):
    ids = _links(model)
    np.testing.assert_allclose(model.body_pos[ids[0]], 0.0)  # joint 1 at the world origin
    np.testing.assert_allclose(model.body_pos[ids[1:]], IN * np.array(BODY_VECTOR_IN[:5]), atol=1e-15)
    tool = model.site("tool")
    assert tool.bodyid[0] == ids[5]
    np.testing.assert_allclose(model.site_pos[tool.id], IN * np.array(BODY_VECTOR_IN[5]), atol=1e-15)
    assert model.body_pos[ids[2]][0] == pytest.approx(0.4318)  # 17 in, the PUMA 560's upper arm


def test_inertias_equal_table4_except_the_documented_link3_correction(model):
    ids = _links(model)
    expected = np.array(INERTIA)
    # The paper's link 3 is not a rigid body: Ixx + Izz = 1.439 < Iyy = 1.585.
    ixx, iyy, izz = INERTIA[2]
    assert ixx + izz < iyy
    expected[2, 1] = 1.439
    np.testing.assert_allclose(model.body_inertia[ids], expected, atol=1e-15)
    assert LINK3_IYY_CORRECTED == pytest.approx(1.439)
    np.testing.assert_array_equal(np.array(TABLE4_INERTIAS), INERTIA)
    # Every corrected link satisfies the triangle inequality.
    for a, b, c in model.body_inertia[ids]:
        assert a + b >= c - 1e-12 and b + c >= a - 1e-12 and a + c >= b - 1e-12


def test_model_equals_the_kinematics_module(model):
    arm = PumaArm()
    ids = _links(model)
    np.testing.assert_allclose(model.body_pos[ids[1:]], arm.body0[:5], atol=1e-15)
    np.testing.assert_allclose(model.body_ipos[ids], arm.cg0, atol=1e-15)
    np.testing.assert_allclose(model.jnt_axis, arm.axes0, atol=0)
    np.testing.assert_allclose(model.body_mass[ids], arm.masses, atol=0)
    np.testing.assert_allclose(model.body_inertia[ids], arm.inertias, atol=1e-15)


def test_motors_armature_contacts_and_wall_are_as_documented(model):
    assert model.nu == 6 and model.nv == 6
    np.testing.assert_array_equal(model.actuator_trnid[:, 0], np.arange(6))
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_ctrlrange, np.column_stack([-np.array(TORQUE_LIMITS),
                                                                             TORQUE_LIMITS]))
    assert model.actuator_ctrllimited.all()
    np.testing.assert_array_equal(model.dof_armature, ARMATURE)
    np.testing.assert_array_equal(model.dof_damping, 0.0)
    assert not model.jnt_limited.any()
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.timestep == 0.001 and model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -9.81])
    assert (model.geom_contype == 0).all() and (model.geom_conaffinity == 0).all()
    # The wrist's rotor inertia gives the paper's HC Kd = 400 dt Kd / I < 1 on the lightest joint.
    d = mujoco.MjData(model)
    d.qpos[4] = np.pi / 2
    mujoco.mj_forward(model, d)
    M = np.zeros((6, 6))
    mujoco.mj_fullM(model, d, M)
    assert 400.0 * model.opt.timestep / np.diag(M).min() < 1.0
