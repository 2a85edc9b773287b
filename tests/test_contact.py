"""Penalty contact: the measured force is the law at the simulator's own penetration, and is applied."""

import math

import mujoco
import numpy as np
import pytest

from tt_envs.robots.planar.env import WALL_X, PlanarWallEnv
from tt_envs.tasks.surfaces import PenaltyContact, Plane, RampPlane


def site_state(model, qpos, qvel):
    """Tool site position and linear velocity from MuJoCo, on a private MjData."""
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, d)
    sid = model.site("tool").id
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, d, jacp, None, sid)
    return d.site_xpos[sid].copy(), jacp @ qvel, jacp


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_measured_force_is_penalty_law_and_is_applied_to_the_tool(friction):
    k, b = 8000.0, 25.0
    env = PlanarWallEnv(controller="hybrid", wall_stiffness=k, wall_damping=b, friction=friction,
                        agent_dt=0.001, episode_length=0.6)
    env.reset(seed=0)
    checked = 0
    for _ in range(600):
        qpos, qvel = env.data.qpos.copy(), env.data.qvel.copy()
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        p, v, jacp = site_state(env.model, qpos, qvel)
        depth, rate = p[0] - WALL_X, v[0]
        fn = max(0.0, k * depth + b * rate) if depth > 0 else 0.0
        assert info["f"][0] == pytest.approx(fn, rel=1e-9, abs=1e-9)
        ft = friction * fn * v[1] / math.sqrt(v[1] ** 2 + 1e-6)
        assert info["f"][1] == pytest.approx(ft, rel=1e-7, abs=1e-9)
        # The surface pushes the tool with -F at the tool point: qfrc_applied = J_site^T (-F).
        np.testing.assert_allclose(env.data.qfrc_applied, jacp.T @ -np.array([fn, ft, 0.0]), atol=1e-9)
        checked += fn > 0
    assert checked > 500  # the check ran in contact, not only in free motion


def test_contact_never_pulls():
    c = PenaltyContact(stiffness=1e4, damping=100.0)
    out = np.zeros(3)
    n = np.array([1.0, 0.0, 0.0])
    assert c.force(0.001, -200.0, n, np.zeros(3), out) == 0.0 and not out.any()
    assert c.force(-0.001, 5.0, n, np.zeros(3), out) == 0.0
    assert c.force(0.001, 0.0, n, np.zeros(3), out) == pytest.approx(10.0)


def test_ramp_geometry_depth_and_normal():
    ramp = RampPlane(np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                     start=0.1, length=0.05, top=0.02, height=0.01)
    n = np.zeros(3)
    flat = Plane(np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    p = np.array([0.995, 0.0, 0.0])
    assert ramp.query(p, np.zeros(3), n)[0] == pytest.approx(flat.query(p, np.zeros(3), n)[0])
    # On the plateau the surface is 1 cm closer to the arm.
    assert ramp.query(np.array([0.995, 0.16, 0.0]), np.zeros(3), n)[0] == pytest.approx(0.005)
    # On the rising slope: the Euclidean distance to the slope line; the normal tilts toward +y.
    p = np.array([0.996, 0.125, 0.0])
    depth, _ = ramp.query(p, np.zeros(3), n)
    a = math.atan2(0.01, 0.05)
    # The slope line passes through (1, 0.1) with direction (-sin a, cos a) (surface rises toward -x).
    rel = p[:2] - np.array([1.0, 0.1])
    dist = rel[0] * math.cos(a) + rel[1] * math.sin(a)
    assert depth == pytest.approx(dist, rel=1e-12)
    np.testing.assert_allclose(n, [math.cos(a), math.sin(a), 0.0], atol=1e-12)
    assert ramp.height(0.3) == 0.0 and ramp.height(0.16) == pytest.approx(0.01)


@pytest.mark.parametrize("kwargs, match", [
    ({"stiffness": 0.0}, "stiffness"), ({"damping": -1.0}, "damping"), ({"friction": float("nan")}, "friction"),
])
def test_contact_parameters_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PenaltyContact(**kwargs)
