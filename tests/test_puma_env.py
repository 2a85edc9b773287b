"""TargetTrack-PUMA-v0 through the Gymnasium API: checkers, conventions, determinism, the paper's gains."""

import math
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import tt_envs  # noqa: F401
from baselines.bench import controller_cost
from tests.test_protective_stop import assert_divergence_stop
from tt_envs.robots.puma.env import Q_START, PumaWallEnv
from tt_envs.robots.puma.kinematics import PumaArm, matrix_to_rotvec, rotation


@pytest.mark.parametrize("controller", list(PumaWallEnv.controllers))
def test_gymnasium_and_sb3_checkers_pass(controller):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("TargetTrack-PUMA-v0", controller=controller, episode_length=0.5)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(PumaWallEnv(controller=controller, episode_length=0.5), warn=True)
    env.close()


def test_nominal_gains_are_the_papers():
    hc, tt = PumaWallEnv.controllers["hybrid"].nominal_gains, PumaWallEnv.controllers["target_tracking"].nominal_gains
    assert hc == {"kp": 6.0e3, "ki": 3.0e2, "kd": 4.0e2, "c1": 1.67e-2, "c2": 3.33e-3}   # Fig. 6's caption
    assert tt == {"kp": 1.0e2, "ki": 1.0, "kd": 2.0e-1, "c1": 2.0e3, "c2": 1.0e1}        # Fig. 7's caption
    # The paper's own check (docs/design.md, Control laws): HC's force-loop gains are TT's.
    assert hc["kp"] * hc["c1"] == pytest.approx(tt["kp"], rel=3e-3)  # 100.2
    assert hc["ki"] * hc["c2"] == pytest.approx(tt["ki"], rel=3e-3)  # 0.999


def test_start_pose_touches_the_wall_with_zero_force():
    env = PumaWallEnv(controller="hybrid")
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(env.data.qpos, Q_START)
    assert env.wall_x == pytest.approx(info["x"][0]) and env.wall_x == pytest.approx(0.5588)
    depth, _ = env.surface.query(env._tool_pos, env._tool_vel, np.zeros(3))
    assert depth == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(env._X_e, 0.0, atol=1e-14)  # the desired pose is the start pose
    np.testing.assert_array_equal(info["f_des"], [10.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(info["selection"], [0, 1, 1, 1, 1, 1])
    # The visual wall's -x face is the contact plane.
    wall = env.model.geom("wall")
    assert env.model.geom_pos[wall.id][0] - env.model.geom_size[wall.id][0] == pytest.approx(env.wall_x)


def test_sensed_jacobian_pose_and_gravity_equal_the_kinematics_module():
    env = PumaWallEnv()
    env.reset(seed=0)
    arm = PumaArm()
    rng = np.random.default_rng(3)
    for _ in range(5):
        env.data.qpos[:] = np.array(Q_START) + rng.uniform(-0.5, 0.5, 6)
        env.data.qvel[:] = rng.normal(size=6)
        mujoco.mj_forward(env.model, env.data)
        env._sense()
        q = env.data.qpos
        np.testing.assert_allclose(env._J, arm.jacobian(q), atol=1e-12)
        np.testing.assert_allclose(env._x, arm.pose(q), atol=1e-12)
        np.testing.assert_allclose(env._v, arm.jacobian(q) @ env.data.qvel, atol=1e-12)
        np.testing.assert_allclose(env._g, arm.gravity(q), atol=1e-10)  # velocity-independent
        np.testing.assert_allclose(env._tool_pos, env._x[:3])


def test_orientation_error_is_the_rotation_vector_of_rd_ra_transposed():
    env = PumaWallEnv()
    env.reset(seed=0)
    R_a = env._Ra.copy()
    w = np.array([0.02, -0.01, 0.03])
    R_d = rotation(w / np.linalg.norm(w), np.linalg.norm(w)) @ R_a
    x_d = env._x.copy()
    x_d[:3] += [0.001, 0.002, -0.003]
    x_d[3:] = matrix_to_rotvec(R_d)
    out = np.zeros(6)
    env._pose_error(x_d, env._x, out)
    np.testing.assert_allclose(out, [0.001, 0.002, -0.003, *w], atol=1e-12)


def test_action_zero_is_exactly_the_nominal_controller_and_one_is_a_decade():
    env = PumaWallEnv(controller="target_tracking", episode_length=0.1)
    env.reset(seed=0)
    env.step(np.zeros(5))
    assert env.law.gains == PumaWallEnv.controllers["target_tracking"].nominal_gains
    env.step(np.array([1.0, -1.0, 0.0, 0.5, 0.0]))
    k0 = PumaWallEnv.controllers["target_tracking"].nominal_gains
    assert env.law.gains["kp"] == pytest.approx(10 * k0["kp"])
    assert env.law.gains["ki"] == pytest.approx(0.1 * k0["ki"])
    assert env.law.gains["c1"] == pytest.approx(math.sqrt(10) * k0["c1"])
    for c, spec in PumaWallEnv.controllers.items():
        assert PumaWallEnv(controller=c).action_space.shape == (len(spec.action_gains),)


def _run(env, actions):
    obs, _ = env.reset(seed=123)
    out, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("controller", ["target_tracking", "hybrid"])
def test_two_runs_with_one_seed_are_identical(controller):
    actions = np.random.default_rng(7).uniform(-0.5, 0.5, size=(25, 5))
    o1, r1 = _run(PumaWallEnv(controller=controller, episode_length=0.5), actions)
    o2, r2 = _run(PumaWallEnv(controller=controller, episode_length=0.5), actions)
    assert len(r1) == 25
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


def test_observation_blocks_match_info_and_return_is_minus_the_error_integral():
    env = PumaWallEnv(controller="hybrid", episode_length=0.5)
    env.reset(seed=0)
    ret = 0.0
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(5))
        ret += r
        if term or trunc:
            break
    layout = env.observation_layout
    assert [n for n, _, _ in layout][:7] == ["X_e", "V_e", "F_e", "x", "x_des", "f", "f_des"]
    assert sum(size for _, size, _ in layout) == env.observation_space.shape[0] == 60 + 5
    blocks, i = {}, 0
    for name, size, _ in layout:
        blocks[name] = obs[i:i + size]
        i += size
    np.testing.assert_allclose(blocks["x"], info["x"], rtol=1e-6)
    np.testing.assert_allclose(blocks["f"], info["f"], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(blocks["qpos"], env.data.qpos, rtol=1e-6)
    assert blocks["X_e"][0] == 0.0 and not blocks["F_e"][1:].any() and not blocks["f"][3:].any()
    m = info["episode_metrics"]
    assert ret == pytest.approx(-(m["position_integral"] / 0.01 + m["force_integral"] / 10.0), rel=1e-12)
    assert info["in_contact"] and m["contact_fraction"] > 0.99


def test_divergence_terminates_with_flag_and_finite_observation():
    # Full motor torque with no controller spins the wrist past max_joint_speed: a run-away simulation.
    # (A wall too stiff for the 1 ms explicit contact, 1e9 N/m, is now refused at the door.)
    env = PumaWallEnv(action_mode="torque", torque_scale=[300.0] * 3 + [60.0] * 3, episode_length=2.0,
                      force_limit=1e12)  # the force limit would end it
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.ones(6))
        if term or trunc:
            break
    assert term
    assert_divergence_stop(env, r, info)
    assert np.isfinite(obs).all() and env.observation_space.contains(obs)
    env.reset(seed=0)
    assert not env._diverged and env.data.time == 0.0


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"wall_stifness": 1e4}, TypeError, "wall_stifness.*allowed keywords.*wall_stiffness"),
    ({"controller": "pid"}, ValueError, "controller='pid'.*target_tracking"),
    ({"gains": {"kp": -5.0}}, ValueError, "kp=-5.0"),
    ({"gains": {"c_f": 5.0}}, ValueError, "c_f"),
    ({"agent_dt": 0.0015}, ValueError, "agent_dt=0.0015"),
    ({"trajectory_amplitude": 0.5}, ValueError, "trajectory_amplitude=0.5"),
    ({"wall_damping": -1.0}, ValueError, "wall_damping=-1.0"),
    ({"desired_force": 0}, ValueError, "desired_force=0"),
    ({"physics_dt": 0.01}, ValueError, "physics_dt=0.01"),
    ({"render_mode": "ascii"}, ValueError, "render_mode='ascii'"),
])
def test_bad_keywords_raise_naming_the_value(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        gym.make("TargetTrack-PUMA-v0", **kwargs)


def test_pickles_with_its_keywords_and_reports_both_laws_cost():
    env = PumaWallEnv(controller="hybrid", wall_stiffness=2e4, trajectory_amplitude=0.05)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.controller == "hybrid" and clone.contact.stiffness == 2e4
    assert clone.trajectory.profile.amplitude == 0.05
    clone.reset(seed=0)
    clone.step(np.zeros(5))
    cost = controller_cost(clone, n_calls=20, repeats=1)
    assert set(cost) == {"hybrid", "target_tracking"} and all(v > 0 for v in cost.values())
